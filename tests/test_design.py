"""Design tools (issue 8): PSO gain tuning on a simulated scenario, sweeps, workspace maps.

Simulated scenarios are shortened (0.3-0.6 s of PD-FF) so the file stays well under 90 s on
2 cores. PSO on known test functions is covered by tests/test_pso.py.
"""

from __future__ import annotations

import csv
import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from helpers_core import sphere

from veloce_mj import cli
from veloce_mj.design import workspace as ws
from veloce_mj.design.campaigns import sweep
from veloce_mj.design.campaigns.csv_file import read_rows
from veloce_mj.design.scenario_task import register_controllers
from veloce_mj.design.scoring import DIVERGED_PENALTY
from veloce_mj.design.tuning import pso
from veloce_mj.design.tuning import tune as tuning
from veloce_mj.design.tuning.cma_search import cma_minimize, cma_resume
from veloce_mj.design.tuning.cost import ScenarioCost
from veloce_mj.design.tuning.tuned_scenario import tuned_scenario_text
from veloce_mj.engine.scenario import load
from veloce_mj.errors import ParameterError, ScenarioError

ROOT = Path(__file__).resolve().parent.parent
PD_FF = ROOT / "scenarios" / "pd_ff.toml"
PARAMS = ["kp", "kd"]
BOUNDS = [(100.0, 3000.0), (1.0, 40.0)]
SHORT = 0.6  # s
SEED = 3  # with this seed the 2 x 2 search improves in its second iteration too
SMALL = pso.PSOConfig(n_particles=2, n_iterations=2)


def _veloce(monkeypatch, argv: list[str]) -> int:
    mods = [m for m in ("tune", "sweep", "workspace") if m not in cli.COMMAND_MODULES]
    monkeypatch.setattr(cli, "COMMAND_MODULES", [*cli.COMMAND_MODULES, *mods])
    return cli.main(argv)


# --------------------------------------------------------------------------- cost


def test_cost_is_eq_5_8_and_cache_is_exact():
    from veloce_mj.engine.simulation import simulate
    from veloce_mj.metrics import pso_cost

    register_controllers()
    x = np.array([600.0, 4.0])
    cached = ScenarioCost(PD_FF, PARAMS, duration=0.3)
    plain = ScenarioCost(PD_FF, PARAMS, duration=0.3, cache_feedforward=False)
    r = simulate(cached.scenario_at(x))
    J = pso_cost(r.t, r.q_d - r.q, r.torque, 1.0, 0.02)
    assert cached(x) == plain(x) == J  # bitwise: the cache changes nothing
    assert cached(x) == J  # second call: cache hit


def test_diverged_run_costs_a_finite_penalty():
    base = load(PD_FF).with_overrides({"duration": 0.3, "simulation.loop_gap_tolerance": 1e-12})
    cost = ScenarioCost(base, PARAMS)
    e = cost.evaluate(np.array([600.0, 4.0]))
    assert e.status == "diverged"
    assert math.isfinite(e.cost)
    assert DIVERGED_PENALTY <= e.cost <= 2 * DIVERGED_PENALTY
    # Through the PSO's process pool: no crash, finite costs.
    with pso.ProcessPoolEvaluator(cost, 2) as ev:
        costs = ev(np.array([[600.0, 4.0], [800.0, 5.0]]))
    assert np.all(np.isfinite(costs)) and np.all(costs >= DIVERGED_PENALTY)


def test_cost_rejects_unknown_parameter():
    cost = ScenarioCost(PD_FF, ["kp", "nope"], duration=0.3)
    with pytest.raises(ScenarioError, match="nope"):
        cost.check(np.array([600.0, 1.0]))


# --------------------------------------------------------------------------- tune


@pytest.fixture(scope="module")
def tuned(tmp_path_factory):
    """A 2-particle x 2-iteration PSO on 0.6 s of PD-FF over the process pool."""
    out = tmp_path_factory.mktemp("tune")
    res = tuning.tune(
        PD_FF,
        PARAMS,
        BOUNDS,
        config=SMALL,
        seed=SEED,
        workers=2,
        out=out,
        duration=SHORT,
        verify=True,
    )
    return res, out


