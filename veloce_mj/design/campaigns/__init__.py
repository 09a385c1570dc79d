"""Simulation campaigns (``veloce sweep``): the spec (:mod:`.spec`), one run (:mod:`.task`),
the campaign (:mod:`.sweep`), its backends (:mod:`.backends`: process pool or Ray), the
table (:mod:`.csv_file`), the summary and its plots (:mod:`.summary`, :mod:`.plots`).

May import: :mod:`veloce_mj.design`'s shared modules and everything below the tools.
"""
