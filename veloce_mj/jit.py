"""Kernels: plain-Python functions that are the reference when interpreted and what numba compiles.

A *kernel* is a function written in the subset of Python that numba compiles (loops, scalar
maths, ``numpy`` array indexing, ``math``) over arrays and named tuples of arrays. It is
marked with :func:`kernel` and otherwise left alone: called directly it is the interpreted
reference (debuggable, steppable, the specification); :func:`compiled` turns it into a
``numba.njit`` dispatcher. Only one source of every law exists.

How :func:`compiled` builds the compiled form: it copies the function with its global names
rebound (every global that is itself a kernel is replaced by its compiled form, recursively,
and ``bindings`` bind further names, e.g. the engine loop's ``law``), names the copy after the
function plus a digest of its own source and of every kernel it reaches, and hands it to
``numba.njit(cache=True)``. The digest makes numba's on-disk cache safe for edits: numba
keys cache entries on the function's file and name only, so a changed callee would otherwise
keep the stale compiled caller; here any change in the call tree gives a new name.

Nothing process-specific enters a kernel (no addresses, no captured arrays): every array is
an argument, so the on-disk cache serves later processes. The cache lives in the user cache
folder (:func:`veloce_mj.files.cache_folder`): ``$VELOCE_CACHE_DIR/numba``, else
``$XDG_CACHE_HOME/veloce-mj/numba``, else ``~/.cache/veloce-mj/numba`` (``NUMBA_CACHE_DIR``,
when set, wins); a read-only install needs no write access to its own folder.

``VELOCE_NO_NUMBA=1`` makes :data:`HAVE_NUMBA` false: everything then runs interpreted (the
reference path, used by tests and for debugging).
"""

from __future__ import annotations

import hashlib
import inspect
import os
import tempfile
import types
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeGuard, TypeVar, cast, overload

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "HAVE_NUMBA",
    "blas_dot",
    "call_rebuilding_a_damaged_cache",
    "callee",
    "compiled",
    "compiled_before",
    "compiled_overload",
    "install_overload",
    "is_kernel",
    "kernel",
    "specialize",
    "use_disk_cache",
]

#: Any function: :func:`kernel` returns the function it marks, with its own type.
F = TypeVar("F", bound=Callable[..., Any])


def _writable(path: Path) -> bool:
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = tempfile.NamedTemporaryFile(dir=path, prefix=".probe", delete=True)
        probe.close()
        return True
    except OSError:
        return False


def _configure_numba() -> types.ModuleType | None:
    """numba, its cache folder set (None when unavailable or disabled)."""
    if os.environ.get("VELOCE_NO_NUMBA", "").strip() not in ("", "0"):
        return None
    try:
        import numba
    except ImportError:  # pragma: no cover - numba is a core dependency
        return None
    if not os.environ.get("NUMBA_CACHE_DIR"):
        # Set before any cached dispatcher is created: numba picks the cache locator then.
        from veloce_mj import files

        folder = files.cache_folder("numba")
        if not _writable(folder):  # e.g. a read-only home: a private temporary cache
            folder = Path(tempfile.gettempdir()) / f"veloce-mj-numba-{os.getuid()}"
            folder.mkdir(parents=True, exist_ok=True)
        # numba's config module sets its options at run time: its stubs do not list them
        numba.config.CACHE_DIR = str(folder)  # type: ignore[attr-defined]
    return numba


_numba = _configure_numba()
#: True when kernels are compiled (numba importable and not disabled by VELOCE_NO_NUMBA).
HAVE_NUMBA = _numba is not None


@overload
def kernel(func: F, *, nrt: bool = False, inline: bool = True) -> F: ...


@overload
def kernel(func: None = None, *, nrt: bool = False, inline: bool = True) -> Callable[[F], F]: ...


