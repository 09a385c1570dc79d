"""Gain tuning (``veloce tune``): the search (:mod:`.tune`), its objective (:mod:`.cost`,
J of eq 5.8), the optimisers (:mod:`.pso`, :mod:`.cma_search`), the checkpoint and the
evaluation log that make a search resumable, and its outputs (:mod:`.tuned_scenario`,
:mod:`.plots`).

May import: :mod:`veloce_mj.design`'s shared modules and everything below the tools.
"""
