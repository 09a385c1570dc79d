"""The controller league: tasks as data, the ranking's rules, and a small league end to end.

References: the ranking against hand-computed geometric means and ratios (exact, 1e-12
relative); a league's per-task RMSE_c against the same run made by the Python API
(bit-identical: same scenario, same seed, same process); the intervals against scipy's
Student interval (1e-12 relative). The end-to-end league is tiny (0.3 s tasks, a budget of 4
evaluations, 2 seeds): it checks the contract, the cache and the plug-in door, not figures.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from veloce_mj.control import controller as ctl
from veloce_mj.engine.scenario import load
from veloce_mj.errors import ScenarioError
from veloce_mj.league import leaderboard
from veloce_mj.league.entries import select_entries
from veloce_mj.league.league import LeagueOptions, run_league
from veloce_mj.league.ranking import Standing, rank_entries, standing
from veloce_mj.league.tasks import load_tasks, scenario_text
from veloce_mj.league.tuning import pso_budget
from veloce_mj.report.statistics import mean_interval

ROOT = Path(__file__).resolve().parents[1]
PLUGIN = ROOT / "examples" / "plain_pd.py"
ctl.load_plugins()

SMALL_TASKS = """
[scenario]
"seed" = 0
"duration" = 0.3
"trajectory.name" = "appendix6"
"trajectory.period" = 0.1
"simulation.control_period" = 1e-3
"plant.preset" = "hardware"
"plant.parameter_error" = 0.0

[tuning]
task = "path"
seed = 0

[task.path]
description = "three moves of the Appendix 6 path"

