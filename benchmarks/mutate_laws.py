"""Mutation study of the control laws: do the law tests catch a wrong sign, operator, index?

For every control-law function (and the setup code that discretizes its models) each
mutable node is changed in turn, one mutant at a time, in a scratch copy of the project:

* arithmetic ``+ <-> -``, ``* -> /``, ``/ -> *``; augmented ``+= <-> -=``, ``*= -> /=``;
* a unary minus removed;
* comparisons ``< <-> >``, ``<= <-> >=``, ``== <-> !=``;
* integer constants ``n -> n + 1`` (indices, offsets) and float constants ``0.0 <-> 1.0``.

Each mutant runs the law tests interpreted (``VELOCE_NO_NUMBA=1``: the mutated source is what
runs, no compile per mutant): ``tests/test_laws.py`` and the projection / L1-core tests of
``tests/test_controllers.py`` (plus the filter tests of ``tests/test_fractional.py`` for the
fractional kernel). A mutant is *killed* when a test fails (or the run errors or times out).
Prints killed / total per function and every survivor with its line, and writes JSON.

Usage::

    python benchmarks/mutate_laws.py [--jobs 2] [--json notes/mutation.json] [--only NAME]

Not a test (it takes ~10 min on 2 cores).
"""

from __future__ import annotations

import argparse
import ast
import copy
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LAW_TESTS = [
    "tests/test_laws.py",
    "tests/test_controllers.py",
    "-k",
    "test_laws or projection or l1_core or l1_predictor or general_filter or "
    "reference_model or mrac_signals",
]
#: (file, qualified function name, extra test arguments)
TARGETS = [
    ("controllers/pd_ff.py", "PDFeedForward.law", []),
    ("controllers/slotine_li.py", "SlotineLi.law", []),
    ("controllers/mrac_pd.py", "MracPD.law", []),
    ("controllers/mrac_pd.py", "MracPD.setup", []),
    ("controllers/l1_ff.py", "L1FeedForward.law", []),
    ("controllers/l1_ff.py", "l1_core_step", []),
    ("controllers/l1_ff.py", "low_pass_step", []),
    ("controllers/l1_ff.py", "L1FeedForward.core_values", []),
    ("controllers/projection.py", "project_rate", []),
    ("controllers/projection.py", "clip_to_set", []),
    ("veloce_mj/fractional/modal.py", "step_loops", ["tests/test_fractional.py"]),
    ("veloce_mj/fractional/modal.py", "modal_output", ["tests/test_fractional.py"]),
]
_SWAP_BIN = {ast.Add: ast.Sub, ast.Sub: ast.Add, ast.Mult: ast.Div, ast.Div: ast.Mult}
_SWAP_CMP = {
    ast.Lt: ast.Gt,
    ast.Gt: ast.Lt,
    ast.LtE: ast.GtE,
    ast.GtE: ast.LtE,
    ast.Eq: ast.NotEq,
    ast.NotEq: ast.Eq,
}


def find_function(tree: ast.Module, qualname: str) -> ast.FunctionDef:
    node: ast.AST = tree
    for part in qualname.split("."):
        node = next(
            n
            for n in ast.iter_child_nodes(node)
            if isinstance(n, ast.ClassDef | ast.FunctionDef) and n.name == part
        )
    return node


def mutation_sites(func: ast.FunctionDef) -> list[tuple[int, str]]:
    """(index of the node in ast.walk order, description) of every mutable node."""
    sites = []
    body = func.body[1:] if ast.get_docstring(func) else func.body
    nodes = [n for stmt in body for n in ast.walk(stmt)]
    for i, n in enumerate(nodes):
        if isinstance(n, ast.BinOp | ast.AugAssign) and type(n.op) in _SWAP_BIN:
            sites.append((i, f"{type(n.op).__name__} -> {_SWAP_BIN[type(n.op)].__name__}"))
        elif isinstance(n, ast.UnaryOp) and isinstance(n.op, ast.USub):
            sites.append((i, "drop unary minus"))
        elif isinstance(n, ast.Compare) and type(n.ops[0]) in _SWAP_CMP:
            sites.append((i, f"{type(n.ops[0]).__name__} -> {_SWAP_CMP[type(n.ops[0])].__name__}"))
        elif (
            isinstance(n, ast.Constant)
            and type(n.value) in (int, float)
            and not isinstance(n.value, bool)
        ):
            if isinstance(n.value, int):
                sites.append((i, f"{n.value} -> {n.value + 1}"))
            elif n.value in (0.0, 1.0):
                sites.append((i, f"{n.value} -> {1.0 - n.value}"))
    return sites


