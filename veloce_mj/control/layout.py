"""A controller's declared data: parameters, state, per-tick table and signals, by name.

A control law (:meth:`veloce_mj.control.controller.Controller.law`) reads and writes four groups of
arrays, each declared once as a tuple of :class:`Field` (name, shape, unit, dtype):

* ``params``: constants of the run (gains, discretized matrices), read-only;
* ``state``: what the law carries from one tick to the next (and its scratch space);
* ``table``: per-tick data known before the run (desired trajectory, feed-forward); a field
  of row shape ``(4,)`` is an ``(n_ticks, 4)`` array, indexed ``tab.q_d[k, j]``;
* ``signals``: what the law reports at every tick (recorded and logged under these names,
  in this order); 1-D only.

Every layout is derived from the declaration: :meth:`Layout.build` allocates the arrays from
the values a controller's ``setup`` gives and returns them as named tuples, whose attributes
are the same in interpreted Python and in numba-compiled code (a named tuple of arrays is
one numba type whatever the array sizes, so one compiled law serves every size and the
on-disk cache serves every run). The signals are views into one contiguous buffer, which the
engine copies into the record row in one loop.

Shapes are tuples of ints or of size names (``("channels", "modes")``): a named size is
fixed when ``setup`` gives a value of that shape, or the size itself under its name.

:meth:`Layout.check` refuses, when the controller is registered, what would otherwise fail
late or silently: a name used twice, a field without a shape or with a bad dtype, a
non-1-D signal, and a law that reads a field its layout does not declare
(:class:`~veloce_mj.errors.ControllerDefinitionError`, one line naming the controller and
the field).
"""

from __future__ import annotations

import ast
import inspect
import sys
import textwrap
from collections import namedtuple
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any, Protocol, TypedDict

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from veloce_mj.errors import ControllerDefinitionError

__all__ = ["Arrays", "BuiltArrays", "Field", "Layout", "scalar", "vector"]

GROUPS = ("params", "state", "table", "signals")
_DTYPES = {"float": np.float64, "complex": np.complex128}


@dataclass(frozen=True)
class Field:
    """One declared array.

    Attributes
    ----------
    name : str
        Attribute name in the law (a Python identifier).
    shape : tuple[int | str, ...]
        Tuple of ints or size names (for a table field, the shape of one tick's row).
    unit : str
        SI unit, for the reader and the logs ("N m", "rad/s", "1" for dimensionless).
    dtype : str
        "float" (float64) or "complex" (complex128).
    doc : str
        One line saying what it is.
    """

    name: str
    shape: tuple[int | str, ...] = (4,)
    unit: str = ""
    dtype: str = "float"
    doc: str = ""

    @property
    def size(self) -> int | None:
        """Number of elements, or None while a dimension is a size name."""
        dims = [d for d in self.shape if isinstance(d, int)]
        if len(dims) < len(self.shape):
            return None
        return int(np.prod(dims, dtype=np.int_))


def vector(
    name: str, unit: str = "", n: int | str = 4, doc: str = "", dtype: str = "float"
) -> Field:
    """A 1-D field.

    Parameters
    ----------
    name : str
        Attribute name in the law.
    unit : str, optional
        SI unit.
    n : int or str, optional
        Number of elements, or a size name (default: one per actuated joint).
    doc : str, optional
        One line saying what it is.
    dtype : str, optional
        ``"float"`` or ``"complex"``.

    Returns
    -------
    Field
        The declaration.
    """
    return Field(name, (n,), unit, dtype, doc)


def scalar(name: str, unit: str = "", doc: str = "") -> Field:
    """A one-element field (read ``x[0]`` in the law: arrays, so that the law can write it).

    Parameters
    ----------
    name : str
        Attribute name in the law.
    unit : str, optional
        SI unit.
    doc : str, optional
        One line saying what it is.

    Returns
    -------
    Field
        The declaration, float, shape (1,).
    """
    return Field(name, (1,), unit, "float", doc)


class Arrays(Protocol):
    """One group's arrays as a law sees them (``p``, ``s``, ``tab``, ``sig``): a named tuple
    whose class :meth:`Layout.tuple_types` creates at run time, one attribute per declared
    field, so a type checker knows the attributes only as arrays (float64, or complex128 for
    a complex field; shapes as declared, a table field with the tick first)."""

    def __getattr__(self, name: str) -> NDArray[Any]: ...

    def _asdict(self) -> dict[str, NDArray[Any]]: ...


class BuiltArrays(TypedDict):
    """What :meth:`Layout.build` returns: the four groups and the signals' buffer."""

    params: Arrays
    state: Arrays
    table: Arrays
    signal_buffer: NDArray[np.float64]  # (total signal size,): ``signals`` are views into it
    signals: Arrays


def _law_arguments(law: Callable[..., object]) -> list[str]:
    return list(inspect.signature(law).parameters)


