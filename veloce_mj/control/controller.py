"""The controller protocol and the registry through which scenarios name controllers.

A controller sees what a real one would: the time t (s), the measured actuated joint
positions q (4,) rad and velocities q_dot (4,) rad/s, and, through its
:class:`ControlContext`, the desired trajectory sampled at the control period and any
precomputed feed-forward. It returns four torques (N m); the engine saturates them at the
actuator limit. It never reads MuJoCo state.

The shipped controllers live in the ``controllers/`` folder, installed as the import package
``veloce_mj_controllers``; they, and any third-party package, register themselves with
:func:`register`; the core finds them through the ``veloce_mj.controllers`` entry-point group
(:func:`load_plugins`), never by importing the plug-in package itself.
"""

from __future__ import annotations

import inspect
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from veloce_mj.control.layout import Arrays, Layout
from veloce_mj.control.tunable import Tunable, check_declarations
from veloce_mj.errors import ControllerDefinitionError, ParameterError, ScenarioError
from veloce_mj.robot.params import DEFAULT_PARAMS, VeloceParams
from veloce_mj.trajectory import Trajectory

if TYPE_CHECKING:  # the core's controllers need no dynamics module at import time
    from veloce_mj.dynamics.base import Dynamics

#: A control law's signature: ``law(k, t, q, q_dot, tau, p, s, tab, sig) -> None`` with tick
#: k, time t (s), measured q (4,) rad and q_dot (4,) rad/s, the torque tau (4,) N m it writes,
#: and its params, state, table and signals (:class:`~veloce_mj.control.layout.Arrays`).
Law = Callable[
    [
        int,
        float,
        NDArray[np.float64],
        NDArray[np.float64],
        NDArray[np.float64],
        Arrays,
        Arrays,
        Arrays,
        Arrays,
    ],
    None,
]


@dataclass(frozen=True)
class ControlContext:
    """What a controller may know before the run.

    Attributes
    ----------
    trajectory : Trajectory
        Desired trajectory sampled at the control period (tick k at t = k dt).
    dt : float
        Control period, s.
    feedforward : ndarray or None
        (n, 4) feed-forward torque M(q_d) q_ddot_d + C(q_d, q_dot_d) q_dot_d +
        G(q_d) along the trajectory, N m (None unless the controller asks for it).
    params : VeloceParams
        Nominal robot parameters (what the designer believes).
    torque_limit : float
        Actuator limit, N m.
    dynamics : Dynamics or None
        The nominal dynamics model the feed-forward came from, or None.
    """

    trajectory: Trajectory
    dt: float
    feedforward: NDArray[np.float64] | None = None
    params: VeloceParams = DEFAULT_PARAMS
    torque_limit: float = DEFAULT_PARAMS.torque_limit
    dynamics: Dynamics | None = None

    def tick(self, t: float) -> int:
        """The trajectory sample of a time.

        Parameters
        ----------
        t : float
            Time, s.

        Returns
        -------
        int
            Index of the sample nearest to ``t``, clipped to the trajectory.
        """
        return min(int(t / self.dt + 0.5), len(self.trajectory.t) - 1)


