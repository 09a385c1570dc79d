"""The controller's side of a tick: the :class:`~.controller.Controller` protocol, the
registry and plug-in loading (:mod:`.controller`), and the declared layouts of a law's
state, parameters and signals (:mod:`.layout`).

May import: :mod:`veloce_mj.robot`, :mod:`veloce_mj.dynamics`, :mod:`veloce_mj.fractional`,
:mod:`veloce_mj.trajectory` and the base modules. Never the plants, the engine or above.
"""