@dataclass(frozen=True)
class Layout:
    """The four declared groups of a controller (module docstring)."""

    params: tuple[Field, ...] = ()
    state: tuple[Field, ...] = ()
    table: tuple[Field, ...] = ()
    signals: tuple[Field, ...] = ()

    def fields(self) -> Iterator[tuple[str, Field]]:
        """Every declared field with its group name, in group then declaration order."""
        for group in GROUPS:
            for f in getattr(self, group):
                yield group, f

    # ------------------------------------------------------------------ registration
    def check(self, controller: str, law: Callable[..., object] | None) -> None:
        """Refuse an inconsistent declaration (module docstring).

        Parameters
        ----------
        controller : str
            The controller's name, for the messages.
        law : callable or None
            The law whose field reads are checked (None: a plain-Python controller).

        Raises
        ------
        ControllerDefinitionError
            Naming ``controller`` and the field.
        """
        seen: dict[str, str] = {}
        for group, f in self.fields():
            where = f"controller '{controller}': {group} field {f.name!r}"
            if not isinstance(f, Field):
                raise ControllerDefinitionError(
                    f"controller '{controller}': {group} entries must be Field, got {f!r}"
                )
            if not f.name.isidentifier() or f.name.startswith("_"):
                raise ControllerDefinitionError(f"{where}: not a valid name")
            if f.name in seen:
                raise ControllerDefinitionError(f"{where}: name already used in {seen[f.name]}")
            seen[f.name] = group
            if not isinstance(f.shape, tuple) or not f.shape:
                raise ControllerDefinitionError(
                    f"{where}: needs a shape (a non-empty tuple of sizes), got {f.shape!r}"
                )
            for d in f.shape:
                if not (isinstance(d, str) and d.isidentifier()) and not (
                    isinstance(d, int) and not isinstance(d, bool) and d >= 0
                ):
                    raise ControllerDefinitionError(f"{where}: bad size {d!r} in shape {f.shape!r}")
            if f.dtype not in _DTYPES:
                raise ControllerDefinitionError(
                    f"{where}: dtype must be one of {', '.join(_DTYPES)}, got {f.dtype!r}"
                )
            if group == "signals" and (len(f.shape) != 1 or f.dtype != "float"):
                raise ControllerDefinitionError(
                    f"{where}: signals are 1-D float arrays, got shape {f.shape!r} {f.dtype}"
                )
        if law is not None:
            self._check_law(controller, law)

    def _check_law(self, controller: str, law: Callable[..., object]) -> None:
        """Every ``p.x``, ``s.x``, ``tab.x``, ``sig.x`` the law reads must be declared."""
        args = _law_arguments(law)
        if len(args) != 9:
            raise ControllerDefinitionError(
                f"controller '{controller}': law must take (k, t, q, q_dot, tau, p, s, tab, "
                f"sig), got ({', '.join(args)})"
            )
        groups = dict(zip(args[5:], GROUPS, strict=True))
        try:
            tree = ast.parse(textwrap.dedent(inspect.getsource(law)))
        except (OSError, TypeError, SyntaxError):
            return  # no source to read (e.g. built at run time): numba reports at compile
        declared = {g: {f.name for f in getattr(self, g)} for g in GROUPS}
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.Attribute)
                and isinstance(node.value, ast.Name)
                and node.value.id in groups
            ):
                group = groups[node.value.id]
                if node.attr not in declared[group] and not node.attr.startswith("_"):
                    raise ControllerDefinitionError(
                        f"controller '{controller}': law reads {node.value.id}.{node.attr}, "
                        f"but {group} declares no field {node.attr!r}"
                    )

    # ------------------------------------------------------------------ run time
    def tuple_types(self, owner: type) -> dict[str, type[tuple[Any, ...]]]:
        """One named-tuple class per group, created once.

        Parameters
        ----------
        owner : type
            The controller class; the classes are reachable by name from its module (numba's
            cache pickles the types by reference).

        Returns
        -------
        dict
            Group name -> named-tuple class.
        """
        cached: dict[str, type[tuple[Any, ...]]] | None = owner.__dict__.get("_layout_types")
        if cached is not None:
            return cached
        module = sys.modules[owner.__module__]
        out: dict[str, type[tuple[Any, ...]]] = {}
        for group in GROUPS:
            tname = f"{owner.__name__}_{group}"
            names = [f.name for f in getattr(self, group)]
            T = namedtuple(tname, names, module=owner.__module__)  # type: ignore[misc]
            setattr(module, tname, T)
            out[group] = T
        setattr(owner, "_layout_types", out)  # noqa: B010 - a class attribute set at run time
        return out

    def build(
        self, owner: type, values: Mapping[str, npt.ArrayLike], n_ticks: int, controller: str
    ) -> BuiltArrays:
        """Arrays of every group from ``setup``'s values, as named tuples.

        Parameters
        ----------
        owner : type
            The controller class (:meth:`tuple_types`).
        values : Mapping[str, array_like]
            Field name -> array or scalar, and size name -> int; undeclared keys are refused.
        n_ticks : int
            Control ticks of the run (the table fields' first dimension).
        controller : str
            The controller's name, for the messages.

        Returns
        -------
        BuiltArrays
            The four groups' named tuples and the signals' contiguous buffer.

        Raises
        ------
        ControllerDefinitionError
            An unknown name, a missing value whose shape is not fixed, a table field without
            a value (a trajectory left at zero would drive the robot to q = 0), a shape or
            dtype that disagrees with the declaration.
        """
        sizes = self._given_sizes(values, controller)
        types_ = self.tuple_types(owner)
        out: dict[str, Any] = {}  # group -> named tuple, "signal_buffer" -> array
        for group in GROUPS:
            fields = getattr(self, group)
            shapes = [self._resolve(f, group, sizes, values, controller) for f in fields]
            if group == "signals":  # views into one buffer, copied into the record row
                ends = np.cumsum([0] + [shape[0] for shape in shapes])
                out["signal_buffer"] = buf = np.zeros(ends[-1])
                arrays = [buf[a:b] for a, b in zip(ends[:-1], ends[1:], strict=True)]
            else:
                lead = (n_ticks,) if group == "table" else ()
                arrays = [
                    np.zeros(lead + shape, dtype=_DTYPES[f.dtype])
                    for f, shape in zip(fields, shapes, strict=True)
                ]
            for f, a in zip(fields, arrays, strict=True):
                if group == "table" and f.name not in values:
                    raise ControllerDefinitionError(
                        f"controller '{controller}': table field {f.name!r} has no value: "
                        "its setup must return it (one row per control tick), or the layout "
                        "not declare it"
                    )
                if f.name in values:
                    where = f"controller '{controller}': {group} field {f.name!r}"
                    self._fill(a, values[f.name], where)
                if group == "params":
                    a.flags.writeable = False
            out[group] = types_[group](*arrays)
        return BuiltArrays(
            params=out["params"],
            state=out["state"],
            table=out["table"],
            signal_buffer=out["signal_buffer"],
            signals=out["signals"],
        )

    def _given_sizes(self, values: Mapping[str, npt.ArrayLike], controller: str) -> dict[str, int]:
        """The named sizes ``setup`` gives; any other key must be a declared field."""
        names = {f.name for _, f in self.fields()}
        size_names = {d for _, f in self.fields() for d in f.shape if isinstance(d, str)}
        unknown = sorted(k for k in values if k not in names and k not in size_names)
        if unknown:
            raise ControllerDefinitionError(
                f"controller '{controller}': setup gave {', '.join(unknown)}, which its layout "
                f"does not declare"
            )
        sizes: dict[str, int] = {}
        for k in size_names & set(values):
            v = values[k]
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 0:
                raise ControllerDefinitionError(
                    f"controller '{controller}': size {k!r} must be an integer >= 0, got {v!r}"
                )
            sizes[k] = int(v)
        return sizes

    @staticmethod
    def _fill(a: NDArray[Any], value: npt.ArrayLike, where: str) -> None:
        """Write ``value`` (broadcast) into the allocated ``a``; ``where`` names the field.
        ``None`` and non-finite numbers are refused: a law reading them would run the whole
        simulation on NaN torques."""
        if value is None:
            raise ControllerDefinitionError(
                f"{where}: setup gave None (context.feedforward is None unless the controller "
                f"sets needs_feedforward = True)"
            )
        try:
            v = np.asarray(value, dtype=a.dtype)
        except (TypeError, ValueError):
            kind = "complex" if a.dtype.kind == "c" else "real"
            raise ControllerDefinitionError(
                f"{where} expects {kind} numbers, got {value!r}"
            ) from None
        try:
            a[...] = np.broadcast_to(v, a.shape)
        except ValueError:
            raise ControllerDefinitionError(
                f"{where} has shape {a.shape}, got a value of shape {v.shape}"
            ) from None
        if a.dtype.kind in "fc" and not np.all(np.isfinite(a)):
            raise ControllerDefinitionError(f"{where}: setup gave a non-finite value (NaN or inf)")

    @staticmethod
    def _resolve(
        f: Field,
        group: str,
        sizes: dict[str, int],
        values: Mapping[str, npt.ArrayLike],
        controller: str,
    ) -> tuple[int, ...]:
        """The concrete shape of ``f``: named sizes from ``sizes`` or from its value (a named
        size first seen in a value is added to ``sizes``)."""
        if f.name in values and any(isinstance(d, str) for d in f.shape):
            shape = np.shape(values[f.name])[1 if group == "table" else 0 :]
            if len(shape) == len(f.shape):
                for d, n in zip(f.shape, shape, strict=True):
                    if isinstance(d, str):
                        sizes.setdefault(d, n)
        out = []
        for d in f.shape:
            if isinstance(d, str):
                if d not in sizes:
                    raise ControllerDefinitionError(
                        f"controller '{controller}': size {d!r} of field {f.name!r} is not "
                        f"given (setup must return a value for {f.name!r} or {d!r})"
                    )
                d = sizes[d]
            out.append(int(d))
        return tuple(out)