class Controller:
    """Base class of every controller: a declared :class:`~veloce_mj.control.layout.Layout` and one
    control law written once (docs/controllers.md).

    Subclasses declare

    * ``__init__(self, name=default, ...)``: the scenario's ``[controller] params``, each a
      keyword argument with its default, validated there (raising
      :class:`~veloce_mj.errors.ParameterError`); ``PARAMETERS`` (name -> default, signature
      order) is derived from it (:meth:`__init_subclass__`), and unknown names are rejected
      by :func:`create`. A class without its own ``__init__`` declares ``PARAMETERS``
      instead: the base ``__init__`` stores each as an attribute;
    * ``layout``: the params, state, per-tick table and signals the law uses (names, shapes,
      units);
    * ``setup(context)``: the values of the layout's fields for a run (gains, discretized
      matrices, initial states, table columns), as a dict name -> array;
    * ``law(k, t, q, q_dot, tau, p, s, tab, sig)``: a ``staticmethod`` in the numba-compilable
      subset of Python: tick k, time t (s), measured q (4,) rad and q_dot (4,) rad/s; it writes
      the torque into tau (4,) N m and its signals into sig, reads p and tab and updates s
      (named tuples of the declared arrays). Helpers it calls are marked with
      :func:`veloce_mj.jit.kernel`.

    The engine runs the law compiled inside its stepping loop (or interpreted, the reference:
    ``[simulation] fast_path = false`` or ``VELOCE_NO_NUMBA=1``); ``controller(t, q, q_dot)``
    runs one tick from Python (tests, analysis). ``needs_feedforward`` asks the engine to
    precompute :attr:`ControlContext.feedforward`.

    Escape hatch: a controller that defines no law but overrides ``reset``, ``__call__`` and
    ``signals`` (any Python: a learned policy, an external library) runs too, interpreted
    only, at Python speed.
    """

    name: ClassVar[str] = ""
    PARAMETERS: ClassVar[Mapping[str, Any]] = {}
    #: Parameters a search may set: name -> :class:`~veloce_mj.control.tunable.Tunable`
    #: (range and scale); none: the controller enters a league untuned.
    TUNABLE: ClassVar[Mapping[str, Tunable]] = {}
    #: Named parameter sets entering a league as entries of their own (e.g. the integer-
    #: and fractional-order variants): entry name -> {parameter: value}.
    VARIANTS: ClassVar[Mapping[str, Mapping[str, Any]]] = {}
    needs_feedforward: ClassVar[bool] = False
    layout: ClassVar[Layout] = Layout()

    def __init_subclass__(cls, **kwargs: Any) -> None:
        """Derive ``PARAMETERS`` from the keyword defaults of the class's own ``__init__``.

        A class that defines ``__init__`` and does not declare ``PARAMETERS`` gets
        ``PARAMETERS = {name: default}`` of that ``__init__``, in signature order: the
        defaults are written once, in the signature. A class that declares ``PARAMETERS``
        keeps its declaration (checked against its ``__init__`` by :func:`register`).
        """
        super().__init_subclass__(**kwargs)
        if "PARAMETERS" not in cls.__dict__ and "__init__" in cls.__dict__:
            defaults = _init_defaults(cls)
            if defaults is not None:
                cls.PARAMETERS = defaults

    def __init__(self, **params: Any) -> None:
        for key, value in {**self.PARAMETERS, **params}.items():
            setattr(self, key, value)

    def setup(self, context: ControlContext) -> dict[str, npt.ArrayLike]:
        """Values of the layout's fields for a run.

        Parameters
        ----------
        context : ControlContext
            The run's trajectory, control period, feed-forward and nominal model.

        Returns
        -------
        dict
            Field name -> array or number, and size name -> int; fields left out start at zero.
        """
        return {}

    @staticmethod
    def law(  # pragma: no cover - abstract
        k: int,
        t: float,
        q: NDArray[np.float64],
        q_dot: NDArray[np.float64],
        tau: NDArray[np.float64],
        p: Arrays,
        s: Arrays,
        tab: Arrays,
        sig: Arrays,
    ) -> None:
        """The control law (class docstring); the base class has none."""
        raise NotImplementedError

    @classmethod
    def declares_law(cls) -> bool:
        """True when the class writes a law (it can run compiled); False for a
        plain-Python controller (``__call__`` only)."""
        return cls.law is not Controller.law

    def law_constants(self) -> dict[str, bool | int | float]:
        """Compile-time facts about this instance's law (call after :meth:`reset`).

        Module-level names that the law's kernels read, each with the value this instance
        gives it: the compiled loop binds them in every kernel that reads them, so numba
        compiles no branch they rule out (an integer-order law without its fractional-order
        branches); the interpreted reference binds them too. A value only states what the
        law's arrays already decide at run time (e.g. ``FRACTIONAL = False`` where the
        branch tests an empty array), so that a law compiled without a constant computes
        the same. The values name the compiled loop: each combination compiles once. The
        base class declares none.

        Returns
        -------
        dict
            Global name -> bool, int or float.
        """
        return {}

    def law_kernels(self) -> list[tuple[Callable[..., Any], tuple[Any, ...]]]:
        """The law's own large kernels, each with the arguments the law calls it with (call
        after :meth:`reset`): kernels marked ``@kernel(inline=False)`` that the law calls.

        A speed hint only: at a cold start they are compiled in a forked copy of the
        process while it compiles the loop's shared kernels
        (:mod:`veloce_mj.engine.split_compile`). An argument whose type differs from the
        one the law passes costs that compile only (the loop compiles the kernel itself).
        The base class declares none.

        Returns
        -------
        list
            (kernel, arguments) pairs.
        """
        return []

    # ------------------------------------------------------------------ run time
    def reset(self, context: ControlContext) -> None:
        """Allocate the declared arrays from :meth:`setup` (call before a run).

        Parameters
        ----------
        context : ControlContext
            What the controller may know before the run.
        """
        self.ctx = context
        built = self.layout.build(
            type(self),
            self.setup(context),
            len(context.trajectory.t),
            self.name or type(self).__name__,
        )
        self.p: Arrays = built["params"]
        self.s: Arrays = built["state"]
        self.tab: Arrays = built["table"]
        self.sig: Arrays = built["signals"]
        self.signal_buffer = built["signal_buffer"]
        self._tau = np.zeros(4)

    def __call__(self, t: float, q: npt.ArrayLike, q_dot: npt.ArrayLike) -> NDArray[np.float64]:
        """Torque (4,) N m for time t (s), measured q (4,) rad and q_dot (4,) rad/s: one tick
        of the law, interpreted (the reference)."""
        k = self.ctx.tick(t)
        self.law(
            k,
            k * self.ctx.dt,
            np.asarray(q, float),
            np.asarray(q_dot, float),
            self._tau,
            self.p,
            self.s,
            self.tab,
            self.sig,
        )
        return self._tau

    def signals(self) -> dict[str, NDArray[Any]]:
        """The law's signals after the last tick (name -> 1-D view, declaration order)."""
        return dict(self.sig._asdict())