def kernel(
    func: F | None = None, *, nrt: bool = False, inline: bool = True
) -> F | Callable[[F], F]:
    """Mark ``func`` as a kernel (returned unchanged: calling it runs the reference).

    ``@kernel(nrt=True)`` marks a kernel that needs numba's runtime (a numpy function that
    numba implements with allocation paths, e.g. ``np.dot`` on BLAS): it is compiled with
    NRT and never inlined, so that its callers keep compiling without NRT.

    ``@kernel(inline=False)`` marks a large kernel that its callers call rather than merge
    into their IR (:func:`compiled`): numba's IR inlining copies a callee's whole IR at every
    call site and grows the compile time with the size of the tree (a physics step of the
    ODE plants, merged into every law, dominated their compile time); called, it is compiled
    once, cached once, shared by every caller, and LLVM still inlines what it finds worth it.
    """

    def mark(f: F) -> F:
        setattr(f, "__veloce_kernel__", True)  # noqa: B010
        setattr(f, "__veloce_nrt__", nrt)  # noqa: B010
        setattr(f, "__veloce_inline__", inline and not nrt)  # noqa: B010
        return f

    return mark if func is None else mark(func)


@kernel(nrt=True)
def blas_dot(a: NDArray[Any], b: NDArray[Any], out: NDArray[Any]) -> None:
    """``out = a @ b`` through BLAS (``np.dot``): numpy's interpreted, scipy's compiled, the
    same routine (gemv/gemm), so both paths round alike. For the laws that reproduce a
    BLAS product bit for bit. Shapes: ``a`` (m, n), ``b`` (n,) or (n, p), ``out`` (m,) or
    (m, p), one dtype (float64 or complex128)."""
    np.dot(a, b, out)


def _inlined(func: object) -> bool:
    """Whether a callee is merged into its caller: a kernel unless marked ``inline=False``
    (a bound plain function always is)."""
    return bool(getattr(func, "__veloce_inline__", True))


def is_kernel(obj: object) -> TypeGuard[types.FunctionType]:
    """True for a plain function marked with :func:`kernel`."""
    return isinstance(obj, types.FunctionType) and bool(getattr(obj, "__veloce_kernel__", False))


def _global_names(code: types.CodeType) -> set[str]:
    names = set(code.co_names)
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            names |= _global_names(const)
    return names


def _source(func: types.FunctionType) -> str:
    try:
        return inspect.getsource(func)
    except (OSError, TypeError):  # no source file: the bytecode stands in for it
        return repr(func.__code__.co_code) + repr(func.__code__.co_consts)


def _kernel_callees(func: types.FunctionType) -> dict[str, types.FunctionType]:
    g = func.__globals__
    return {n: f for n in _global_names(func.__code__) if is_kernel(f := g.get(n))}


#: A binding that numba folds into the code it compiles (a compile-time constant).
Constant = bool | int | float


def _is_constant(value: object) -> TypeGuard[Constant]:
    return isinstance(value, (bool, int, float))


def _reads(func: types.FunctionType, seen: set[types.FunctionType] | None = None) -> set[str]:
    """The global names read by ``func`` and by every kernel it reaches."""
    seen = set() if seen is None else seen
    seen.add(func)
    names = _global_names(func.__code__)
    for callee in _kernel_callees(func).values():
        if callee not in seen:
            names |= _reads(callee, seen)
    return names


def _reaching(func: object, bindings: dict[str, object]) -> dict[str, object]:
    """The constants of ``bindings`` that ``func`` (a plain function) or a kernel it
    reaches reads: a constant bound at the top is bound wherever it is read."""
    constants = {k: v for k, v in bindings.items() if _is_constant(v)}
    if not constants or not isinstance(func, types.FunctionType):
        return {}
    reads = _reads(func)
    return {k: v for k, v in constants.items() if k in reads}


#: Mixed into every digest: change it when the way kernels are compiled changes (options,
#: inlining), so that no cache entry built the old way is reused.
_SCHEME = "callees inline=always unless marked; no NRT unless marked; wrappers; v6"


