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