def _init_defaults(cls: type[Controller]) -> dict[str, Any] | None:
    """The keyword defaults of ``cls.__init__``, name -> default in signature order.

    Parameters
    ----------
    cls : type[Controller]
        A controller class.

    Returns
    -------
    dict or None
        The parameters of ``__init__`` that have a default; None where ``__init__`` is the
        base class's or takes ``**kwargs`` (its parameters are then ``PARAMETERS``, declared).
    """
    init = cls.__init__
    if init is Controller.__init__:
        return None
    params = list(inspect.signature(init).parameters.values())[1:]  # without self
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params):
        return None
    return {p.name: p.default for p in params if p.default is not inspect.Parameter.empty}


def _same_default(a: Any, b: Any) -> bool:
    """Whether two defaults are the same value (a list and a tuple of equal items are)."""
    if a is b:
        return True
    if isinstance(a, list | tuple) and isinstance(b, list | tuple):
        return len(a) == len(b) and all(_same_default(x, y) for x, y in zip(a, b, strict=True))
    try:
        return type(a) is type(b) and bool(a == b)
    except (TypeError, ValueError):  # e.g. an array's ambiguous truth value
        return False


def _check_parameters(name: str, cls: type[Controller]) -> None:
    """Refuse a ``PARAMETERS`` that disagrees with ``__init__`` (names, order or defaults),
    and an ``__init__`` parameter without a default (a scenario could not leave it out)."""
    init = cls.__init__
    if init is Controller.__init__:
        return
    params = list(inspect.signature(init).parameters.values())[1:]
    required = [
        p.name
        for p in params
        if p.default is inspect.Parameter.empty
        and p.kind in (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)
    ]
    if required:
        raise ControllerDefinitionError(
            f"controller '{name}': __init__ parameter(s) {', '.join(required)} without a "
            f"default (the scenario's params are the keyword defaults of __init__)"
        )
    defaults = _init_defaults(cls)
    if defaults is None:
        return
    declared = dict(cls.PARAMETERS)
    if list(declared) != list(defaults) or not all(
        _same_default(declared[k], defaults[k]) for k in defaults
    ):
        raise ControllerDefinitionError(
            f"controller '{name}': PARAMETERS {declared} disagree with the defaults of "
            f"__init__ {defaults}: write the defaults once, in __init__ (PARAMETERS is "
            f"derived from them)"
        )


def _check_tuning_declarations(name: str, cls: type[Controller]) -> None:
    """``TUNABLE`` and ``VARIANTS`` against the parameters
    (:func:`~veloce_mj.control.tunable.check_declarations`), and the constructor's verdict on
    each range end and each variant, so that a league never starts an entry it cannot build."""
    check_declarations(name, cls.PARAMETERS, cls.TUNABLE, cls.VARIANTS)
    trials = [
        ({key: end}, f"TUNABLE[{key!r}] end {end:g}")
        for key, spec in cls.TUNABLE.items()
        for end in (spec.lo, spec.hi)
    ]
    trials += [(dict(values), f"variant {entry!r}") for entry, values in cls.VARIANTS.items()]
    for params, what in trials:
        try:
            cls(**params)
        except ParameterError as exc:
            raise ControllerDefinitionError(
                f"controller '{name}': {what} is refused by its constructor: {exc}"
            ) from None


REGISTRY: dict[str, type[Controller]] = {}
ENTRY_POINT_GROUP = "veloce_mj.controllers"


def _origin(cls: type) -> tuple[str, str]:
    """Where a class is defined: its source file (or module) and qualified name; the same
    file imported under two module names (an old cache entry, a path import) is one origin."""
    import inspect

    try:
        where = os.path.realpath(inspect.getfile(cls))
    except (TypeError, OSError):
        where = cls.__module__
    return where, cls.__qualname__


