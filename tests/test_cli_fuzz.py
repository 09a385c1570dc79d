"""Every command's arguments at hostile values (issue 28): each option and positional of
every ``veloce`` command (read from the parser itself, so a new option is covered the day
it lands) given NaN, infinities, signs, huge and tiny numbers, garbage, empty, very long
and separator-only strings, paths that cannot be written, one at a time, on a cheap valid
command line of that command. Every case ends in exit 0, 2 or 3 with no traceback and no
internal error, within :data:`BOUND_S` seconds (a hang fails: an interval timer interrupts
it). ``veloce view`` is left out: a valid value opens its window (its refusals are in
tests/test_view.py).

The whole product of cases is a long test (``-m slow``); the default suite draws a sample
with hypothesis.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import signal
import warnings
from collections.abc import Iterator
from pathlib import Path

import pytest
from helpers import short_run_log, small_sweep_spec
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from veloce_mj.cli import build_parser, main

#: A case running longer than this (s) is a hang.
BOUND_S = 120.0
#: Hostile values of every kind (no NUL: a command line cannot carry one, the strings of
#: execve end there; scenario files can, tests/test_hardening.py).
VALUES = (
    "nan", "inf", "-inf", "-1", "0", "1e300", "-6.5e-1", "abc", "1e-300", "", " ", "\n",
    "x" * 5000, "1:2:3", ",", "0x10", "1e-9", "2147483648", "-0", "ideal,", "../..",
    "/proc/self/x", "/etc/passwd",
)  # fmt: skip

DOCS = Path(__file__).resolve().parents[1] / "docs"

#: A cheap valid command line per command ({out}, {log}, {spec}: filled per case).
BASES: dict[str, list[str]] = {
    "ik": ["ik", "0", "0", "-0.65", "0"],
    "fk": ["fk", "0", "0", "0", "0"],
    "model check": ["model", "check"],
    "dynamics compare": ["dynamics", "compare", "--duration", "0.1", "--no-forward", "--quiet"]
    + ["--out", "{out}"],
    "dynamics bound": ["dynamics", "bound", "--grid", "3", "--out", "{out}"],
    "fractional bode": ["fractional", "bode", "--out", "{out}"],
    "fractional step": ["fractional", "step", "--out", "{out}"],
    "run": ["run", "pd_ff", "--duration", "0.05", "--no-plots", "--no-mcap", "--quiet"]
    + ["--out", "{out}"],
    "scenarios": ["scenarios"],
    "replay": ["replay", "{log}", "--no-plots", "--out", "{out}"],
    "report": ["report", "--plant", "ideal", "--cases", "mrac_pd_io+pd_ff", "--parts", "none"]
    + ["--duration", "0.02", "--no-case-plots", "--jobs", "1", "--quiet", "--out", "{out}"],
    "tune": ["tune", "pd_ff", "--params", "kp", "--bounds", "400:700", "--particles", "2"]
    + ["--iterations", "1", "--workers", "1", "--duration", "0.05", "--out", "{out}"],
    "sweep": ["sweep", "{spec}", "--workers", "1", "--quiet", "--out", "{out}"],
    "l1 check": ["l1", "check"],
    "workspace": ["workspace", "--x", "0:0.05", "--y", "0:0.05", "--z", "-0.65:-0.6"]
    + ["--s", "0", "--step", "0.025", "--no-plots", "--quiet", "--out", "{out}"],
    "bench": ["bench", "--from-json", "{out}/missing.json"],
    # the leaderboard pages from the docs' league.json: every option parsed, nothing run
    "league": ["league", "--from", str(DOCS), "--docs", "{out}/board.md", "--quiet"],
    "identify": ["identify", "{log}", "--out", "{out}"],
    "design excitation": ["design", "excitation", "--moves", "4", "--iterations", "2"]
    + ["--candidates", "1", "--quiet", "--out", "{out}/excitation.toml"],
    "render": ["render", "{log}", "--time", "0.1", "--size", "64x48", "--quiet"]
    + ["--out", "{out}/still.png"],
}


def _commands(parser: argparse.ArgumentParser, prefix: tuple[str, ...] = ()) -> Iterator:
    """(command words, its parser) of every leaf command."""
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        yield prefix, parser
    for a in subs:
        for name, sub in a.choices.items():
            yield from _commands(sub, (*prefix, name))


def arguments() -> list[tuple[str, str]]:
    """(command, option string or positional index) of every argument taking a value."""
    out = []
    for words, parser in _commands(build_parser()):
        command = " ".join(words)
        if command == "view":
            continue
        assert command in BASES, f"a new command without a fuzz base: {command}"
        k = 0
        for a in parser._actions:
            if a.nargs == 0 or isinstance(a, argparse._HelpAction):
                continue
            if a.option_strings:
                out.append((command, a.option_strings[-1]))
            else:
                out.append((command, str(k)))
                k += 1
    return out


ARGUMENTS = arguments()


def argv_of(command: str, argument: str, value: str, folder: Path, log: Path) -> list[str]:
    """The base line of ``command`` with ``argument`` set to ``value``."""
    spec = small_sweep_spec(folder)
    fill = {"{out}": str(folder / "o"), "{log}": str(log), "{spec}": str(spec)}
    argv = [next((a.replace(k, v) for k, v in fill.items() if k in a), a) for a in BASES[command]]
    words = len(command.split())
    if argument.isdigit():  # a positional: the bases give them right after the command
        argv[words + int(argument)] = value
    elif argument in argv:
        argv[argv.index(argument) + 1] = value
    else:
        argv += [argument, value]
    return argv


class Hang(BaseException):
    """Raised by the interval timer in a case that outlived :data:`BOUND_S`."""


def run_case(argv: list[str], folder: Path) -> tuple[int, str]:
    """``main(argv)`` in ``folder``, bounded by :data:`BOUND_S`: (exit code, stderr, with
    every ``RuntimeWarning`` raised written into it: numeric trouble a user would see)."""

    def hang(signum: int, frame: object) -> None:
        raise Hang(argv)

    old_cwd, old_handler = Path.cwd(), signal.signal(signal.SIGALRM, hang)
    err = io.StringIO()
    os.chdir(folder)
    signal.setitimer(signal.ITIMER_REAL, BOUND_S)
    try:
        with (
            contextlib.redirect_stderr(err),
            contextlib.redirect_stdout(io.StringIO()),
            warnings.catch_warnings(record=True) as caught,
        ):
            warnings.simplefilter("always", RuntimeWarning)
            try:
                code = main(argv)
            except SystemExit as exc:  # argparse's own refusals
                code = int(exc.code or 0)
        for w in caught:
            if issubclass(w.category, RuntimeWarning):
                err.write(f"RuntimeWarning: {w.message} ({w.filename}:{w.lineno})\n")
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old_handler)
        os.chdir(old_cwd)
    return code, err.getvalue()


#: Address space a fuzzed command may take, bytes: a case allocating beyond it fails as a
#: MemoryError naming itself (an internal error), instead of the machine's OOM killer
#: ending the whole suite (``dynamics bound --grid 2147483648`` took 23 GiB).
ADDRESS_SPACE = 12 * 2**30


@pytest.fixture(autouse=True)
def _bounded_memory() -> Iterator[None]:
    import resource

    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    limit = ADDRESS_SPACE if hard == resource.RLIM_INFINITY else min(ADDRESS_SPACE, hard)
    resource.setrlimit(resource.RLIMIT_AS, (limit, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


@pytest.fixture(scope="module")
def log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return short_run_log(tmp_path_factory.mktemp("log"))


def check(command: str, argument: str, value: str, folder: Path, log: Path) -> None:
    argv = argv_of(command, argument, value, folder, log)
    code, err = run_case(argv, folder)
    assert code in (0, 2, 3), (argv[:12], code, err[-2000:])
    assert "Traceback" not in err and "internal error" not in err, (argv[:12], err[-2000:])
    assert "RuntimeWarning" not in err, (argv[:12], err[-2000:])


def test_every_command_has_a_fuzz_base():
    """The parser's commands are those of :data:`BASES` (and view): a new command cannot
    land without its fuzz base."""
    commands = {c for c, _ in ARGUMENTS} | {"scenarios"}
    assert commands == set(BASES), set(BASES) ^ commands


@pytest.mark.slow  # every command's base line once: a report, a tune, a sweep among them
def test_every_base_runs(log, tmp_path):
    """Each base line ends 0 (``bench --from-json`` of a missing file: 2; ``identify`` of a
    short run: 2): the hostile cases start from a line that works."""
    for command in BASES:
        folder = tmp_path / command.replace(" ", "_")
        folder.mkdir()
        argv = argv_of(command, "--none", "", folder, log)[:-2]  # the base line alone
        code, err = run_case(argv, folder)
        assert code == (2 if command in ("bench", "identify") else 0), (command, err)


@settings(
    max_examples=20,  # the slow step runs every argument at every value
    derandomize=True,  # the same sample on every machine and run: a failure reproduces
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(st.sampled_from(ARGUMENTS), st.sampled_from(VALUES))
def test_a_sample_of_hostile_arguments_ends_as_promised(tmp_path_factory, log, argument, value):
    check(*argument, value, tmp_path_factory.mktemp("case"), log)


@pytest.mark.slow  # every argument of every command at every hostile value
@pytest.mark.parametrize("command, argument", ARGUMENTS)
def test_every_hostile_value_of_every_argument_ends_as_promised(command, argument, log, tmp_path):
    for i, value in enumerate(VALUES):
        folder = tmp_path / str(i)
        folder.mkdir()
        check(command, argument, value, folder, log)
