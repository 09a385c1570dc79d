"""Cost and size of the MCAP log (logging issue: writing < 20 % of the simulation time at the
default rate; a 10 s run < 20 MB).

Runs a scenario (default: the shipped ``scenarios/pd_ff.toml`` over 10 s, 10001 recorded rows
at 1 kHz), then writes its log with :func:`veloce_mj.outputs.mcap.write_mcap` at the default rate.
Simulation and writing alternate ``repeats`` times in one process (so machine noise hits both)
after one untimed warm-up of each (imports, compiled control path, feed-forward cache); the
figure of merit is best write / best simulation wall time. Reading the log back is timed too.

Run: ``python benchmarks/bench_logging.py [duration_s]`` (a few seconds). ``bench_logging()``
returns the numbers as a dict.
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

#: Writing may cost at most this fraction of the simulation's wall time.
LIMIT_RATIO = 0.20
#: A 10 s run's log must stay below this size, MB (10^6 bytes).
LIMIT_MB = 20.0
ROOT = Path(__file__).resolve().parent.parent


def bench_logging(
    duration: float = 10.0,
    repeats: int = 3,
    scenario_path: str | Path = ROOT / "scenarios" / "pd_ff.toml",
    log_every: int | None = None,
    controller=None,
) -> dict:
    """Time ``simulate`` and ``write_mcap`` side by side on one scenario.

    Parameters
    ----------
    duration
        simulated time, s.
    repeats
        timed (simulation, write) pairs; the best of each is reported.
    scenario_path
        the scenario file.
    log_every
        decimation of the per-row topics (None: the default rate).
    controller
        a controller instance to use instead of the scenario's (built anew per
        run by calling it if it is a class).

    Returns
    -------
    dict
        Keys ``sim_s``, ``write_s`` (best), ``ratio`` (write / sim), ``limit_ratio``,
        ``size_mb``, ``size_mb_per_10s``, ``limit_mb``, ``ok``, ``rows``, ``log_every``,
        ``log_rate_hz``, ``message_counts`` (topic -> n), ``read_s``, ``sim_runs_s``,
        ``write_runs_s``, ``compiled`` (whether the engine's compiled path ran).
    """
    import veloce_mj_controllers  # noqa: F401  registers the shipped controllers
    from veloce_mj.engine import scenario as sc
    from veloce_mj.engine.simulation import simulate
    from veloce_mj.outputs.mcap import read, write_mcap
    from veloce_mj.outputs.mcap.writer import record_period, resolve_log_every

    s = sc.load(scenario_path).with_overrides({"duration": float(duration)})

    def make():
        return controller() if isinstance(controller, type) else controller

    sims, writes = [], []
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "run.mcap"
        result = simulate(s, controller=make())  # warm-up: imports, caches, compilation
        write_mcap(result, path, log_every=log_every)
        for _ in range(repeats):
            t0 = time.perf_counter()
            result = simulate(s, controller=make())
            sims.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            write_mcap(result, path, log_every=log_every)
            writes.append(time.perf_counter() - t0)
        size = path.stat().st_size / 1e6
        t0 = time.perf_counter()
        data = read(path)
        read_s = time.perf_counter() - t0
    every = resolve_log_every(result, log_every)
    sim_s, write_s = min(sims), min(writes)
    per_10s = size * 10.0 / max(float(result.t[-1]), 1e-9)
    ratio = write_s / sim_s
    return {
        "duration_s": float(result.t[-1]),
        "rows": len(result.t),
        "status": result.status,
        "compiled": bool(getattr(result, "compiled", False)),
        "sim_s": sim_s,
        "write_s": write_s,
        "ratio": ratio,
        "limit_ratio": LIMIT_RATIO,
        "size_mb": size,
        "size_mb_per_10s": per_10s,
        "limit_mb": LIMIT_MB,
        "ok": ratio < LIMIT_RATIO and per_10s < LIMIT_MB,
        "log_every": every,
        "log_rate_hz": 1.0 / (record_period(result) * every),
        "message_counts": data["message_counts"],
        "read_s": read_s,
        "sim_runs_s": sims,
        "write_runs_s": writes,
    }


if __name__ == "__main__":
    out = bench_logging(float(sys.argv[1]) if len(sys.argv) > 1 else 10.0)
    print(json.dumps(out, indent=2))
    print(
        f"writing costs {100 * out['ratio']:.1f} % of the simulation time "
        f"({1e3 * out['write_s']:.0f} ms vs {1e3 * out['sim_s']:.0f} ms; limit "
        f"{100 * LIMIT_RATIO:.0f} %); {out['size_mb']:.2f} MB for {out['duration_s']:.1f} s "
        f"(limit {LIMIT_MB:.0f} MB per 10 s) -> {'OK' if out['ok'] else 'OVER'}"
    )
