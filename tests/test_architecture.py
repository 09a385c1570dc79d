"""The import rules of docs/architecture.md, read from the source (every ``import``
statement, at module level or inside a function, type-only ones included): each package's
layer, what never imports what, and no import cycle between modules."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "veloce_mj"
CONTROLLERS = ROOT / "controllers"

#: Layer of every part of the package, lowest first (docs/architecture.md): a module may
#: import its own layer and lower ones, never higher.
LAYERS: dict[str, int] = {
    "veloce_mj": 9,  # the package's face: the API's names, looked up on first access
    "veloce_mj.errors": 0,
    "veloce_mj.files": 0,
    "veloce_mj.interrupts": 0,
    "veloce_mj.jit": 0,
    "veloce_mj.memory": 0,
    "veloce_mj.resources": 0,
    "veloce_mj.robot": 1,
    "veloce_mj.fractional": 2,
    "veloce_mj.metrics": 2,
    "veloce_mj.dynamics": 3,
    "veloce_mj.trajectory": 3,
    "veloce_mj.cache": 3,
    "veloce_mj.control": 4,
    "veloce_mj.plant": 5,
    "veloce_mj.engine": 6,
    "veloce_mj.outputs": 7,
    "veloce_mj.design": 8,
    "veloce_mj.report": 8,
    "veloce_mj.bench": 8,
    "veloce_mj.identification": 8,
    "veloce_mj.league": 8,
    "veloce_mj.cli": 9,
    "veloce_mj.api": 9,
    "veloce_mj.launcher": 10,
    "veloce_mj.__main__": 10,
    "veloce_mj.cli.__main__": 10,
}
#: Modules that never import these third-party packages (they stay importable and fast
#: without the engines).
NO_ENGINES = (
    "veloce_mj.robot.kinematics",
    "veloce_mj.robot.params",
    "veloce_mj.fractional",
    "veloce_mj.metrics",
    "veloce_mj.trajectory",
)
ENGINES = ("mujoco", "pinocchio")
#: What a shipped controller may import of the package.
CONTROLLER_MAY_IMPORT = (
    "veloce_mj.control",
    "veloce_mj.fractional",
    "veloce_mj.dynamics",
    "veloce_mj.robot",
    "veloce_mj.trajectory",
    "veloce_mj.jit",
    "veloce_mj.errors",
    "veloce_mj_controllers",
)


def module_name(path: Path) -> str:
    """Dotted name of a source file of the package or of the controllers."""
    if path.is_relative_to(CONTROLLERS):
        parts = ["veloce_mj_controllers", *path.relative_to(CONTROLLERS).with_suffix("").parts]
    else:
        parts = ["veloce_mj", *path.relative_to(PACKAGE).with_suffix("").parts]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(path: Path) -> set[str]:
    """Every module ``path`` imports (absolute names; relative imports resolved; ``from
    package import module`` is an import of the module, not of the package)."""
    tree = ast.parse(path.read_text(), str(path))
    me = module_name(path)
    package = me if path.name == "__init__.py" else me.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                anchor = parts[: len(parts) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                found.add(sub if sub in MODULE_FILES else base)
    return found


def sources() -> dict[str, Path]:
    files = [*PACKAGE.rglob("*.py"), *CONTROLLERS.rglob("*.py")]
    return {module_name(p): p for p in files}


MODULE_FILES = sources()


def internal_imports(name: str) -> set[str]:
    """The package's own modules that module ``name`` imports (names that are not modules,
    such as a class imported from a module, are dropped)."""
    return {m for m in imports(MODULE_FILES[name]) if m in MODULE_FILES and m != name}


def layer(name: str) -> int:
    for part in sorted(LAYERS, key=len, reverse=True):
        if name == part or name.startswith(part + "."):
            return LAYERS[part]
    raise AssertionError(f"{name} is in no layer of LAYERS (add it, with its place)")


def test_every_module_has_a_layer_and_imports_none_above_it():
    """A module imports its own layer or lower ones (package ``__init__`` files included)."""
    wrong = []
    for name in MODULE_FILES:
        if name.startswith("veloce_mj_controllers"):
            continue  # their rule: test_controllers_import_only_what_a_law_needs
        for other in internal_imports(name):
            if other.startswith("veloce_mj_controllers"):
                wrong.append(f"{name} imports the controllers {other}")
            elif layer(other) > layer(name):
                wrong.append(f"{name} (layer {layer(name)}) imports {other} ({layer(other)})")
    assert not wrong, "\n".join(sorted(wrong))


def test_the_top_level_holds_at_most_twelve_modules():
    top = [p for p in PACKAGE.glob("*.py")]
    assert len(top) <= 12, sorted(p.name for p in top)


def test_no_import_cycle():
    """No chain of imports leads from a module back to itself (Tarjan's strongly connected
    components over the module graph; a package imports its ``__init__``'s imports)."""
    graph = {name: internal_imports(name) for name in MODULE_FILES}
    cycles = [c for c in strongly_connected(graph) if len(c) > 1]
    assert not cycles, "\n".join(" <-> ".join(sorted(c)) for c in cycles)


def strongly_connected(graph: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's algorithm, iterative."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                found.append(component)
    return found


def test_the_cycle_finder_finds_a_cycle():
    """The check above can fail: a two-module cycle and a self-contained chain."""
    graph = {"a": {"b"}, "b": {"a", "c"}, "c": set()}
    assert sorted(map(sorted, strongly_connected(graph))) == [["a", "b"], ["c"]]


@pytest.mark.parametrize("prefix", NO_ENGINES)
def test_pure_modules_never_import_the_engines(prefix):
    names = [n for n in MODULE_FILES if n == prefix or n.startswith(prefix + ".")]
    assert names
    for name in names:
        engines = {m for m in imports(MODULE_FILES[name]) if m.split(".")[0] in ENGINES}
        assert not engines, (name, engines)


def test_controllers_import_only_what_a_law_needs():
    """Shipped controllers import the protocol and the maths, never the engine, the outputs,
    the tools or the CLI (docs/architecture.md)."""
    wrong = []
    for name in (n for n in MODULE_FILES if n.startswith("veloce_mj_controllers")):
        for other in internal_imports(name):
            if not other.startswith(CONTROLLER_MAY_IMPORT):
                wrong.append(f"{name} imports {other}")
    assert not wrong, "\n".join(wrong)


def _is_main_block(node: ast.AST) -> bool:
    """``if __name__ == "__main__":``, a child process's entry point."""
    return isinstance(node, ast.If) and "__main__" in ast.unparse(node.test)


def exits_and_parsers(tree: ast.AST) -> list[str]:
    """``sys.exit`` calls and ``argparse`` imports outside ``__main__`` blocks."""
    found: list[str] = []

    def visit(node: ast.AST) -> None:
        if _is_main_block(node):
            return
        if isinstance(node, ast.Call) and ast.unparse(node.func) == "sys.exit":
            found.append(f"line {node.lineno}: sys.exit")
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            names = [node.module or ""] if isinstance(node, ast.ImportFrom) else []
            names += [alias.name for alias in node.names]
            if "argparse" in names:
                found.append(f"line {node.lineno}: import argparse")
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    return found


def test_nothing_below_the_cli_exits_or_parses_argv():
    """``sys.exit`` and ``argparse`` belong to the CLI (and the launcher); a child process's
    ``__main__`` block may exit with its status."""
    wrong = []
    for name, path in MODULE_FILES.items():
        if name.startswith("veloce_mj_controllers") or layer(name) >= LAYERS["veloce_mj.cli"]:
            continue
        wrong += [f"{name} {hit}" for hit in exits_and_parsers(ast.parse(path.read_text()))]
    assert not wrong, "\n".join(wrong)


def test_the_exit_finder_finds_an_exit():
    code = "import sys\nimport argparse\ndef f():\n    sys.exit(2)\n"
    code += "if __name__ == '__main__':\n    sys.exit(f())\n"
    assert exits_and_parsers(ast.parse(code)) == ["line 2: import argparse", "line 4: sys.exit"]