def test_pso_lowers_J_from_its_start(tuned):
    res, out = tuned
    assert res.n_iterations == 2 and res.n_evaluations == 4
    assert res.initial == {"kp": 600.0, "kd": 4.0}
    assert res.best_cost < res.initial_cost  # better than the scenario's own gains
    assert res.history[1] < res.history[0]  # and the search itself improved
    assert all(lo <= res.best[k] <= hi for k, (lo, hi) in zip(PARAMS, BOUNDS, strict=True))
    # The written scenario carries exactly the tuned gains and reproduces the best J.
    s = load(res.scenario_path)
    assert s.name == "pd_ff_tuned"
    assert {k: s["controller"]["params"][k] for k in PARAMS} == res.best
    assert (
        ScenarioCost(s, PARAMS, duration=SHORT)(np.array([res.best[k] for k in PARAMS]))
        == res.best_cost
    )
    assert res.verified_cost is not None and math.isfinite(res.verified_cost)
    assert res.plot_path.stat().st_size > 0
    rows = list(csv.DictReader((out / "evaluations.csv").open()))
    assert len(rows) == 4 and min(float(r["J"]) for r in rows) == res.best_cost
    summary = json.loads((out / "tune.json").read_text())
    assert summary["best_cost"] == res.best_cost and summary["improved"]


def test_resume_continues_where_it_stopped(tuned, tmp_path):
    full, _ = tuned
    one = pso.PSOConfig(n_particles=2, n_iterations=1)
    first = tuning.tune(
        PD_FF, PARAMS, BOUNDS, config=one, seed=SEED, workers=1, out=tmp_path, duration=SHORT
    )
    assert first.n_iterations == 1 and first.history == full.history[:1]
    # Parameters, bounds and duration come from the checkpoint's metadata.
    resumed = tuning.tune(PD_FF, config=None, workers=1, out=tmp_path, resume=True, n_iterations=2)
    assert resumed.n_iterations == 2 and resumed.n_evaluations == 4
    assert resumed.history == full.history  # same seed: the same search as in one go
    assert resumed.best == full.best and resumed.best_cost == full.best_cost
    rows = list(csv.DictReader((tmp_path / "evaluations.csv").open()))
    assert [int(r["iteration"]) for r in rows] == [1, 1, 2, 2]
    with pytest.raises(ParameterError, match="bounds"):
        tuning.tune(PD_FF, PARAMS, [(1.0, 2.0), (1.0, 2.0)], workers=1, out=tmp_path, resume=True)
    # another scenario's checkpoint, or the same file edited since: refused, nothing written
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.is_file()}
    edited = tmp_path / "edited.toml"
    edited.write_text(PD_FF.read_text().replace("kp = 600.0", "kp = 601.0"))
    assert edited.read_text() != PD_FF.read_text()
    for other in (ROOT / "scenarios" / "mrac_pd_io.toml", edited):
        with pytest.raises(ParameterError, match="another scenario"):
            tuning.tune(other, config=None, workers=1, out=tmp_path, resume=True, n_iterations=3)
    after = {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.is_file() and p != edited}
    assert after == before


def test_tune_cli_writes_a_valid_scenario(monkeypatch, tmp_path, capsys):
    out = tmp_path / "cli"
    rc = _veloce(
        monkeypatch,
        [
            "tune",
            str(PD_FF),
            "--params",
            "kp,kd",
            "--bounds",
            "100:3000,1:40",
            "--particles",
            "2",
            "--iterations",
            "1",
            "--seed",
            "1",
            "--duration",
            "0.3",
            "--workers",
            "1",
            "--out",
            str(out),
            "--no-verify",
            "--set",
            "simulation.record_every=2",
        ],
    )
    assert rc == 0
    captured = capsys.readouterr()
    assert "iteration 1/1" in captured.err and "best J" in captured.err
    path = out / "pd_ff_tuned.toml"
    s = load(path)  # a valid scenario
    summary = json.loads((out / "tune.json").read_text())
    assert s["controller"]["params"] == summary["best"]
    assert s["duration"] is None  # the evaluation settings do not leak into the file
    assert s["simulation"]["record_every"] == 1
    assert path.read_text().startswith("# Tuned by `veloce tune`")
    # Bad input: one line, exit 2.
    assert (
        _veloce(
            monkeypatch,
            ["tune", str(PD_FF), "--params", "kp,kd", "--bounds", "5:1,1:2", "--out", str(out)],
        )
        == 2
    )
    assert "lo < hi" in capsys.readouterr().err


