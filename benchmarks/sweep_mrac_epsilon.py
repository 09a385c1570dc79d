"""MRAC-PD: sweep of the normalization constant epsilon (eqs 3.20-3.21), the stable window.

The thesis does not give epsilon. This script runs MRAC-PD (Table 5.2 gains, delta =
1/sqrt(2)) with epsilon from 1e-8 to 1 on the nominal (``mrac_pd_io``, ``mrac_pd_fo``) and
payload (``mrac_pd_io_payload``) scenarios at control periods of 1 ms and 0.1 ms (physics step
0.1 ms), and prints/writes a Markdown table of status, RMSE against q_d and against q_m, peak
torque and peak |theta_2|, plus a plot of RMSE vs epsilon.

    .venv/bin/python benchmarks/sweep_mrac_epsilon.py [--quick] [--jobs N] [--out DIR]

``--quick`` shortens every run to 3 s and uses decades only.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from veloce_mj import report  # noqa: E402
from veloce_mj.report.document import mrac_epsilon  # noqa: E402
from veloce_mj.report.tables import fmt_value  # noqa: E402

SCENARIOS = ("mrac_pd_io", "mrac_pd_fo", "mrac_pd_io_payload")
PERIODS = (1e-3, 1e-4)
MAX_TORQUE = 20.0  # N m: "bounded" (nominal peaks 1.4-7 N m; limit 127)
MAX_RMSE = 5.0  # mm, RMSE_c against q_m


def epsilons(quick: bool) -> list[float]:
    if quick:
        return [10.0**e for e in range(-8, 1)]
    return [float(f"{10.0 ** (e / 2):.3g}") for e in range(-16, 1)]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default="runs/sweep_mrac_epsilon")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    sdir = report.scenario_dir()
    tasks = []
    for stem in SCENARIOS:
        for p in PERIODS:
            for eps in epsilons(args.quick):
                ov = {**report.period_overrides(p), "controller.params.epsilon": eps}
                if args.quick:
                    ov["duration"] = 3.0
                tasks.append(
                    report.Task(
                        f"{stem}|{p:g}|{eps:g}",
                        str(sdir / f"{stem}.toml"),
                        ov,
                        vs_qm=True,
                        label=stem,
                    )
                )
    t0 = time.perf_counter()

    def progress(i, n, res):
        print(
            f"\r[{i}/{n}] {res['key']}: {res.get('status')}          ",
            end="",
            flush=True,
            file=sys.stderr,
        )

    results = report.run_tasks(tasks, jobs=args.jobs, progress=progress)
    print(file=sys.stderr)
    lines = [
        f"# MRAC-PD epsilon sweep ({'quick, 3 s runs' if args.quick else 'full runs'}, "
        f"{time.perf_counter() - t0:.0f} s)",
        "",
        "| scenario | period ms | epsilon | status | RMSE_c vs q_d mm | RMSE_c vs q_m mm | "
        "RMSE_J vs q_m deg | IUE N m s | max torque N m |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    data = {}
    for stem in SCENARIOS:
        for p in PERIODS:
            for eps in epsilons(args.quick):
                r = results[f"{stem}|{p:g}|{eps:g}"]
                m, mq = r.get("metrics"), r.get("metrics_qm")
                done = r.get("status") == "completed"
                ok = bool(
                    done and m and mq and m["max_torque"] < MAX_TORQUE and mq["rmse_c"] < MAX_RMSE
                )
                data.setdefault((stem, p), []).append(
                    (eps, ok, mq["rmse_c"] if (mq and ok) else np.nan)
                )
                st = (
                    ("ok" if ok else "completed, **unbounded**")
                    if done
                    else f"**{r.get('status')}** at {r.get('stop_time') or 0:.2f} s"
                )
                lines.append(
                    f"| {stem} | {p * 1e3:g} | {eps:g} | {st} | "
                    f"{fmt_value(m['rmse_c']) if m else '-'} | "
                    f"{fmt_value(mq['rmse_c']) if mq else '-'} | "
                    f"{fmt_value(mq['rmse_j']) if mq else '-'} | "
                    f"{fmt_value(m['iue']) if m else '-'} | "
                    f"{fmt_value(m['max_torque']) if m else '-'} |"
                )
    lines += [
        "",
        f"Stable window per scenario and period (completed, peak torque < "
        f"{MAX_TORQUE:g} N m, RMSE_c vs q_m < {MAX_RMSE:g} mm; nominal peaks are "
        "1.4-7 N m):",
        "",
    ]
    for (stem, p), rows in data.items():
        ok = [e for e, good, _ in rows if good]
        lines.append(
            f"- {stem} @ {p * 1e3:g} ms: "
            + (f"epsilon in [{min(ok):g}, {max(ok):g}] (of the values tried)" if ok else "none")
        )
    common = [
        e
        for e in epsilons(args.quick)
        if all(any(r[0] == e and r[1] for r in rows) for rows in data.values())
    ]
    lines += [
        "",
        (f"Common window: epsilon >= {min(common):g}" if common else "No common window")
        + f"; default used: {mrac_epsilon():g}. Larger "
        "epsilon is always stable but turns the normalized law into a slow "
        "unnormalized one (epsilon -> inf: no adaptation, RMSE vs q_m -> the PD-only "
        "value).",
    ]
    text = "\n".join(lines) + "\n"
    (out / "sweep_mrac_epsilon.md").write_text(text)
    print(text)
    from veloce_mj.outputs import plots

    plt = plots._plt()
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for (stem, p), rows in data.items():
        e = np.array([r[0] for r in rows])
        y = np.array([r[2] for r in rows])
        ax.loglog(e, y, "o-", label=f"{stem} @ {p * 1e3:g} ms")
    ax.axvline(mrac_epsilon(), color="k", ls=":", lw=0.8)
    ax.set_xlabel("epsilon")
    ax.set_ylabel("RMSE_c vs q_m [mm] (missing: diverged)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "sweep_mrac_epsilon.png", dpi=110)
    print(f"wrote {out / 'sweep_mrac_epsilon.md'} and the plot", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
