"""Compile time of the control laws in a fresh process, with a cold and a warm on-disk cache.

For each shipped law variant, three fresh processes share one empty cache folder
(``VELOCE_CACHE_DIR``): the first compiles the stepping loop with the law and stores it, the
next two load it. Each process runs the scenario for 0.05 s and reports the time spent in
the loop (compile or cache load plus 50 ms of simulation), the whole ``simulate`` call, the
process wall time and its peak memory (VmHWM). Prints a table and, with ``--json``, JSON.

Usage: ``python benchmarks/bench_compile_cache.py [--json]``
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CASES = [
    "pd_ff",
    "slotine_li",
    "mrac_pd_io",
    "mrac_pd_fo",
    "l1_ff_io",
    "l1_ff_fo_adaptation",
    "l1_ff_fo_filter",
]
CODE = """
import json, sys, time
t0 = time.perf_counter()
from veloce_mj.engine import scenario as sc
from veloce_mj.engine.simulation import simulate
s = sc.load(sys.argv[1]).with_overrides({"duration": 0.05})
t1 = time.perf_counter()
r = simulate(s)
t2 = time.perf_counter()
hwm = [ln.split()[1] for ln in open("/proc/self/status") if ln.startswith("VmHWM")][0]
print(json.dumps({"loop_s": r.loop_time_s, "simulate_s": t2 - t1, "import_s": t1 - t0,
                  "compiled": r.compiled, "peak_mb": int(hwm) / 1024}))
"""


def one(path: Path, cache: str) -> dict:
    env = {**os.environ, "VELOCE_CACHE_DIR": cache}
    env.pop("NUMBA_CACHE_DIR", None)
    t0 = time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-c", CODE, str(path)],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
        check=True,
    )
    row = json.loads(out.stdout.strip().splitlines()[-1])
    row["process_s"] = time.perf_counter() - t0
    return row


def main() -> int:
    rows = []
    for name in CASES:
        with tempfile.TemporaryDirectory() as cache:
            runs = [one(ROOT / "scenarios" / f"{name}.toml", cache) for _ in range(3)]
        rows.append({"scenario": name, "cold": runs[0], "warm": runs[1:]})
    if "--json" in sys.argv:
        print(json.dumps(rows, indent=1))
        return 0
    print(
        "| law (scenario) | cold: loop s / process s / peak MB | warm: loop s / process s / "
        "peak MB (2 runs) |\n|---|---|---|"
    )
    for r in rows:
        c, w = r["cold"], r["warm"]
        warm = ", ".join(
            f"{x['loop_s']:.2f} / {x['process_s']:.2f} / {x['peak_mb']:.0f}" for x in w
        )
        print(
            f"| {r['scenario']} | {c['loop_s']:.2f} / {c['process_s']:.2f} / "
            f"{c['peak_mb']:.0f} | {warm} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
