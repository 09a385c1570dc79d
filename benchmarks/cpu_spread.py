"""Spread of the regression references across the CPU code paths one machine can take.

The regression test (``tests/test_regression.py``) compares the shipped scenarios' joint
angles and torques at t = 0.3 s with references recorded on another machine. Bit-for-bit
agreement holds on one machine only: the libraries pick CPU-specific code at run time
(OpenBLAS its kernels by ``OPENBLAS_CORETYPE``, numba its code generation by
``NUMBA_CPU_NAME``, glibc's libm its FMA/AVX2 variants by ``GLIBC_TUNABLES``), and another
summation order moves the last bits, which the closed loop then carries forward. This study
runs every reference scenario, compiled and interpreted, in a fresh process per code path,
with its own empty cache folder, and prints the largest deviation of each from the stored
references and from the host's default path:

* ``q``: ``max |q - q_ref| / max |q_ref|`` (relative to the angle scale, rad/rad);
* ``torque``: ``max |tau - tau_ref| / max |tau_ref|`` (relative to the torque scale).

The tolerance of the regression test is chosen from the largest of these (its docstring
says by how much). Usage: ``python benchmarks/cpu_spread.py [--json FILE] [--only NAME,...]``
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
REFERENCES = ROOT / "tests/data/landed_results_t0.3.json"

#: Code paths: a name and the environment that selects it. The OpenBLAS cores are x86-64
#: DYNAMIC_ARCH cores that run without AVX-512 (AVX2 as on the machine itself, AVX, and the
#: generic SSE3 core); "lowest" combines the most conservative of each.
NO_FMA = "glibc.cpu.hwcaps=-AVX2,-FMA,-FMA4,-AVX,-AVX_Fast_Unaligned_Load"
PATHS: dict[str, dict[str, str]] = {
    "host": {},
    "openblas=Haswell": {"OPENBLAS_CORETYPE": "Haswell"},
    "openblas=Sandybridge": {"OPENBLAS_CORETYPE": "Sandybridge"},
    "openblas=Prescott": {"OPENBLAS_CORETYPE": "Prescott"},
    "numba=generic": {"NUMBA_CPU_NAME": "generic"},
    "libm=no-fma": {"GLIBC_TUNABLES": NO_FMA},
    "lowest": {
        "OPENBLAS_CORETYPE": "Prescott",
        "NUMBA_CPU_NAME": "generic",
        "GLIBC_TUNABLES": NO_FMA,
    },
}


def samples(names: list[str]) -> dict[str, dict[str, list[float]]]:
    """q and torque at each reference's time, every scenario of ``names``, compiled and
    interpreted, in this process (the child of :func:`run_path`)."""
    import numpy as np

    import veloce_mj_controllers  # noqa: F401
    from veloce_mj.engine import scenario as sc
    from veloce_mj.engine.simulation import simulate

    refs = json.loads(REFERENCES.read_text())
    out = {}
    for name in names:
        for fast in (True, False):
            t_ref = refs[name]["t"]
            s = sc.load(ROOT / "scenarios" / f"{name}.toml").with_overrides(
                {"duration": 2 * t_ref, "simulation.fast_path": fast}
            )
            r = simulate(s)
            i = int(np.searchsorted(r.t, t_ref - 1e-9))
            path = "compiled" if fast else "interpreted"
            out[f"{name}/{path}"] = {"q": r.q[i].tolist(), "torque": r.torque[i].tolist()}
    return out


def run_path(
    env_extra: dict[str, str], names: list[str], numba_cache: Path
) -> dict[str, dict[str, list[float]]]:
    """Every scenario of ``names``, both paths, in one fresh process under ``env_extra``,
    with empty feed-forward and trajectory caches (they would carry the first path's digits
    to the next) and numba's cache shared (its entries are keyed by the target CPU)."""
    with tempfile.TemporaryDirectory(prefix="veloce-spread-") as cache:
        env = {**os.environ, "VELOCE_CACHE_DIR": cache, **env_extra}
        env["NUMBA_CACHE_DIR"] = str(numba_cache)
        done = subprocess.run(
            [sys.executable, __file__, "--child", ",".join(names)],
            env=env,
            capture_output=True,
            text=True,
            check=True,
        )
    return dict(json.loads(done.stdout.strip().splitlines()[-1]))


def deviation(a: list[float], b: list[float]) -> float:
    """``max |a - b| / max |b|``."""
    scale = max(abs(x) for x in b)
    return max(abs(x - y) for x, y in zip(a, b, strict=True)) / scale


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="write every path's figures to this file")
    parser.add_argument("--only", help="comma-separated scenario names (default: all)")
    parser.add_argument("--child", help=argparse.SUPPRESS)  # one code path's process
    args = parser.parse_args()
    if args.child:
        print(json.dumps(samples(args.child.split(","))))
        return
    refs = json.loads(REFERENCES.read_text())
    names = args.only.split(",") if args.only else sorted(refs)
    with tempfile.TemporaryDirectory(prefix="veloce-spread-numba-") as numba_cache:
        results = {label: run_path(env, names, Path(numba_cache)) for label, env in PATHS.items()}
    host = results["host"]
    table: dict[str, dict[str, float]] = {}
    heads = ("q vs ref", "tau vs ref", "q vs host", "tau vs host")
    print(f"{'path':24s} " + " ".join(f"{h:>11s}" for h in heads))
    for label, res in results.items():
        row = {"q_ref": 0.0, "torque_ref": 0.0, "q_host": 0.0, "torque_host": 0.0}
        for case, vals in res.items():
            ref = refs[case.split("/")[0]]
            row["q_ref"] = max(row["q_ref"], deviation(vals["q"], ref["q"]))
            row["torque_ref"] = max(row["torque_ref"], deviation(vals["torque"], ref["torque"]))
            row["q_host"] = max(row["q_host"], deviation(vals["q"], host[case]["q"]))
            row["torque_host"] = max(
                row["torque_host"], deviation(vals["torque"], host[case]["torque"])
            )
        table[label] = row
        print(
            f"{label:24s} {row['q_ref']:11.2e} {row['torque_ref']:11.2e} "
            f"{row['q_host']:11.2e} {row['torque_host']:11.2e}"
        )
    worst = {key: max(row[key] for row in table.values()) for key in ("q_ref", "torque_ref")}
    print(f"largest: q {worst['q_ref']:.2e}, torque {worst['torque_ref']:.2e} (vs the references)")
    if args.json:
        args.json.write_text(json.dumps({"table": table, "results": results}, indent=1))


if __name__ == "__main__":
    main()
