"""A scenario's run: from the TOML file to the results in memory.

Holds the scenario format and its validation (:mod:`.scenario`), the run
(:mod:`.simulation`: trajectory, feed-forward, plant, controller, recorder), the compiled
control loop (:mod:`.loop`) and the recorder's columns (:mod:`.recorder`).

May import: :mod:`veloce_mj.plant`, :mod:`veloce_mj.control`, :mod:`veloce_mj.cache`,
:mod:`veloce_mj.dynamics`, :mod:`veloce_mj.trajectory`, :mod:`veloce_mj.robot`,
:mod:`veloce_mj.metrics` and the base modules. Never the outputs, the tools or the CLI.
"""
