"""The machine's available memory, for the size checks made before any work.

A command that derives an array's size from its input (a run's ticks, a trajectory's
samples) compares its estimate with the memory the kernel says is available
(``MemAvailable`` of ``/proc/meminfo``) before allocating, and refuses in one line
(:func:`check_fits`), instead of a MemoryError or a machine that swaps.
"""

from __future__ import annotations

from veloce_mj.errors import VeloceError

#: Share of the available memory one command may plan to use.
SHARE = 0.8

#: Most poses a grid of poses may hold (a workspace map, an input-gain bound): each costs
#: a few hundred bytes of measures or matrices, and the grid is allocated at once.
MAX_GRID_POINTS = 2_000_000


def available_bytes() -> int | None:
    """MemAvailable (bytes) from /proc/meminfo, or None where it cannot be read."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def check_fits(
    needed: float, what: str, advice: str, error: type[VeloceError] = VeloceError
) -> None:
    """Refuse a plan of ``needed`` bytes above :data:`SHARE` of the available memory.

    Parameters
    ----------
    needed : float
        The estimate, bytes.
    what : str
        What needs it, the start of the message ("duration: a 10 s run at ...").
    advice : str
        What to change, the end of the message.
    error : type, optional
        The error raised (a :class:`~veloce_mj.errors.VeloceError`).

    Raises
    ------
    VeloceError
        The estimate does not fit (where the available memory can be read).
    """
    available = available_bytes()
    if available is not None and needed > SHARE * available:
        raise error(
            f"{what} needs about {_gib(needed)} GiB, more than the "
            f"{_gib(available)} GiB available ({advice})"
        )


def _gib(n_bytes: float) -> str:
    """Bytes in GiB, one decimal (three significant digits when huge)."""
    gib = n_bytes / 2**30
    return f"{gib:.1f}" if gib < 1e4 else f"{gib:.3g}"
