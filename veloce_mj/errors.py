"""Typed errors of veloce-mj.

Every error a user can cause (bad pose, bad scenario, bad parameter) is a
:class:`VeloceError`, itself a :class:`ValueError`, so the CLI turns it into a
one-line message and exit code 2. A simulation that diverges raises
:class:`DivergenceError` (exit code 3); its outputs are kept.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:  # annotations only: this module stays import-light
    import numpy as np
    import numpy.typing as npt


class VeloceError(ValueError):
    """Base class of every user-facing veloce-mj error (exit code 2)."""


class UnreachablePoseError(VeloceError):
    """A Cartesian pose X = [x, y, z, s] that one kinematic chain cannot reach.

    Attributes
    ----------
    chain : int or None
        The chain (1..4) that cannot reach, or None.
    pose : FloatArray or None
        The pose X = [x, y, z, s] (m), shape (4,), or None.
    """

    def __init__(
        self, message: str, chain: int | None = None, pose: npt.NDArray[np.float64] | None = None
    ):
        super().__init__(message)
        self.chain = chain
        self.pose = pose


class ConvergenceError(VeloceError):
    """An iterative solver (e.g. forward kinematics) did not converge."""


class ParameterError(VeloceError):
    """A physical or controller parameter outside its valid range."""


class ScenarioError(VeloceError):
    """A scenario file that is missing, malformed or has an invalid value."""


class FractionalError(VeloceError):
    """Invalid fractional-order approximation or filter settings."""


class ControllerDefinitionError(VeloceError):
    """A controller whose declared layout or law is inconsistent (refused at registration)."""


class ModelError(VeloceError):
    """The MJCF model is missing, inconsistent with params, or fails a check."""


class OutputError(VeloceError):
    """An output location that cannot be written."""


class LogError(VeloceError):
    """An MCAP file that is missing, unreadable or not a veloce-mj run log."""


class CorruptLogError(LogError):
    """An MCAP log with a damaged record inside it (e.g. a chunk failing its checksum).

    Attributes
    ----------
    path : str
        The log file.
    offset : int
        Byte offset of the damaged record from the start of the file.
    record : str
        The kind of record ("chunk", "metadata", ...).
    cause : str
        What is wrong with it.
    """

    def __init__(self, path: str, offset: int, record: str, cause: str):
        super().__init__(f"{path}: corrupted {record} at byte offset {offset}: {cause}")
        self.path = path
        self.offset = offset
        self.record = record
        self.cause = cause


class DivergenceError(RuntimeError):
    """The simulation diverged (NaN, loop gap above tolerance, MuJoCo warning).

    Attributes
    ----------
    time : float
        Simulation time at detection, s.
    cause : str
        Short description of the cause.
    """

    def __init__(self, time: float, cause: str):
        super().__init__(f"simulation diverged at t = {time:.4f} s: {cause}")
        self.time = time
        self.cause = cause
