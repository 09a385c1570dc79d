"""One progress display for every long command (run, tune, sweep, report), on ``tqdm``.

On a terminal: tqdm's live bar (rate, elapsed, remaining). Elsewhere (CI logs, pipes): the
same line as plain text at every ``every_percent`` of the work and at the end, so that a log
shows progress without carriage returns. Written to stderr; stdout stays for results.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

from tqdm import tqdm


class Progress:
    """Progress of ``total`` units of work (``label`` in front, ``unit`` after the counts).

    Parameters
    ----------
    label : str
        What runs (scenario name, "tune", "sweep", "report").
    total : int
        Units of work.
    unit : str, optional
        Name of a unit ("%", " runs", " iterations").
    enabled : bool, optional
        False shows nothing (``--quiet``).
    stream : TextIO, optional
        Where to write (default stderr).
    every_percent : float, optional
        Plain-text mode: a line each time this much more is done.
    initial : int, optional
        Units already done (a resumed run).
    """

    def __init__(
        self,
        label: str,
        total: int,
        unit: str = "",
        enabled: bool = True,
        stream: TextIO | None = None,
        every_percent: float = 25.0,
        initial: int = 0,
    ) -> None:
        self.label, self.total, self.unit, self.enabled = label, max(int(total), 0), unit, enabled
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.every = max(1, int(round(self.total * every_percent / 100.0)))
        self.initial, self.done, self._printed = initial, initial, initial
        self.t0 = time.perf_counter()
        self.bar: tqdm | None = None
        # a percentage needs no counts or rate: "label:  50%|#####     | [00:01<00:01]"
        self.format = "{l_bar}{bar}| [{elapsed}<{remaining}{postfix}]" if unit == "%" else None
        if enabled and self.tty:
            self.bar = tqdm(
                total=self.total,
                initial=initial,
                desc=label,
                unit=unit.strip() or "it",
                file=self.stream,
                dynamic_ncols=True,
                leave=True,
                bar_format=self.format,
            )

    def update(self, done: int, postfix: str = "") -> None:
        """Set the units done to ``done`` (absolute), with an optional short status."""
        if not self.enabled:
            return
        done = min(int(done), self.total)
        if self.bar is not None:
            if postfix:  # before the update, which redraws: the text shows with its count
                self.bar.set_postfix_str(postfix, refresh=False)
            self.bar.update(done - self.bar.n)
            if done >= self.total:
                self.close()
            return
        self.done = done
        if done - self._printed >= self.every or (done >= self.total > self._printed):
            self._printed = done
            meter = tqdm.format_meter(
                done - self.initial,
                self.total - self.initial,
                time.perf_counter() - self.t0,
                prefix=self.label,
                unit=self.unit.strip() or "it",
                postfix=postfix or None,
                bar_format=self.format,
            )
            print(meter, file=self.stream, flush=True)

    def status(self, text: str) -> None:
        """Show ``text`` (a phase: "compile", "write") now, without changing the count: the
        live bar's postfix, or one plain line ``label: text``."""
        if not self.enabled:
            return
        if self.bar is not None:
            self.bar.set_postfix_str(text, refresh=True)
        else:
            print(f"{self.label}: {text}", file=self.stream, flush=True)

    def close(self) -> None:
        """Close the live bar (a no-op in plain-text mode or when closed)."""
        if self.bar is not None:
            self.bar.close()
            self.bar = None