def _digest(
    func: types.FunctionType,
    bindings: dict[str, object],
    seen: set[types.FunctionType] | None = None,
) -> str:
    """Digest of ``func``'s source and of every kernel it reaches (and of ``bindings``)."""
    seen = set() if seen is None else seen
    h = hashlib.sha1((_SCHEME + _source(func)).encode())
    for name in sorted(bindings):
        h.update(name.encode())
        bound = bindings[name]
        if isinstance(bound, types.FunctionType):
            h.update(_digest(bound, {}, seen).encode())
        elif _is_constant(bound):  # the value is compiled in
            h.update(f"={type(bound).__name__}:{bound!r}".encode())
        elif isinstance(tag := getattr(bound, "__veloce_digest__", None), str):
            h.update(f"~{tag}".encode())  # e.g. an intrinsic for the argument types named
    for name, callee in sorted(_kernel_callees(func).items()):
        if callee not in seen:
            seen.add(callee)
            h.update(name.encode() + _digest(callee, {}, seen).encode())
    return h.hexdigest()[:16]


def _rebound(
    func: types.FunctionType, names: dict[str, object], qualname: str
) -> types.FunctionType:
    """A copy of ``func`` whose global ``names`` are rebound, under ``qualname``."""
    copy = types.FunctionType(
        func.__code__,
        {**func.__globals__, **names},
        func.__name__,
        func.__defaults__,
        func.__closure__,
    )
    copy.__qualname__ = qualname
    copy.__module__ = func.__module__
    copy.__doc__ = func.__doc__
    return copy


def specialize(func: F, **bindings: object) -> F:
    """A copy of the plain function ``func`` with the global names ``bindings`` rebound
    (interpreted; the engine loop gets its controller's law this way); a number bound is
    bound in every kernel reached that reads it too, as in :func:`compiled`."""
    if not bindings:
        return func
    # a kernel is a plain function (mypy types a ``def`` as a callable, not FunctionType)
    return cast(F, _specialized(cast(types.FunctionType, func), bindings))


def _specialized(func: types.FunctionType, bindings: dict[str, object]) -> types.FunctionType:
    """:func:`specialize`: the constants bound wherever a kernel reached reads them."""
    names = dict(bindings)
    for name, called in _kernel_callees(func).items():
        if reach := _reaching(called, bindings):
            names[name] = _specialized(called, reach)
    for name, value in bindings.items():
        if isinstance(value, types.FunctionType) and (reach := _reaching(value, bindings)):
            names[name] = _specialized(value, reach)
    return _rebound(func, names, func.__qualname__)


#: (kernel, inline, bindings by identity, disk cache) -> numba dispatcher.
_COMPILED: dict[tuple[object, ...], Callable[..., Any]] = {}

#: Whether :func:`compiled` reads and writes numba's on-disk cache (:func:`use_disk_cache`).
_DISK_CACHE = [True]


def use_disk_cache(enabled: bool) -> None:
    """Read and write numba's on-disk cache in this process (the default), or neither:
    kernels compiled afterwards are compiled afresh and kept in memory only (``veloce run
    --no-cache`` reads nothing from any cache).

    Parameters
    ----------
    enabled : bool
        Use the on-disk cache.
    """
    _DISK_CACHE[0] = bool(enabled)


