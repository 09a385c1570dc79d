"""The README's set-up commands are the ones CI runs."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def readme_commands() -> list[str]:
    block = re.search(r"```\n(.*?)```", (ROOT / "README.md").read_text(), re.S).group(1)
    return [line for line in block.splitlines() if line.strip()]


def test_readme_is_a_front_door():
    """At most 150 lines: what it is, the set-up, the main job, the API, the commands, links
    (results and speed live in docs/results.md and docs/performance.md, generated)."""
    assert len((ROOT / "README.md").read_text().splitlines()) <= 150


def test_readme_first_block_has_two_commands():
    install, tests = readme_commands()
    assert "pip install" in install and "veloce" in install.split("&&")[-1]
    assert "pytest" in tests


def test_ci_runs_the_readme_test_command():
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert readme_commands()[1] in ci


def test_readme_python_api_example_runs(tmp_path, monkeypatch, capsys):
    text = (ROOT / "README.md").read_text()
    section = text.split("## Python API", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README.md", "exec"), {})
    assert re.match(r"\d+\.\d{4} mm, max torque \d+\.\d\d N m", capsys.readouterr().out)
    assert (tmp_path / "runs/api_example/cartesian.png").is_file()


def test_readme_paths_exist():
    """Every file or folder the README names (``docs/x.md``, ``examples/``, ...) exists."""
    text = (ROOT / "README.md").read_text()
    named = set(
        re.findall(r"`((?:docs|examples|scenarios|models|benchmarks|controllers)/[\w./-]*)`", text)
    )
    named |= set(re.findall(r"`([A-Z]+\.md|LICENSE)`", text))
    missing = sorted(p for p in named if not (ROOT / p).exists())
    assert named and not missing, missing
