"""The one-import Python API (veloce_mj.api, ``import veloce_mj as vm``): names, merged
overrides, what ``run`` returns and writes, and the example notebook executed end to end."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import veloce_mj as vm
from veloce_mj.engine import scenario as sc
from veloce_mj.errors import ScenarioError
from veloce_mj.resources import shipped_scenarios

ROOT = Path(__file__).resolve().parent.parent


def test_importing_the_package_loads_no_api_module():
    """``import veloce_mj`` stays short (the launcher relies on it): the API is looked up on
    first access."""
    code = (
        "import sys, veloce_mj; print('veloce_mj.api' in sys.modules, len(veloce_mj.scenarios()))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", str(len(shipped_scenarios()))]


def test_scenarios_are_the_shipped_names():
    assert vm.scenarios() == sorted(shipped_scenarios()) and "pd_ff" in vm.scenarios()


def test_a_nested_override_changes_only_what_it_names():
    base = sc.load("pd_ff")
    s = vm.load("pd_ff", controller={"params": {"kp": 300.0}}, plant={"preset": "hardware"})
    assert s["controller"]["params"] == {**base["controller"]["params"], "kp": 300.0}
    assert s["controller"]["name"] == base["controller"]["name"]
    assert s["plant"]["velocity_estimator"] != base["plant"]["velocity_estimator"]  # preset
    assert s["trajectory"] == base["trajectory"]


def test_dotted_overrides_and_top_level_keys_combine():
    s = vm.load("pd_ff", duration=0.5, overrides={"controller.params.kd": 5.0})
    assert s["duration"] == 0.5 and s["controller"]["params"]["kd"] == 5.0


def test_a_whole_table_replaces_only_through_its_keys():
    """Scenario.with_overrides merges a mapping into the table it names (it replaced the
    whole table before, and then failed on the missing controller name)."""
    s = sc.load("pd_ff").with_overrides({"controller": {"params": {"kp": 300.0}}})
    assert s["controller"]["name"] == "pd_ff" and s["controller"]["params"]["kp"] == 300.0


def test_load_takes_a_shipped_name_and_refuses_a_bad_override_in_one_line():
    assert sc.load("pd_ff").path == shipped_scenarios()["pd_ff"]
    with pytest.raises(ScenarioError) as err:
        vm.load("pd_ff", plant={"dry_friction": -1.0})
    assert "plant.dry_friction" in str(err.value) and "\n" not in str(err.value)
    with pytest.raises(ScenarioError, match="not found"):
        vm.load("no_such_scenario")


@pytest.fixture(scope="module")
def short_run():
    return vm.run("pd_ff", duration=0.3)


def test_run_gives_metrics_and_si_arrays(short_run):
    """The metrics are what metrics.json holds; the arrays fall through to the result."""
    r = short_run
    assert r.status == "completed" and r.metrics["status"] == "completed"
    assert r.metrics["rmse_cartesian_mm"] == pytest.approx(
        1e3 * np.sqrt(np.mean(np.sum((r.X_d - r.X) ** 2, axis=1))), rel=0.05
    )  # the index over the whole run (mm) against the recorded arrays (m): SI inside
    assert r.t[-1] == pytest.approx(0.3, abs=2e-3) and r.q.shape == (len(r.t), 4)
    assert "pd_ff" in repr(r) and "completed" in repr(r)


def test_save_writes_what_veloce_run_writes(short_run, tmp_path):
    """The same files as the CLI, the same metrics except the wall clock."""
    folder = short_run.save(tmp_path / "api")
    cli = tmp_path / "cli"
    subprocess.run(
        [sys.executable, "-m", "veloce_mj.cli", "run", "pd_ff", "--duration", "0.3", "--quiet"]
        + ["--out", str(cli)],
        check=True,
        env=dict(os.environ, VELOCE_PLOT_WORKER="0"),
    )
    assert sorted(p.name for p in folder.iterdir()) == sorted(p.name for p in cli.iterdir())
    api, ref = (json.loads((f / "metrics.json").read_text()) for f in (folder, cli))
    api.pop("wall_time_s"), ref.pop("wall_time_s")
    assert api == ref
    assert (folder / "results.npz").read_bytes() == (cli / "results.npz").read_bytes()


def test_plot_gives_the_run_figures_titled_by_the_scenario(short_run):
    figures = short_run.plot()
    assert list(figures) == [
        "path_3d.png",
        "cartesian.png",
        "cartesian_error.png",
        "joint_error.png",
        "torques.png",
        "signals.png",
    ]
    labels = [ax.get_ylabel() for ax in figures["signals.png"].axes]
    assert labels == ["tau_pd [N m]", "tau_ff [N m]"]  # every declared signal, its unit
    title = figures["cartesian.png"].axes[0].get_title()
    assert title.startswith("pd_ff: Cartesian coordinates")


def test_to_mcap_replays_to_the_same_metrics(short_run, tmp_path):
    from veloce_mj.outputs.mcap import result_from_log
    from veloce_mj.outputs.run_files import run_metrics

    log = short_run.to_mcap(tmp_path / "r.mcap")
    back = run_metrics(result_from_log(log))
    assert back["rmse_cartesian_mm"] == pytest.approx(short_run.metrics["rmse_cartesian_mm"])


@pytest.mark.slow
def test_the_example_notebook_runs(tmp_path):
    """examples/notebook.ipynb executed by a Jupyter kernel (nbclient), from a scratch
    folder: one import, run, vary, plot (inline PNGs), save."""
    import nbclient
    import nbformat

    nb = nbformat.read(ROOT / "examples" / "notebook.ipynb", as_version=4)
    nbclient.NotebookClient(
        nb, timeout=300, resources={"metadata": {"path": str(tmp_path)}}
    ).execute()
    outputs = [o for cell in nb.cells if cell.cell_type == "code" for o in cell.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    assert any("image/png" in o.get("data", {}) for o in outputs)  # the figures, inline
    assert (tmp_path / "runs" / "notebook_pd_ff" / "run.mcap").is_file()


def test_a_dotted_key_sets_exactly_its_value():
    """``"plant.payload": {...}`` replaces the payload table (a schedule instead of the
    file's mass and toggle period, which cannot be combined with one)."""
    s = sc.load("pd_ff_payload").with_overrides({"plant.payload": {"schedule": [[0.4, 2.0]]}})
    assert s["plant"]["payload"]["schedule"] == [[0.4, 2.0]]


def test_context_gives_a_controller_its_run_context_in_one_call():
    """``vm.context`` resets the scenario's controller (or yours) with the run's context:
    the control period, the trajectory and its feed-forward. PD-FF on the desired state
    gives the feed-forward itself (exactly: the PD part is zero), and a tick off it adds
    -kp e (the closed form, 1e-12 N m)."""
    import numpy as np

    import veloce_mj as vm
    from veloce_mj_controllers.pd_ff import PDFeedForward

    ctx, c = vm.context("pd_ff", duration=0.2, simulation={"control_period": 5e-4})
    assert ctx.dt == 5e-4 and len(ctx.trajectory.t) == 401
    assert ctx.feedforward is not None and ctx.feedforward.shape == (401, 4)
    traj, k = ctx.trajectory, 100
    tau = c(traj.t[k], traj.q[k], traj.q_dot[k]).copy()
    np.testing.assert_array_equal(tau, ctx.feedforward[k])
    e = np.array([1e-3, -2e-3, 0.0, 5e-4])
    off = c(traj.t[k], traj.q[k] + e, traj.q_dot[k])
    np.testing.assert_allclose(off, ctx.feedforward[k] - 600.0 * e, rtol=0, atol=1e-12)
    mine = PDFeedForward(kp=100.0, kd=1.0)
    _, given = vm.context("pd_ff", controller=mine, duration=0.2)
    assert given is mine and mine.ctx.dt == 1e-3