def compiled(
    func: Callable[..., Any], *, inline: bool = False, **bindings: object
) -> Callable[..., Any]:
    """The numba-compiled form of kernel ``func`` with ``bindings`` (memoized per process).

    Returns the dispatcher that Python calls; the kernels it calls are compiled by
    :func:`_compiled` as callees, without the wrappers only Python needs (below).

    A number bound (bool, int, float) is a constant: it is bound in ``func`` and in every
    kernel reached that reads that global name, so numba folds it and drops the branches
    it rules out (a law compiles without the branches its parameters never take,
    :meth:`veloce_mj.control.controller.Controller.law_constants`); its value names the
    compiled copies.

    Every kernel ``func`` calls (and every function bound) is compiled with
    ``inline="always"``: numba merges the callees into the caller's IR, so no call passes
    the law's named tuples (dozens of arrays) by value; kernels marked ``inline=False``
    (:func:`kernel`) are called instead. ``inline`` applies it to ``func``.

    Kernels are compiled without numba's reference-counted memory (``_nrt=False``): they
    allocate nothing (every array is given), and with it numba would take and drop a
    reference on every array of the law's named tuples whenever control flow defeats its
    pruning (dozens of increfs and decrefs per call of a four-line filter with one ``if``,
    which inlining alone does not remove; the laws' cost per tick is measured by
    ``veloce bench``, ``docs/performance.md``). A kernel that allocates does not compile
    then; the error says so. Kernels marked ``nrt=True`` (:func:`blas_dot`) keep the runtime
    and are never inlined.

    No kernel is compiled with numba's C-callable wrapper (``no_cfunc_wrapper``: no kernel
    is handed to compiled code as a function value), and a callee without the wrapper that
    unboxes its arguments from Python objects (``no_cpython_wrapper``): the laws' named
    tuples of arrays made those wrappers a large share of the code LLVM optimizes at a cold
    start. A callee is never called from Python (without its wrapper the call would crash
    the interpreter): it is memoized apart from the dispatcher of the same kernel that
    :func:`compiled` returns.

    Raises
    ------
    RuntimeError
        numba is unavailable or disabled (check :data:`HAVE_NUMBA` first).
    """
    return _compiled(func, inline, False, bindings)


def _compiled(
    func: Callable[..., Any], inline: bool, callee: bool, bindings: dict[str, object]
) -> Callable[..., Any]:
    """:func:`compiled`; ``callee``: a dispatcher only compiled code calls (no wrapper for
    Python, memoized apart from the one Python calls)."""
    if not HAVE_NUMBA or _numba is None:  # the same condition, spelled out for mypy
        raise RuntimeError("numba is unavailable or disabled (VELOCE_NO_NUMBA)")
    # a kernel is a plain function (mypy types a ``def`` as a callable, not FunctionType)
    fn = cast(types.FunctionType, func)
    bound = tuple(
        sorted((k, (type(v), v) if _is_constant(v) else id(v)) for k, v in bindings.items())
    )
    key: tuple[object, ...] = (fn, inline, callee, bound, _DISK_CACHE[0])
    if key in _COMPILED:
        return _COMPILED[key]
    if fn.__closure__:
        raise TypeError(
            f"kernel {fn.__qualname__} must not be a closure (pass arrays as arguments)"
        )
    names: dict[str, object] = {
        name: _compiled(called, _inlined(called), True, _reaching(called, bindings))
        for name, called in _kernel_callees(fn).items()
    }
    for name, value in bindings.items():
        names[name] = (
            _compiled(value, _inlined(value), True, _reaching(value, bindings))
            if isinstance(value, types.FunctionType)
            else value
        )
    tag = ("_inline" if inline else "") + ("_callee" if callee else "")
    qualname = f"{fn.__qualname__.replace('.', '_')}{tag}__{_digest(fn, bindings)}"
    copy = _rebound(fn, names, qualname)
    nrt: bool = getattr(fn, "__veloce_nrt__", False)
    options: dict[str, object] = {
        "nogil": True,
        "inline": "always" if inline and not nrt else "never",
        "_nrt": nrt,
        "no_cfunc_wrapper": True,
        "no_cpython_wrapper": callee,
    }
    dispatcher: Callable[..., Any]
    try:
        dispatcher = _numba.njit(cache=_DISK_CACHE[0], **options)(copy)
    except RuntimeError:  # no file to key a cache on (python -c, exec): compile per process
        dispatcher = _numba.njit(cache=False, **options)(copy)
    _COMPILED[key] = dispatcher
    return dispatcher


