"""Caches of a run's precomputations: the feed-forward torques (:mod:`.feedforward`) and the
desired trajectory (:mod:`.trajectory`), each in the one cache folder of
:func:`veloce_mj.files.cache_folder` (compiled code is cached by :mod:`veloce_mj.jit` in
the same folder), keyed by everything the value depends on; a missing or corrupt file is
recomputed, never an error.

May import: :mod:`veloce_mj.robot`, :mod:`veloce_mj.trajectory` and the base modules.
"""