def test_tuned_scenario_text_keeps_the_layout():
    inline = PD_FF.read_text()
    out = tuned_scenario_text(inline, {"kp": 1234.5}, header="h")
    assert out.startswith("# h\n")
    data = tomllib.loads(out)
    assert data["controller"]["params"] == {"kp": 1234.5, "kd": 4.0}
    assert data["name"] == "pd_ff_tuned" and "# PD with Pinocchio" in out
    table = (
        'name = "x"\n[controller]\nname = "pd_ff"\n[controller.params]\nkp = 1.0\n'
        '[trajectory]\nname = "appendix6"\n'
    )
    data = tomllib.loads(tuned_scenario_text(table, {"kp": 3.0, "kd": 2.0}))
    assert data["controller"]["params"] == {"kp": 3.0, "kd": 2.0}
    dotted = 'name = "x"\ncontroller.name = "pd_ff"\ntrajectory = { name = "appendix6" }\n'
    data = tomllib.loads(tuned_scenario_text(dotted, {"kp": 3.0}))  # regenerated
    assert data == {
        "name": "x_tuned",
        "controller": {"name": "pd_ff", "params": {"kp": 3.0}},
        "trajectory": {"name": "appendix6"},
    }


def test_cma_es_alternative_resumes_exactly(tmp_path):
    pytest.importorskip("cma")
    ev = pso.SerialEvaluator(sphere)
    cfg = pso.PSOConfig(n_particles=8, n_iterations=40)
    full = cma_minimize(ev, [(-5, 5)] * 3, config=cfg, seed=1)
    assert full.best_cost < 1e-4
    ck = tmp_path / "cma.pkl"
    cma_minimize(
        ev,
        [(-5, 5)] * 3,
        config=pso.PSOConfig(n_particles=8, n_iterations=15),
        seed=1,
        checkpoint=ck,
    )
    resumed = cma_resume(ck, ev, n_iterations=40)
    np.testing.assert_array_equal(resumed.history, full.history)


def test_worker_pool_map_keeps_order_and_stream_sees_every_item():
    from veloce_mj.design.worker_pool import WorkerPool

    with WorkerPool(2) as pool:
        assert pool.map(sphere, [[1.0], [2.0], [3.0]]) == [1.0, 4.0, 9.0]
        seen: list[float] = []
        pool.stream(sphere, [[float(i)] for i in range(7)], seen.append, window=2)
    assert sorted(seen) == [float(i * i) for i in range(7)]


# --------------------------------------------------------------------------- sweep


def _spec(tmp_path: Path) -> Path:
    path = tmp_path / "spec.toml"
    path.write_text(f"""
[campaign]
name = "tiny"
base = {json.dumps(str(PD_FF))}
seeds = [0, 1]

[overrides]
duration = 0.3
"plant.position_noise" = 1e-4

[grid]
"plant.payload.mass" = [0.0, 5.0]
""")
    return path


def _rows(path: Path) -> dict[str, dict]:
    return {
        r["run_id"]: {k: v for k, v in r.items() if k != "wall_time_s"} for r in read_rows(path)
    }