def callee(func: Callable[..., Any], **constants: object) -> Callable[..., Any]:
    """The dispatcher that compiled kernels calling ``func`` (a kernel marked
    ``inline=False``) call, under the constants bound at the top (:func:`compiled`): the
    one to compile ahead (:func:`compiled_overload`); never call it from Python (it has no
    wrapper).

    Raises
    ------
    ValueError
        ``func`` is merged into its callers (not marked ``inline=False``).
    """
    if _inlined(func):
        raise ValueError(f"{getattr(func, '__qualname__', func)} is inlined into its callers")
    return _compiled(func, False, True, _reaching(func, constants))


def compiled_before(dispatcher: Callable[..., Any]) -> bool:
    """Whether numba's on-disk cache holds an entry of ``dispatcher`` (its index file
    exists: the same kernel and bindings compiled in this cache folder before); False
    without the disk cache."""
    cache_file = getattr(getattr(dispatcher, "_cache", None), "_cache_file", None)
    index = getattr(cache_file, "_index_path", None)
    return isinstance(index, str) and os.path.exists(index)


def compiled_overload(dispatcher: Callable[..., Any], args: tuple[Any, ...]) -> bytes:
    """``dispatcher`` compiled for the numba types ``args``, as bytes that
    :func:`install_overload` installs in another process forked from this one (numba's
    on-disk cache format, pickled; the disk cache, when on, is filled as by any compile)."""
    import pickle

    disp = cast(Any, dispatcher)
    disp.compile(args)
    reduced = disp.overloads[tuple(args)]._reduce()  # what numba's cache stores
    return pickle.dumps(reduced, protocol=pickle.HIGHEST_PROTOCOL)


def install_overload(dispatcher: Callable[..., Any], data: bytes) -> None:
    """Install a compiled form of :func:`compiled_overload` in ``dispatcher``, as numba
    installs one it loads from its cache (unless one of the same types is there)."""
    import pickle

    from numba.core import compiler

    disp = cast(Any, dispatcher)
    rebuild: Any = compiler.CompileResult._rebuild  # numba's own cache load
    cres = rebuild(disp.targetctx, *pickle.loads(data))  # noqa: S301 - ours
    if tuple(cres.signature.args) in disp.overloads:
        return
    disp.targetctx.insert_user_function(cres.entry_point, cres.fndesc, [cres.library])
    disp.add_overload(cres)


def _from_numba_cache(exc: BaseException) -> bool:
    """Whether ``exc`` was raised while numba read its on-disk cache (an unreadable index
    or data file: ``UnpicklingError``, ``EOFError``, ...)."""
    import traceback

    frames = traceback.extract_tb(exc.__traceback__)
    return any(f.filename.replace("\\", "/").endswith("numba/core/caching.py") for f in frames)


def call_rebuilding_a_damaged_cache(function: Callable[..., Any], *args: Any) -> Any:
    """Call a compiled kernel; when numba fails reading its on-disk cache (a truncated index,
    a garbage data file), the numba cache folder is removed, a one-line note printed, and
    the call made again: the kernels are compiled afresh (a damaged cache is never an
    error, and nothing of it is used).

    Parameters
    ----------
    function : callable
        A dispatcher of :func:`compiled`.
    *args
        Its arguments.

    Returns
    -------
    object
        What ``function`` returns.
    """
    import shutil
    import sys

    try:
        return function(*args)
    except Exception as exc:
        if not _from_numba_cache(exc) or _numba is None:
            raise
        folder = Path(_numba.config.CACHE_DIR)
        print(
            f"veloce: note: numba's cache in {folder} is damaged "
            f"({type(exc).__name__}): removed, compiling afresh",
            file=sys.stderr,
        )
        shutil.rmtree(folder, ignore_errors=True)
        return function(*args)