[task.generated]
description = "a generated path"
generate = { seed = 3, points = 4, period = 0.1 }
set = { "plant.parameter_error" = 0.1 }
"""


def test_the_shipped_tasks_are_the_issues_and_valid_scenarios(tmp_path: Path):
    ts = load_tasks()
    assert list(ts.tasks) == [
        "appendix6",
        "appendix6_fast",
        "payload",
        "unseen_path",
        "parameter_error",
    ]
    assert ts.tuning_task == "appendix6" and ts.weights == (1.0, 0.0)  # docs/league.md
    for task in ts.tasks.values():
        for quick in (False, True):
            path = tmp_path / f"{task.name}-{quick}.toml"
            path.write_text(scenario_text(task, "pd_ff", {}, quick=quick, name=task.name))
            scn = load(path)
            assert scn["plant"]["preset"] == "hardware"
            if quick:
                assert scn["duration"] <= 2.5
    assert load(tmp_path / "appendix6_fast-False.toml")["trajectory"]["period"] == 0.2
    assert load(tmp_path / "parameter_error-False.toml")["plant"]["parameter_error"] == 0.1
    assert load(tmp_path / "appendix6-False.toml")["plant"]["parameter_error"] == 0.0
    payload = load(tmp_path / "payload-False.toml")["plant"]["payload"]
    assert (payload["mass"], payload["start"], payload["toggle_period"]) == (2.0, 2.0, 2.0)


def test_the_generated_path_is_seeded_reachable_and_new():
    task = load_tasks().tasks["unseen_path"]
    a, b = task.keys(quick=False), task.keys(quick=False)
    assert a["trajectory.points"] == b["trajectory.points"]
    points = np.array(a["trajectory.points"])
    assert points.shape == (13, 4) and "trajectory.name" not in a
    from veloce_mj.trajectory import APPENDIX6_POINTS, check_points

    check_points(points)  # every waypoint reachable
    assert not any(np.allclose(p, q) for p in points for q in APPENDIX6_POINTS)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("[tuning]\ntask = 'a'\n", r"task: expected at least one \[task.NAME\]"),
        ("[task.a]\nset = {}\n[tuning]\ntask = 'a'\n", r"task.a.description: expected"),
        ("[task.a]\ndescription = 'x'\n[tuning]\ntask = 'b'\n", "tuning.task: expected one of"),
        ("[task.a]\ndescription = 'x'\nsets = {}\n[tuning]\ntask = 'a'\n", "task.a.sets"),
        ("[task.a]\ndescription = 'x'\ngenerate = {seed = 1}\n", "task.a.generate: expected"),
        ("[task.a]\ndescription = 'x'\n[tuning]\ntask = 'a'\nalpha2 = -1\n", "tuning.alpha2"),
        (
            "[task.a]\ndescription = 'x'\n[tuning]\ntask = 'a'\nalpha1 = 0\n",
            "tuning.alpha1: expected a weight > 0",
        ),
    ],
)
def test_a_bad_task_file_names_the_file_and_key(tmp_path: Path, text: str, match: str):
    path = tmp_path / "tasks.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError, match=match) as err:
        load_tasks(path)
    assert str(path) in str(err.value) and "\n" not in str(err.value)


def test_entries_are_the_registered_controllers_and_their_variants():
    names = [e.name for e in select_entries(None)]
    thesis = ["pd_ff", "mrac_pd_io", "mrac_pd_fo", "l1_ff_io", "l1_ff_fo_adaptation"]
    baselines = ["l1_ff_fo_filter", "slotine_li", "computed_torque", "sliding_mode"]
    assert set(thesis + baselines + ["super_twisting", "fopid"]) <= set(names)
    assert "mrac_pd" not in names and "l1_ff" not in names  # entered as their variants
    fo = {e.name: e for e in select_entries(["mrac_pd"])}
    assert set(fo) == {"mrac_pd_io", "mrac_pd_fo"}
    assert fo["mrac_pd_fo"].fixed == {"order": 0.8} and "order" not in fo["mrac_pd_fo"].tunable
    with pytest.raises(ScenarioError, match="unknown controller"):
        select_entries(["no_such_law"])


def test_pso_budget_splits_evaluations_within_the_budget():
    for budget, (n, it) in {4: (4, 1), 24: (4, 6), 30: (6, 5), 96: (12, 8), 125: (12, 10)}.items():
        cfg = pso_budget(budget)
        assert (cfg.n_particles, cfg.n_iterations) == (n, it)
        assert cfg.n_particles * cfg.n_iterations <= budget


def test_mean_interval_is_students():
    x = [0.3, 0.5, 0.45, 0.61]
    iv = mean_interval(x)
    lo, hi = stats.t.interval(0.95, len(x) - 1, loc=np.mean(x), scale=stats.sem(x))
    assert iv is not None
    assert (iv.lo, iv.hi) == (pytest.approx(lo, rel=1e-12), pytest.approx(hi, rel=1e-12))
    one = mean_interval([2.0])
    assert one is not None and one.lo == one.hi == 2.0


def _run(rmse: float, status: str = "completed") -> dict:
    return {
        "status": status,
        "metrics": {"rmse_c": rmse, "max_err_c": 2 * rmse, "iue": 1.0},
        "saturation_time_s": 0.0,
    }


def _standing(name: str, scale: float, diverge: str | None = None) -> Standing:
    """Two tasks whose RMSE_c differ by 4x, two seeds; ``scale`` multiplies both."""
    runs = {
        "a": {1: _run(0.1 * scale), 2: _run(0.1 * scale * 1.001)},
        "b": {1: _run(0.4 * scale), 2: _run(0.4 * scale * 1.001)},
    }
    if diverge:
        runs[diverge][2] = _run(math.nan, "diverged")
    return standing(name, runs)


def test_the_score_is_the_geometric_mean_over_tasks_per_seed():
    s = _standing("x", 1.0)
    assert s.scores[1] == pytest.approx(math.sqrt(0.1 * 0.4), rel=1e-12)
    assert s.scores[2] == pytest.approx(math.sqrt(0.1 * 0.4) * 1.001, rel=1e-12)
    assert s.tasks["a"]["rmse_cartesian_mm"]["mean"] == pytest.approx(0.1 * 1.0005, rel=1e-12)
    assert s.tasks["a"]["max_error_cartesian_mm"]["mean"] == pytest.approx(0.2001, rel=1e-12)


def test_ties_within_the_margin_share_a_rank_and_divergence_ranks_last():
    """A at 1; B 1.5 % worse: within the 2 % margin of A, tied; C 3 % worse than A (though
    within 2 % of B): its own rank, as ties are judged against the group's leader; D better
    than all but diverged on one task: after every clean entry."""
    entries = [
        _standing("C", 1.03),
        _standing("D", 0.5, diverge="b"),
        _standing("A", 1.0),
        _standing("B", 1.015),
    ]
    ranked = rank_entries(entries)
    assert [(s.entry, s.rank, s.tied_with) for s in ranked] == [
        ("A", 1, None),
        ("B", 1, "A"),
        ("C", 3, None),
        ("D", 4, None),
    ]
    assert ranked[-1].diverged == ["b"]


def _small_league(tmp_path: Path, controllers: tuple[str, ...], lines: list[str]) -> dict:
    tasks = tmp_path / "tasks.toml"
    tasks.write_text(SMALL_TASKS)
    opts = LeagueOptions(
        controllers=controllers,
        seeds=2,
        budget=4,
        workers=1,
        out=tmp_path / "league",
        task_file=tasks,
        command="test",
    )
    return run_league(opts, lambda stage, msg: lines.append(f"{stage}: {msg}"))


def test_a_small_league_end_to_end_with_a_plugin_and_its_cache(tmp_path: Path):
    """A plug-in enters with one command (VELOCE_PLUGINS, a separate process); a second
    league over the same folder with one more controller runs only that one; the figures in
    league.json are the runs' own (the API's run of the same scenario, bit for bit)."""
    (tmp_path / "tasks.toml").write_text(SMALL_TASKS)
    env = {**os.environ, "VELOCE_PLUGINS": str(PLUGIN)}
    cmd = [sys.executable, "-m", "veloce_mj", "league", "--controllers", "plain_pd"]
    cmd += ["--task-file", str(tmp_path / "tasks.toml"), "--budget", "4", "--seeds", "2"]
    cmd += ["--workers", "1", "--out", str(tmp_path / "league"), "--json", "--quiet"]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    first = json.loads(proc.stdout)
    [plain] = first["entries"]
    assert (plain["controller"], plain["tuned"], plain["rank"], plain["params"]) == (
        "plain_pd",
        False,
        1,
        {},
    )

    ctl.load_plugin(str(PLUGIN))
    lines: list[str] = []
    doc = _small_league(tmp_path, ("plain_pd", "pd_ff"), lines)
    evaluated = [line for line in lines if line.startswith("evaluate")]
    assert len(evaluated) == 4 and all("pd_ff on" in line for line in evaluated), evaluated
    assert any(line.startswith("tune: [1/2] pd_ff: iteration") for line in lines)
    assert not any("plain_pd: iteration" in line for line in lines)

    on_disk = json.loads((tmp_path / "league" / "league.json").read_text())
    assert on_disk == json.loads(json.dumps(doc))
    for name in ("leaderboard.md", "tasks.png", "error_vs_effort.png"):
        assert (tmp_path / "league" / name).stat().st_size > 0
    by_name = {e["controller"]: e for e in doc["entries"]}
    assert sorted(e["rank"] for e in doc["entries"]) in ([1, 1], [1, 2])
    pd = by_name["pd_ff"]
    assert pd["tuned"] and pd["tuning"]["n_evaluations"] == 4
    assert pd["tuning"]["cost_tuned"] <= pd["tuning"]["cost_defaults"]
    for key, spec in ctl.REGISTRY["pd_ff"].TUNABLE.items():
        assert spec.lo <= pd["params"][key] <= spec.hi
    assert by_name["plain_pd"]["tasks"] == plain["tasks"]  # reused, not run again

    import veloce_mj as vm

    path = tmp_path / "league" / "tasks" / "generated.toml"
    rmse = [
        vm.run(path, seed=seed, controller={"name": "pd_ff", "params": pd["params"]}).metrics[
            "rmse_cartesian_mm"
        ]
        for seed in (1, 2)
    ]
    cell = pd["tasks"]["generated"]["rmse_cartesian_mm"]
    assert cell["mean"] == float(np.mean(rmse)) and cell["lo"] <= cell["mean"] <= cell["hi"]
    assert len(set(rmse)) == 2  # the seed draws the parameter error: two different runs

    table = leaderboard.leaderboard_table(doc)
    assert table.count("\n") == 4 and "`pd_ff`" in table and "untuned" in table


def test_readme_block_is_replaced_in_place(tmp_path: Path):
    doc = {
        "command": "veloce league --quick",
        "date": "2026-12-24",
        "machine": "m",
        "tasks": {"a": "task a"},
        "entries": [
            {
                "controller": "x",
                "rank": 1,
                "tied_with": None,
                "tuned": True,
                "score": {"mean": 1.0, "lo": 0.9, "hi": 1.1, "n": 2},
                "tasks": {"a": {"rmse_cartesian_mm": {"mean": 1.0, "lo": 0.9, "hi": 1.1}}},
                "diverged": [],
            }
        ],
    }
    readme = tmp_path / "README.md"
    readme.write_text("# t\n\nbefore\n")
    leaderboard.update_readme(doc, readme)
    once = readme.read_text()
    leaderboard.update_readme(doc, readme)
    assert readme.read_text() == once and once.startswith("# t\n\nbefore\n")
    assert once.count(leaderboard.README_BEGIN) == 1 and "| 1 | `x` | yes |" in once


def test_the_readme_shows_the_leaderboard_of_the_docs():
    """The README's block is what ``veloce league --from docs --readme README.md`` writes
    from the league.json kept in the docs, and the leaderboard page is that league's."""
    doc = json.loads((ROOT / "docs" / "league.json").read_text())
    page = (ROOT / "docs" / "leaderboard.md").read_text()
    figures = [f"images/league_{name}" for name in leaderboard.FIGURES]
    assert page == leaderboard.leaderboard_markdown(doc, figures)
    assert all((ROOT / "docs" / f).is_file() for f in figures)
    assert leaderboard.readme_block(doc) in (ROOT / "README.md").read_text()
    assert len(doc["entries"]) >= 11 and not doc["quick"]


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["--controllers", "no_such_law"], "unknown controller"),
        (["--tasks", "nope"], "unknown task"),
        (["--budget", "2"], "--budget"),
        (["--from", "nowhere", "--docs", "x.md"], "--from: cannot read"),
        (["--from", "nowhere"], "--from needs --docs or --readme"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path: Path, args: list[str], match: str):
    proc = subprocess.run(
        [sys.executable, "-m", "veloce_mj", "league", *args, "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert match in lines[-1] and "Traceback" not in proc.stderr
    if not lines[-1].startswith("veloce league: error: argument"):  # argparse: usage first
        assert len(lines) == 1, lines


@pytest.mark.slow  # two leagues in fresh processes (the batch stop itself: the test below)
def test_ctrl_c_keeps_what_finished_and_the_next_league_reuses_it(tmp_path: Path):
    """SIGINT once the first evaluation run is reported: exit 130; the same league started
    again tunes nothing and runs only the evaluations that had not finished."""
    import signal

    (tmp_path / "tasks.toml").write_text(SMALL_TASKS)
    cmd = [sys.executable, "-m", "veloce_mj", "league", "--controllers", "pd_ff"]
    cmd += ["--task-file", str(tmp_path / "tasks.toml"), "--budget", "4", "--seeds", "2"]
    cmd += ["--workers", "1", "--out", str(tmp_path / "league")]
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True)
    assert proc.stderr is not None
    seen = []
    for line in proc.stderr:  # blocks until the child writes: no clock in the test
        seen.append(line)
        if line.startswith("league evaluate: [1/4]"):
            proc.send_signal(signal.SIGINT)
            break
    rest = proc.stderr.read()
    assert proc.wait(timeout=300) == 130, "".join(seen) + rest
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr
    evaluated = [ln for ln in again.stderr.splitlines() if ln.startswith("league evaluate")]
    # the run in flight when the signal came is lost, and none after it was started: three left
    assert len(evaluated) == 3, again.stderr
    assert not any("iteration" in ln for ln in again.stderr.splitlines())


def test_every_batch_caller_stops_at_an_interrupted_run(monkeypatch: pytest.MonkeyPatch):
    """simulate() turns Ctrl-C into an "interrupted" result (veloce run keeps its outputs);
    the searches, campaigns, the report's and the league's runs and the bench end there."""
    import types

    from veloce_mj.design import scenario_task
    from veloce_mj.engine import simulation
    from veloce_mj.report.runner import Task, run_task

    cut = types.SimpleNamespace(status="interrupted", message="interrupted by the user (Ctrl-C)")
    monkeypatch.setattr(simulation, "simulate", lambda scenario, **kw: cut)
    with pytest.raises(KeyboardInterrupt):
        scenario_task.simulate_cached(load(ROOT / "scenarios" / "pd_ff.toml"))
    with pytest.raises(KeyboardInterrupt):
        run_task(Task(key="k", scenario=str(ROOT / "scenarios" / "pd_ff.toml")))
    done = types.SimpleNamespace(status="completed")
    assert simulation.end_batch_if_interrupted(done) is done
