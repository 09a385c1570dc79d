"""A full disk is one behaviour (issue 28): every command that writes, with every file it
opens for writing in its output folder failing as a full disk does (ENOSPC, injected in
the process: :func:`helpers.full_disk`; the folder's write probe passes, so the disk fills
during the command), ends with one line naming a path in the folder, exit 2, and leaves no
file there. ``veloce identify`` is covered in ``tests/test_identification_runs.py`` (its
log is that module's), the plot worker's own writes in ``tests/test_plot_worker.py``.
"""

from __future__ import annotations

import contextlib
import io
from collections.abc import Callable
from pathlib import Path

import pytest
from helpers import full_disk, short_run_log, small_sweep_spec

from veloce_mj.cli import main


@pytest.fixture(scope="module")
def log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A short run's MCAP log (replay, render)."""
    return short_run_log(tmp_path_factory.mktemp("log"))


def _sweep(tmp: Path, out: Path) -> list[str]:
    return ["sweep", str(small_sweep_spec(tmp)), "--workers", "1", "--quiet", "--out", str(out)]


#: Every writing command in a cheap form: (tmp folder, output folder, log) -> argv.
COMMANDS: dict[str, Callable[[Path, Path, Path], list[str]]] = {
    "run": lambda t, o, lg: (
        ["run", "pd_ff", "--duration", "0.05", "--no-plots", "--no-mcap"]
        + ["--quiet", "--out", str(o)]
    ),
    "replay": lambda t, o, lg: ["replay", str(lg), "--no-plots", "--out", str(o)],
    "report": lambda t, o, lg: (
        ["report", "--plant", "ideal", "--cases", "mrac_pd_io+pd_ff"]
        + ["--parts", "none", "--duration", "0.02", "--no-case-plots", "--jobs", "1", "--quiet"]
        + ["--out", str(o)]
    ),
    "tune": lambda t, o, lg: (
        ["tune", "pd_ff", "--params", "kp", "--bounds", "400:700"]
        + ["--particles", "2", "--iterations", "1", "--workers", "1", "--duration", "0.05"]
        + ["--out", str(o)]
    ),
    "sweep": lambda t, o, lg: _sweep(t, o),
    "workspace": lambda t, o, lg: (
        ["workspace", "--x", "0:0.05", "--y", "0:0.05"]
        + ["--z", "-0.65:-0.6", "--s", "0", "--step", "0.025", "--quiet"]
        + ["--out", str(o)]
    ),
    "fractional bode": lambda t, o, lg: ["fractional", "bode", "--out", str(o)],
    "fractional step": lambda t, o, lg: ["fractional", "step", "--out", str(o)],
    "dynamics compare": lambda t, o, lg: (
        ["dynamics", "compare", "--duration", "0.1"] + ["--no-forward", "--quiet", "--out", str(o)]
    ),
    "dynamics bound": lambda t, o, lg: ["dynamics", "bound", "--grid", "3", "--out", str(o)],
    "design excitation": lambda t, o, lg: (
        ["design", "excitation", "--moves", "4"]
        + ["--iterations", "2", "--candidates", "1", "--quiet", "--out", str(o / "excitation.toml")]
    ),
    "render": lambda t, o, lg: (
        ["render", str(lg), "--time", "0.1", "--size", "64x48"]
        + ["--quiet", "--out", str(o / "still.png")]
    ),
}


#: Commands whose run is a campaign (seconds each): their second-write case is a long test.
CAMPAIGNS = {"report", "tune", "sweep"}


@pytest.mark.parametrize(
    "command, written",
    [
        pytest.param(
            command,
            written,
            marks=[pytest.mark.slow] if written and command in CAMPAIGNS else [],
            id=f"{command}-{'second' if written else 'first'}-write",
        )
        for command in COMMANDS
        for written in (0, 1)
    ],
)
def test_a_disk_that_fills_during_a_command_is_one_line_exit_2(
    command: str, written: int, log: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The disk full from the command's first output file on, or from its second (the
    first written whole): exit 2, one line naming a path in the folder, no temporary or
    partial file left (only the files written before the disk filled); a command with a
    single output file has no second case (it ends 0 there, its output whole)."""
    out = tmp_path / "out"
    argv = COMMANDS[command](tmp_path, out, log)
    kept: list[Path] = []

    def spare(path: Path) -> bool:  # the first ``written`` files opened: let through
        if path in kept or len(kept) < written:
            if path not in kept:
                kept.append(path)
            return True
        return False

    full_disk(monkeypatch, out, spare)
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(argv)
    lines = err.getvalue().strip().splitlines()
    left = sorted(p for p in out.rglob("*") if p.is_file()) if out.exists() else []
    assert not [p for p in left if p.name.endswith(".tmp")], left  # no temporary file
    assert len(left) <= written, left  # only what was written before the disk filled
    if written and code == 0:  # one output only: it was written whole
        assert len(kept) == 1 and len(left) == 1, (kept, left)
        return
    assert code == 2, (code, err.getvalue())
    assert len(lines) == 1 and "No space left on device" in lines[0], lines
    assert str(out) in lines[0], lines  # names the path
