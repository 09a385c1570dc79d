"""``veloce bench``: the closed loop against bare physics, per scenario, and whole-process
timings (:mod:`.runner`, :mod:`.process`), with their statistics (:mod:`.stats`).

May import: everything below the CLI. Never the CLI.
"""
