"""`veloce scenarios [--json]`: the shipped scenarios (name, control period / physics step,
description with the thesis case)."""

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
    physics step (s; None: the model's), file."""
    from veloce_mj import scenario as sc
    from veloce_mj.resources import shipped_scenarios

    rows = []
    for name, path in shipped_scenarios().items():
        s = sc.load(path)
        rows.append(
            {
                "name": name,
                "controller": s["controller"]["name"],
                "description": s["description"],
                "control_period_s": s["simulation"]["control_period"],
                "timestep_s": s["simulation"]["timestep"],
                "file": str(path),
            }
        )
    return rows


def _scenarios(args: argparse.Namespace) -> int:
    from veloce_mj.controller import load_plugins

    load_plugins()
    rows = scenario_rows()
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    from veloce_mj.model import VeloceModel

    model_step = VeloceModel().mj.opt.timestep
    width = max(len(r["name"]) for r in rows)
    for r in rows:
        step = r["timestep_s"] if r["timestep_s"] is not None else model_step
        print(
            f"{r['name']:{width}s}  {1e3 * r['control_period_s']:g} ms / {1e3 * step:g} ms"
            f"  {r['description']}"
        )
    print("\nrun one with: veloce run NAME")
    return 0