def mutate(source: str, qualname: str, site: int) -> tuple[str, int]:
    """The module source with one mutation applied; and the mutated line."""
    tree = ast.parse(source)
    func = find_function(tree, qualname)
    body = func.body[1:] if ast.get_docstring(func) else func.body
    nodes = [n for stmt in body for n in ast.walk(stmt)]
    n = nodes[site]
    line = n.lineno
    if isinstance(n, ast.BinOp | ast.AugAssign):
        n.op = _SWAP_BIN[type(n.op)]()
    elif isinstance(n, ast.UnaryOp):
        parent = next(
            p
            for p in ast.walk(func)
            for f, v in ast.iter_fields(p)
            if v is n or (isinstance(v, list) and any(x is n for x in v))
        )
        for f, v in ast.iter_fields(parent):
            if v is n:
                setattr(parent, f, n.operand)
            elif isinstance(v, list):
                setattr(parent, f, [n.operand if x is n else x for x in v])
    elif isinstance(n, ast.Compare):
        n.ops[0] = _SWAP_CMP[type(n.ops[0])]()
    else:
        n.value = n.value + 1 if isinstance(n.value, int) else 1.0 - n.value
    return ast.unparse(tree), line


def scratch_copy() -> Path:
    dst = Path(tempfile.mkdtemp(prefix="veloce-mutants-"))
    for name in ("controllers", "veloce_mj", "tests", "scenarios", "models", "pyproject.toml"):
        src = ROOT / name
        (shutil.copytree if src.is_dir() else shutil.copy)(src, dst / name)
    # the folder controllers/ is the import package veloce_mj_controllers (pyproject): on
    # PYTHONPATH the copy's own folder must answer to that name, before the installed one
    (dst / "veloce_mj_controllers").symlink_to(dst / "controllers", target_is_directory=True)
    return dst


def run_tests(repo: Path, extra: list[str], timeout: float) -> bool:
    """True when the tests pass (the mutant survives)."""
    env = {
        **os.environ,
        "VELOCE_NO_NUMBA": "1",
        "PYTHONPATH": str(repo),
        "PYTHONDONTWRITEBYTECODE": "1",
    }
    cmd = [
        sys.executable,
        "-m",
        "pytest",
        "-x",
        "-q",
        "-p",
        "no:cacheprovider",
        "-n",
        "0",
        *extra,
        *LAW_TESTS,
    ]
    try:
        out = subprocess.run(cmd, cwd=repo, env=env, capture_output=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return False
    return out.returncode == 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--only", help="substring of the qualified function names to mutate")
    ap.add_argument("--timeout", type=float, default=120.0)
    args = ap.parse_args()
    jobs = []
    for path, qualname, extra in TARGETS:
        if args.only and args.only not in qualname:
            continue
        source = (ROOT / path).read_text()
        for site, what in mutation_sites(find_function(ast.parse(source), qualname)):
            jobs.append((path, qualname, extra, site, what))
    repos = [scratch_copy() for _ in range(args.jobs)]
    for repo in repos:  # the unmutated tests must pass in the copy, and import the copy
        probe = subprocess.run(
            [sys.executable, "-c", "import veloce_mj_controllers as c; print(c.__file__)"],
            cwd=repo,
            capture_output=True,
            text=True,
            env={**os.environ, "PYTHONPATH": str(repo)},
        )
        assert probe.stdout.strip().startswith(str(repo)), probe.stdout
        assert run_tests(repo, [], args.timeout), "the law tests fail without any mutation"
    free = list(repos)
    results = []
    t0 = time.perf_counter()

    def one(job):
        path, qualname, extra, site, what = job
        repo = free.pop()
        try:
            original = (repo / path).read_text()
            mutated, line = mutate(copy.copy(original), qualname, site)
            (repo / path).write_text(mutated)
            survived = run_tests(repo, extra, args.timeout)
            (repo / path).write_text(original)
        finally:
            free.append(repo)
        return {
            "file": path,
            "function": qualname,
            "site": site,
            "line": line,
            "mutation": what,
            "killed": not survived,
        }

    with ThreadPoolExecutor(args.jobs) as pool:
        for r in pool.map(one, jobs):
            results.append(r)
            print(
                ("killed  " if r["killed"] else "SURVIVED")
                + f" {r['function']}:{r['line']} {r['mutation']}",
                flush=True,
            )
    for repo in repos:
        shutil.rmtree(repo, ignore_errors=True)
    print(f"\n{'function':34s} killed / total")
    for _, qualname, _ in TARGETS:
        rs = [r for r in results if r["function"] == qualname]
        if rs:
            print(f"{qualname:34s} {sum(r['killed'] for r in rs):4d} / {len(rs)}")
    killed = sum(r["killed"] for r in results)
    print(f"{'all':34s} {killed:4d} / {len(results)}  ({time.perf_counter() - t0:.0f} s)")
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
