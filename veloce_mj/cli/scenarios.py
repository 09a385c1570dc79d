"""`veloce scenarios [--json]`: the shipped scenarios (name, control period / physics step,
description with the thesis case).

Listing needs neither MuJoCo nor the controllers (whose numba kernels are slow to import):
a scenario names its controller as text, and the model's physics step is read from
the MJCF's ``<option timestep>`` (MuJoCo is loaded only when the file does not set it).
"""

from __future__ import annotations

import argparse
import json
from typing import Any


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add ``scenarios`` to the ``veloce`` sub-commands."""
    p = sub.add_parser("scenarios", help="list the shipped scenarios (run one by name)")
    p.add_argument("--json", action="store_true", help="print the list as JSON")
    p.set_defaults(handler=_scenarios)


def scenario_rows() -> list[dict[str, Any]]:
    """One row per shipped scenario: name, controller, description, control period and
    physics step (s: the scenario's, else the model's ``<option timestep>``), file."""
    from veloce_mj.engine import scenario as sc
    from veloce_mj.engine.convergence import model_timestep
    from veloce_mj.resources import shipped_scenarios

    rows = []
    model_step = None
    for name, path in shipped_scenarios().items():
        s = sc.load(path)
        step = s["simulation"]["timestep"]
        if step is None:
            model_step = model_timestep() if model_step is None else model_step
            step = model_step
        rows.append(
            {
                "name": name,
                "controller": s["controller"]["name"],
                "description": s["description"],
                "control_period_s": s["simulation"]["control_period"],
                "timestep_s": step,
                "file": str(path),
            }
        )
    return rows


def _scenarios(args: argparse.Namespace) -> int:
    rows = scenario_rows()
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    width = max(len(r["name"]) for r in [{"name": "name"}, *rows])
    steps = [f"{1e3 * r['control_period_s']:g} ms / {1e3 * r['timestep_s']:g} ms" for r in rows]
    step_width = max(len(x) for x in ["control / physics", *steps])
    print(f"{'name':{width}s}  {'control / physics':{step_width}s}  description")
    for r, step in zip(rows, steps, strict=True):
        print(f"{r['name']:{width}s}  {step:{step_width}s}  {r['description']}")
    print("\nrun one with: veloce run NAME")
    return 0