@pytest.fixture(scope="module")
def process_sweep(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("sweep")
    res = sweep.run_campaign(_spec(tmp), tmp / "out", backend="process", workers=2)
    return res, tmp


def test_sweep_table_has_one_row_per_run(process_sweep):
    res, _ = process_sweep
    assert res.n_runs == 4 and res.n_done == 4 and res.n_skipped == 0
    rows = read_rows(res.csv_path)
    assert len(rows) == 4 and len({r["run_id"] for r in rows}) == 4
    assert {(r["plant.payload.mass"], r["seed"]) for r in rows} == {
        ("0.0", "0"),
        ("0.0", "1"),
        ("5.0", "0"),
        ("5.0", "1"),
    }
    assert all(r["status"] == "completed" and float(r["J"]) > 0 for r in rows)
    heavy = [float(r["rmse_cartesian_mm"]) for r in rows if r["plant.payload.mass"] == "5.0"]
    light = [float(r["rmse_cartesian_mm"]) for r in rows if r["plant.payload.mass"] == "0.0"]
    assert min(heavy) > max(light)  # 5 kg is felt
    by_seed = {r["seed"]: r["rmse_cartesian_mm"] for r in rows if r["plant.payload.mass"] == "0.0"}
    assert by_seed["0"] != by_seed["1"]  # seeds drive the noise
    assert res.summary_path.exists() and res.plot_path.exists()


def test_sweep_resumes_by_skipping_done_runs(process_sweep, tmp_path):
    res, _ = process_sweep
    lines = res.csv_path.read_text().splitlines(keepends=True)
    partial = tmp_path / "out"
    partial.mkdir()
    # Interrupted after two rows, the third torn mid-write.
    (partial / "runs.csv").write_text("".join(lines[:3]) + lines[3][:20])
    again = sweep.run_campaign(_spec(tmp_path), partial, workers=2)
    assert again.n_skipped == 2 and again.n_done == 2
    assert _rows(partial / "runs.csv") == _rows(res.csv_path)


@pytest.mark.slow
def test_sweep_rows_equal_across_backends(process_sweep, tmp_path):
    pytest.importorskip("ray")
    res, _ = process_sweep
    ray_res = sweep.run_campaign(_spec(tmp_path), tmp_path / "ray", backend="ray", workers=2)
    assert ray_res.n_done == 4
    assert _rows(ray_res.csv_path) == _rows(res.csv_path)


def test_sweep_spec_errors(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(
        f'[campaign]\nbase = {json.dumps(str(PD_FF))}\n[grid]\n"plant.payload.mass" = [0.0, 12.0]\n'
    )
    with pytest.raises(ScenarioError, match="plant.payload.mass"):
        sweep.load_spec(bad)
    bad.write_text(f"[campaign]\nbase = {json.dumps(str(PD_FF))}\nwhat = 1\n")
    with pytest.raises(ScenarioError, match="campaign.what"):
        sweep.load_spec(bad)


@pytest.mark.parametrize(
    "table, key",
    [
        ('name = "../.."', "campaign.name"),
        ('name = "/tmp/elsewhere"', "campaign.name"),
        ('name = "a\\u0000b"', "campaign.name"),
        ('name = ""', "campaign.name"),
    ],
)
def test_a_campaign_name_that_leaves_its_folder_is_refused(tmp_path, table, key):
    """A campaign's name names its folder and files: "../.." wrote runs.csv two levels
    above the working folder, an absolute name wherever it pointed."""
    bad = tmp_path / "bad.toml"
    bad.write_text(f"[campaign]\nbase = {json.dumps(str(PD_FF))}\n{table}\n")
    with pytest.raises(ScenarioError, match=f"{key}: expected a plain name"):
        sweep.load_spec(bad)


def test_a_variant_name_with_a_path_separator_is_refused(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(f'[campaign]\nbase = {json.dumps(str(PD_FF))}\n[[variants]]\nname = "a/b"\n')
    with pytest.raises(ScenarioError, match=r"variants\[0\]\.name: expected a plain name"):
        sweep.load_spec(bad)


def test_shipped_sweep_spec_and_cli_dry_run(monkeypatch, capsys):
    spec = sweep.load_spec(ROOT / "scenarios" / "sweeps" / "payload_sweep.toml")
    runs = spec.runs()
    assert len(runs) == 60 and len({r.run_id for r in runs}) == 60
    masses = {r.overrides["plant.payload.mass"] for r in runs}
    assert min(masses) == 0.0 and max(masses) == 10.0
    assert (
        _veloce(
            monkeypatch,
            ["sweep", str(ROOT / "scenarios" / "sweeps" / "payload_sweep.toml"), "--dry-run"],
        )
        == 0
    )
    assert "60 runs" in capsys.readouterr().out


def test_random_sampling_is_seeded(tmp_path):
    path = tmp_path / "r.toml"
    path.write_text(f"""
[campaign]
base = {json.dumps(str(PD_FF))}
samples = 3
sample_seed = 7
[random]
"plant.payload.mass" = {{ uniform = [0.0, 10.0] }}
"plant.velocity_noise" = {{ loguniform = [1e-4, 1e-2] }}
"controller.params.kd" = {{ choice = [2.0, 4.0] }}
""")
    a, b = sweep.load_spec(path).runs(), sweep.load_spec(path).runs()
    assert [r.overrides for r in a] == [r.overrides for r in b] and len(a) == 3
    assert all(0 <= r.overrides["plant.payload.mass"] <= 10 for r in a)
    assert all(1e-4 <= r.overrides["plant.velocity_noise"] <= 1e-2 for r in a)


# --------------------------------------------------------------------------- workspace


def test_workspace_marks_X0_unreachable():
    assert ws.reachable(np.zeros(4)) is False  # Appendix 6's X0: the base plane
    assert ws.reachable(ws.HOME) is True
    m = ws.map_workspace(x=(-0.1, 0.1), y=(-0.1, 0.1), z=(-0.7, 0.0), s=(0.0,), step=0.1)
    at0 = m.at([0.0, 0.0, 0.0, 0.0])
    assert at0["X_m"] == [0.0, 0.0, 0.0, 0.0]
    assert at0["reachable"] is False and math.isnan(at0["det_Jx"])
    home = m.at([0.0, 0.0, -0.7, 0.0])
    assert home["reachable"] and home["det_Jx"] > 0.01 and home["cond_J"] >= 1.0
    assert 0 < m.summary()["reachable"] < m.reachable.size


def test_fast_reachability_agrees_with_ik():
    from veloce_mj.errors import UnreachablePoseError
    from veloce_mj.robot import kinematics

    rng = np.random.default_rng(0)
    P = np.array([-0.6, -0.6, -1.0, -0.2]) + rng.random((400, 4)) * [1.2, 1.2, 1.0, 0.4]
    fast = ws.reachable(P)
    for X, ok in zip(P, fast, strict=True):
        try:
            kinematics.ik(X)
            assert ok
        except UnreachablePoseError:
            assert not ok
    assert 0 < fast.sum() < len(P)


def test_check_trajectory_reports_distance_to_singularity():
    from veloce_mj.robot import kinematics
    from veloce_mj.trajectory import named_trajectory

    tr = named_trajectory("appendix6", 0.5, 1e-2)
    c = ws.check_trajectory(tr)
    assert c.reachable and c.first_unreachable_time is None and c.samples == len(tr.t)
    dets = np.abs(np.linalg.det(kinematics.jacobians(tr.X, tr.q)[0]))
    assert c.min_abs_det_Jx == pytest.approx(dets.min(), rel=1e-12)
    assert c.t_min_abs_det_Jx == pytest.approx(tr.t[np.argmin(dets)])
    assert 0 < c.margins["det_Jx"] <= 1.5 and c.max_cond_J >= 1.0
    # A straight path up to the base plane leaves the workspace.
    path = np.linspace([0.0, 0.0, -0.65, 0.0], [0.0, 0.0, 0.0, 0.0], 50)
    c2 = ws.check_trajectory(path, t=np.linspace(0.0, 1.0, 50))
    assert not c2.reachable and 0.0 < c2.first_unreachable_time <= 1.0


@pytest.mark.slow  # five figures drawn and measured (their data: test_workspace_cli)
def test_workspace_panels_labels_keep_clear_of_their_neighbours(monkeypatch, tmp_path):
    """Every panel of a workspace figure, with its tick and axis labels, lies apart from the
    next one (measured on the drawn figure: the extents of adjacent panels do not overlap);
    the x-y slices number their shared y axis once."""
    import matplotlib.pyplot as plt

    kept = []
    monkeypatch.setattr(plt, "close", lambda fig=None: kept.append(fig))
    m = ws.map_workspace(x=(-0.4, 0.4), y=(-0.4, 0.4), z=(-0.8, 0.0), s=(0.0,), step=0.2)
    ws.plot_workspace(m, tmp_path, n_heights=4)
    assert len(kept) == 5  # one figure per quantity
    for fig in kept:
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        panels = [a for a in fig.axes if a.get_label() != "<colorbar>"]
        boxes = [a.get_tightbbox(renderer) for a in panels]
        for left, right in zip(boxes, boxes[1:], strict=False):
            assert left.x1 <= right.x0 + 0.5, (left, right)  # half a pixel of rounding
        shown = [any(t.get_visible() and t.get_text() for t in a.yaxis.get_ticklabels())
                 for a in panels]  # fmt: skip
        assert len(panels) >= 3 and shown == [True] + [False] * (len(panels) - 2) + [True]


def test_workspace_cli(monkeypatch, tmp_path, capsys):
    rc = _veloce(
        monkeypatch,
        [
            "workspace",
            "--step",
            "0.1",
            "--json",
            "--trajectory",
            "single_move",
            "--out",
            str(tmp_path),
        ],
    )
    assert rc == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["trajectory"]["reachable"] is True
    assert summary["trajectory"]["min_abs_det_Jx"] > 1e-3
    assert {Path(p).name for p in summary["plots"]} == {
        "workspace_reachability.png",
        "workspace_det_jx.png",
        "workspace_det_jq.png",
        "workspace_cond_j.png",
        "workspace_internal.png",
    }
    assert (tmp_path / "workspace.npz").exists() and (tmp_path / "workspace.json").exists()


def test_cma_without_its_extra_is_refused_before_anything_is_written(tmp_path, monkeypatch, capsys):
    """``tune --method cma`` without the ``cma`` package: one line naming the extra, exit 2,
    and no output folder (it was refused after writing its checkpoint files)."""
    import importlib
    import types

    from veloce_mj.design.tuning import cma_search

    def import_module(name, package=None):
        if name == "cma":
            raise ImportError("No module named 'cma'")
        return importlib.import_module(name, package)

    monkeypatch.setattr(cma_search, "importlib", types.SimpleNamespace(import_module=import_module))
    out = tmp_path / "t"
    argv = ["tune", "pd_ff", "--params", "kp", "--bounds", "100:1000", "--method", "cma"]
    assert cli.main([*argv, "--out", str(out)]) == 2
    assert "pip install 'veloce-mj[cma]'" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize(
    "table, message",
    [
        ('"output.metrics_window" = [20.0, 30.0]', "output.metrics_window"),
        ('"duration" = 1e6', "GiB, more than"),
    ],
)
def test_a_sweep_whose_runs_would_all_be_refused_is_refused_before_any_run(
    tmp_path, table, message
):
    """Overrides the engine refuses (a metrics window outside the run, a duration beyond the
    memory) are bad input when the spec is read, not a campaign of error rows (exit 0)."""
    bad = tmp_path / "bad.toml"
    bad.write_text(f"[campaign]\nbase = {json.dumps(str(PD_FF))}\n[overrides]\n{table}\n")
    with pytest.raises(ScenarioError, match=message):
        sweep.load_spec(bad)


def test_workspace_refuses_an_unknown_trajectory_before_any_work(tmp_path, monkeypatch, capsys):
    """``--trajectory nope`` is one line and exit 2 before the map is computed (it came
    after 62 s of mapping) and before the output folder is made."""

    def no_map(*args, **kwargs):
        raise AssertionError("the map was computed before the trajectory was checked")

    monkeypatch.setattr(ws, "map_workspace", no_map)
    out = tmp_path / "w"
    assert cli.main(["workspace", "--trajectory", "nope", "--out", str(out), "--no-plots"]) == 2
    assert "--trajectory: unknown trajectory 'nope'" in capsys.readouterr().err
    assert not out.exists()


def test_the_workspace_map_is_the_same_in_chunks_and_workers(capsys, monkeypatch, tmp_path):
    """4,913 poses (two chunks, reachable and unreachable ones): one chunk at a time here and
    two worker processes give the map of ``measures`` on the whole grid at once, bit for
    bit; the progress reaches every pose; ``veloce workspace`` prints a progress line
    (plain text off a terminal) and takes ``--jobs``."""
    from veloce_mj.design import workspace as ws

    ranges = dict(x=(-0.2, 0.2), y=(-0.2, 0.2), z=(-0.9, -0.5), s=(0.0,), step=0.025)
    seen: list[int] = []
    here = ws.map_workspace(**ranges, jobs=1, progress=lambda done, total: seen.append(done))
    two = ws.map_workspace(**ranges, jobs=2)
    grid = np.stack(np.meshgrid(here.x, here.y, here.z, here.s, indexing="ij"), axis=-1)
    whole = ws.measures(grid.reshape(-1, 4))
    assert grid.size // 4 == 4913 and 0 < here.reachable.sum() < 4913
    for name in ("reachable", *ws.MEASURES):
        a, b = getattr(here, name), getattr(two, name)
        np.testing.assert_array_equal(a, b, err_msg=name)
        np.testing.assert_array_equal(a.reshape(-1), whole[name], err_msg=name)
    assert seen == [4096, 4913]
    rc = _veloce(
        monkeypatch,
        ["workspace", "--x", "-0.2:0.2", "--y", "-0.2:0.2", "--z", "-0.9:-0.5", "--s", "0",
         "--step", "0.025", "--jobs", "2", "--no-plots", "--out", str(tmp_path)],
    )  # fmt: skip
    assert rc == 0
    err = capsys.readouterr().err
    assert "workspace:" in err and "poses" in err, err