def register(name: str) -> Callable[[type[Controller]], type[Controller]]:
    """Class decorator registering a controller under ``name``.

    Parameters
    ----------
    name : str
        The name scenarios give under ``[controller] name``.

    Returns
    -------
    callable
        The decorator; it returns the class, registered.

    Raises
    ------
    ControllerDefinitionError
        Not a Controller subclass, no law (nor a Python ``__call__``), a name already
        registered by another class, a ``PARAMETERS`` that disagrees with ``__init__`` or an
        ``__init__`` parameter without a default, an inconsistent layout or a law reading an
        undeclared field (:meth:`veloce_mj.control.layout.Layout.check`).
    """

    def deco(cls: type[Controller]) -> type[Controller]:
        if not (isinstance(cls, type) and issubclass(cls, Controller)):
            raise ControllerDefinitionError(
                f"controller '{name}': {cls!r} is not a Controller subclass"
            )
        if not cls.declares_law() and cls.__call__ is Controller.__call__:
            raise ControllerDefinitionError(
                f"controller '{name}': defines no law (nor a Python __call__)"
            )
        law = cls.law if cls.declares_law() else None  # None: plain Python, interpreted
        old = REGISTRY.get(name)
        if old is not None and _origin(old) != _origin(cls):
            raise ControllerDefinitionError(
                f"controller '{name}': name already registered by "
                f"{old.__module__}.{old.__qualname__}"
            )
        _check_parameters(name, cls)
        _check_tuning_declarations(name, cls)
        cls.layout.check(name, law)
        cls.name = name
        REGISTRY[name] = cls
        return cls

    return deco


_loaded = False
PLUGINS_VARIABLE = "VELOCE_PLUGINS"


def load_plugins() -> None:
    """Import every package registered in the ``veloce_mj.controllers`` entry-point group, then
    every entry of ``$VELOCE_PLUGINS`` (module names or ``.py`` files, separated by
    ``os.pathsep`` or commas: a researcher's controllers without packaging them). Runs once per
    process.

    Raises
    ------
    ControllerDefinitionError
        A plugin that cannot be found, or a controller it registers whose declaration is
        inconsistent.
    """
    global _loaded
    if _loaded:
        return
    from importlib.metadata import entry_points

    _loaded = True
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        ep.load()
    spec = os.environ.get(PLUGINS_VARIABLE, "")
    for entry in (e.strip() for e in spec.replace(",", os.pathsep).split(os.pathsep)):
        if entry:
            load_plugin(entry)


def load_plugin(entry: str) -> None:
    """Import one plugin.

    Parameters
    ----------
    entry : str
        A module name, or a path to a ``.py`` file (imported under its file name, so that its
        controllers' types are found again by a later process).

    Raises
    ------
    ControllerDefinitionError
        No such file or module.
    """
    import importlib
    import importlib.util
    import sys

    if entry.endswith(".py"):
        path = os.path.abspath(entry)
        if not os.path.isfile(path):
            raise ControllerDefinitionError(f"{PLUGINS_VARIABLE}: no such file {entry!r}")
        name = os.path.splitext(os.path.basename(path))[0]
        if name in sys.modules and getattr(sys.modules[name], "__file__", None) == path:
            return
        spec = importlib.util.spec_from_file_location(name, path)
        if spec is None or spec.loader is None:
            raise ControllerDefinitionError(f"{PLUGINS_VARIABLE}: cannot import {entry!r}")
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        try:
            spec.loader.exec_module(module)
        except BaseException:
            sys.modules.pop(name, None)
            raise
        return
    try:
        importlib.import_module(entry)
    except ModuleNotFoundError as exc:
        raise ControllerDefinitionError(
            f"{PLUGINS_VARIABLE}: cannot import {entry!r} ({exc})"
        ) from None


def create(
    name: str, params: Mapping[str, Any] | None = None, where: str = "controller"
) -> Controller:
    """Instantiate a registered controller with validated parameters.

    Parameters
    ----------
    name : str
        The registered name.
    params : Mapping[str, Any] or None, optional
        Parameter values (a subset of the class's ``PARAMETERS``); the rest keep their defaults.
    where : str, optional
        Where the names come from, for the messages (the scenario's table).

    Returns
    -------
    Controller
        The controller, not yet reset.

    Raises
    ------
    ScenarioError
        Unknown controller name or parameter (naming ``where``).
    ParameterError
        A parameter value the controller rejects.
    """
    load_plugins()
    if name not in REGISTRY:
        raise ScenarioError(
            f"{where}.name: unknown controller '{name}' "
            f"(registered: {', '.join(sorted(REGISTRY)) or 'none'})"
        )
    cls = REGISTRY[name]
    params = dict(params or {})
    unknown = sorted(set(params) - set(cls.PARAMETERS))
    if unknown:
        raise ScenarioError(
            f"{where}.params: unknown parameter(s) {', '.join(unknown)} for "
            f"'{name}' (expected: {', '.join(cls.PARAMETERS)})"
        )
    try:
        return cls(**params)
    except (TypeError, ParameterError) as exc:
        raise ParameterError(f"{where}.params ({name}): {exc}") from None
