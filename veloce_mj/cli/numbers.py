"""Argument types for numbers on the command line: finite, with their sign stated.

``type=float`` accepts ``nan``, ``inf`` and any sign: a ``--alpha1 nan`` would turn every
cost into the divergence penalty and write a "tuned" file. These types refuse such values
in argparse's own one-line error (exit 2), naming the option.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable

#: Largest magnitude accepted: beyond it no quantity of this workbench makes sense and
#: products overflow to inf (1e300 : 1e301 bounds).
MAX_MAGNITUDE = 1e12


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    if abs(value) > MAX_MAGNITUDE:
        raise argparse.ArgumentTypeError(f"expected |value| <= {MAX_MAGNITUDE:g}, got {text!r}")
    return value


def finite(text: str) -> float:
    """A finite number of magnitude at most :data:`MAX_MAGNITUDE`."""
    return _number(text)


def _bounded(check: Callable[[float], bool], what: str) -> Callable[[str], float]:
    def parse(text: str) -> float:
        value = _number(text)
        if not check(value):
            raise argparse.ArgumentTypeError(f"expected a {what} number, got {text!r}")
        return value

    parse.__name__ = what.replace(" ", "_")
    return parse


#: A finite number >= 0.
nonnegative = _bounded(lambda v: v >= 0, "non-negative")
#: A finite number > 0.
positive = _bounded(lambda v: v > 0, "positive")


#: Most worker processes a command starts: beyond it no machine has the cores, and the
#: operating system's handles overflow (``--jobs 2147483648`` was an OverflowError).
MAX_WORKERS = 1024


def count(lo: int, hi: int) -> Callable[[str], int]:
    """An argument type: a whole number in [lo, hi] (argparse's one-line error otherwise).

    Parameters
    ----------
    lo, hi : int
        Inclusive bounds.

    Returns
    -------
    callable
        The parser of the option's text.
    """

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(
                f"expected a whole number in [{lo}, {hi}], got {text!r}"
            )
        return value

    parse.__name__ = "count"
    return parse


#: Worker processes: [1, MAX_WORKERS].
workers = count(1, MAX_WORKERS)


def add_workers_option(parser: argparse.ArgumentParser, help_text: str) -> None:
    """``--workers N`` and its other spelling ``--jobs N`` (the CLI's convention for a
    command with a worker pool, docs/cli.md), parsed by :data:`workers` into
    ``args.workers``."""
    parser.add_argument(
        "--workers",
        "--jobs",
        dest="workers",
        type=workers,
        default=None,
        help=f"{help_text} (--jobs: the same)",
    )


def file_path(text: str) -> str:
    """An argument type: a path naming a file (not empty, not ending in a separator, not
    ``.`` or ``..``)."""
    import os

    name = os.path.basename(text.strip())
    if not text.strip() or text.endswith(("/", os.sep)) or name in ("", ".", ".."):
        raise argparse.ArgumentTypeError(f"expected a file path, got {text!r}")
    return text
