"""Conventions every ``veloce`` command keeps (docs/cli.md): a closed pipe ends quietly."""

from __future__ import annotations

import subprocess
import sys
import time

import pytest


@pytest.mark.parametrize(
    "args", [["scenarios", "--json"], ["scenarios"], ["--help"], ["fk", "0.1", "0.2", "0.3", "0.4"]]
)
def test_a_closed_pipe_ends_quietly_with_0(args):
    """The reader leaves before the command writes (``veloce scenarios --json | head -c 0``):
    exit 0 and nothing on stderr, as Unix tools do (it was ``internal error:
    BrokenPipeError``, exit 1)."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "veloce_mj.cli", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()  # the reader is gone before the first write
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 0, err
    assert err == ""


def test_the_closed_pipe_check_can_fail():
    """Without the handling, a write to a closed pipe is an error: the check above sees it."""
    code = "import sys, time; time.sleep(0.3); print('x' * 100000); sys.stdout.flush()"
    proc = subprocess.Popen(
        [sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()
    time.sleep(0.01)
    assert proc.wait(timeout=60) != 0 and "BrokenPipeError" in proc.stderr.read().decode()


def test_an_unknown_camera_is_refused_before_the_run(tmp_path):
    """``render pd_ff --camera nope``: one line naming the cameras, exit 2, nothing
    simulated (no progress line, no output)."""
    out = tmp_path / "r.mp4"
    proc = subprocess.run(
        [sys.executable, "-m", "veloce_mj.cli", "render", "pd_ff", "--camera", "nope"]
        + ["--out", str(out)],
        capture_output=True,
        text=True,
        env={**__import__("os").environ, "MUJOCO_GL": "egl"},
    )
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip().splitlines() == [
        "veloce: error: --camera nope: the scene has no such camera "
        "(cameras: front, side, top, plate)"
    ]
    assert not out.exists()


def test_scenarios_lists_labelled_columns_and_every_timestep():
    """The text has a header; the JSON gives each scenario's physics step in seconds (the
    model's when the scenario does not set one, as the text shows it)."""
    import json

    text = subprocess.run(
        [sys.executable, "-m", "veloce_mj.cli", "scenarios"], capture_output=True, text=True
    ).stdout.splitlines()
    assert text[0].split()[:4] == ["name", "control", "/", "physics"]
    rows = json.loads(
        subprocess.run(
            [sys.executable, "-m", "veloce_mj.cli", "scenarios", "--json"],
            capture_output=True,
            text=True,
        ).stdout
    )
    steps = {r["name"]: r["timestep_s"] for r in rows}
    assert all(isinstance(v, float) and v > 0 for v in steps.values()), steps
    pd_ff = next(line for line in text if line.startswith("pd_ff "))
    assert f"/ {1e3 * steps['pd_ff']:g} ms" in pd_ff


@pytest.mark.parametrize(
    ("args", "folder"),
    [
        ([], "pd_ff"),
        (["--preset", "ideal"], "pd_ff"),  # the scenario's own preset: its own folder
        (["--preset", "hardware"], "pd_ff-hardware"),
        (["--plant", "reduced"], "pd_ff-reduced"),  # another plant model (runs interpreted)
    ],
)
def test_a_variant_run_gets_its_own_default_folder(tmp_path, args, folder):
    """``veloce run pd_ff --preset hardware`` does not overwrite ``runs/pd_ff``."""
    from veloce_mj.cli import main

    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(tmp_path)
        code = main(
            ["run", "pd_ff", "--duration", "0.05", "--no-plots", "--no-mcap", "--quiet"] + args
        )
    assert code == 0
    assert [p.name for p in (tmp_path / "runs").iterdir()] == [folder]


def test_run_json_prints_what_metrics_json_holds(tmp_path, capsys):
    """``veloce run --json``: one JSON document, metrics.json's content and the folder."""
    import json

    from veloce_mj.cli import main

    out = tmp_path / "r"
    args = ["run", "pd_ff", "--duration", "0.05", "--no-plots", "--no-mcap", "--quiet", "--json"]
    assert main([*args, "--out", str(out)]) == 0
    printed = json.loads(capsys.readouterr().out)
    written = json.loads((out / "metrics.json").read_text())
    assert printed.pop("out") == str(out) and printed == written


def _out_options():
    """(command, default, help) of every ``--out`` option, read from the parser."""
    import argparse

    from veloce_mj.cli import build_parser

    found = []

    def walk(parser, prefix):
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, sub in action.choices.items():
                    walk(sub, [*prefix, name])
            elif "--out" in action.option_strings:
                found.append((" ".join(prefix), action.default, action.help or ""))

    walk(build_parser(), [])
    return found


def test_every_default_output_follows_the_one_rule():
    """docs/cli.md's rule: what a command makes from nothing goes under runs/; what it
    derives from a run's log goes into that run's folder. Every --out option of every
    command (13 today) says which, in its default or its help."""
    found = _out_options()
    assert len(found) >= 13, found
    for command, default, text in found:
        if default is not None:
            assert str(default).startswith("runs/"), (command, default)
        else:
            assert "runs/" in text or "log" in text, (command, text)
    derived = {c for c, d, t in found if d is None and "runs/" not in t}
    assert derived == {"replay"}, derived  # render names both: next to a log, else runs/


def _leaf_commands():
    """(command, option strings) of every leaf command of the parser."""
    import argparse

    from veloce_mj.cli import build_parser

    found = []

    def walk(parser, prefix):
        subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        if not subs:
            found.append((" ".join(prefix), {o for a in parser._actions for o in a.option_strings}))
        for action in subs:
            for name, sub in action.choices.items():
                walk(sub, [*prefix, name])

    walk(build_parser(), [])
    return found


def test_every_reporting_command_has_json_and_every_pool_takes_jobs():
    """--json on every command but the interactive viewer; a command with a worker pool
    takes --jobs (tune and sweep keep --workers, the same option)."""
    commands = dict(_leaf_commands())
    assert len(commands) >= 20
    assert {c for c, opts in commands.items() if "--json" not in opts} == {"view"}
    pools = {c for c, opts in commands.items() if {"--jobs", "--workers"} & opts}
    assert pools >= {"report", "tune", "sweep", "workspace", "design excitation"}
    assert all("--jobs" in commands[c] for c in pools), pools


def test_fractional_step_and_sweep_dry_run_print_json(tmp_path, capsys):
    import json

    from helpers import small_sweep_spec

    from veloce_mj.cli import main

    out = tmp_path / "step"
    assert main(["fractional", "step", "--json", "--t-end", "0.5", "--out", str(out)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["file"] == str(out / "integrator_step_beta0.8.png") and len(doc["runs"]) == 2
    assert all(r["max_relative_error_fraction"] < 0.01 for r in doc["runs"])  # 0.17 %, 0.02 %
    assert main(["sweep", str(small_sweep_spec(tmp_path)), "--dry-run", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["runs"] >= 1 and isinstance(doc["swept"], list)
