"""The documentation's generated pages, the version and the changelog.

* ``veloce report --docs PATH`` writes the results page from a comparison's findings (each
  RMSE cell is the findings' value at the report's precision), and ``veloce report --from
  DIR --docs PATH`` writes the same tables from the comparison saved in ``DIR``, running
  nothing; a comparison of a few short runs stands in for the real one;
* ``veloce bench --from-json FILE --docs PATH`` writes the performance page from a saved
  result, measuring nothing (``tests/test_bench.py`` checks the page of a fresh suite);
* a generated page keeps the hand-written text around its generated markers;
* the shipped pages ``docs/results.md`` and ``docs/performance.md`` hold those markers;
* ``veloce --version`` prints the installed version and exits 0; CHANGELOG.md's newest
  release is pyproject's version.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from veloce_mj.cli import main
from veloce_mj.cli.report import BEGIN_GENERATED, END_GENERATED, write_docs_page

ROOT = Path(__file__).resolve().parent.parent
CASES = ("l1_ff_io", "l1_ff_io_payload")


def table(page: str, starts: str) -> list[list[str]]:
    """The cells of the page's table whose header starts with ``starts`` (header first)."""
    lines = page.splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.startswith(starts))
    rows = []
    for line in [lines[start], *lines[start + 2 :]]:
        if not line.startswith("|"):
            break
        rows.append([c.strip() for c in line.strip().strip("|").split("|")])
    return rows


@pytest.fixture(scope="module")
def comparison(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, object]:
    """A small comparison written to a folder: the L1-FF IO cases on the ideal plant and
    on the hardware preset (two seeds), 0.05 s runs, no studies."""
    from veloce_mj.report.generate import run_comparison
    from veloce_mj.report.montecarlo import StudyOptions

    out = tmp_path_factory.mktemp("comparison")
    options = StudyOptions(
        plants=("ideal", "hardware"),
        seeds=2,
        duration=0.05,
        case_plots=False,
        parts=(),
        cases=CASES,
    )
    _, results, found = run_comparison(out, options, jobs=1)
    assert all(r["status"] == "completed" for r in results.values()), results
    return out, found


def test_results_page_holds_the_findings(comparison, tmp_path: Path) -> None:
    from veloce_mj.report.montecarlo_document import fmt_stats

    out, found = comparison
    page = tmp_path / "results.md"
    assert main(["report", "--from", str(out), "--docs", str(page)]) == 0
    text = page.read_text()
    assert text.startswith(BEGIN_GENERATED) and END_GENERATED in text
    assert "SHORTENED RUNS" in text
    header, *rows = table(text, "| case |")
    assert header[3:] == [
        "ideal nominal",
        "ideal payload",
        "hardware nominal (2 seeds)",
        "hardware payload (2 seeds)",
    ]
    (row,) = [r for r in rows if r[0] == "L1-FF IO adaptation"]
    for cell, plant, case in zip(
        row[3:], ("ideal", "ideal", "hardware", "hardware"), CASES * 2, strict=True
    ):
        assert cell == fmt_stats(found.cell(plant, case, "q_d", "rmse_c").stats)
    number = r"[\d.]+(?:e[-+]?\d+)?"  # fixed or scientific (a barely moving short run)
    assert re.fullmatch(rf"{number} \+- {number} \({number}-{number}\)", row[5]), row[5]
    assert row[1:3] == ["0.2487", "0.4938"]  # the thesis' Tables 6.2 and 6.3
    claims = table(text, "| claim |")
    assert claims[0][3:] == ["ideal", "hardware (2 seeds) [95 % CI]"]


def test_page_keeps_its_hand_written_parts(tmp_path: Path) -> None:
    page = tmp_path / "docs" / "page.md"
    write_docs_page(page, ["# Title", "", "first"])
    assert page.read_text() == f"{BEGIN_GENERATED}\n# Title\n\nfirst\n{END_GENERATED}\n"
    page.write_text("intro\n" + page.read_text() + "\n## Reading\n\nby hand\n")
    write_docs_page(page, ["# Title", "", "second"])
    text = page.read_text()
    assert text.startswith(f"intro\n{BEGIN_GENERATED}\n# Title\n\nsecond\n{END_GENERATED}")
    assert text.endswith("\n## Reading\n\nby hand\n") and "first" not in text
    page.write_text("no markers\n")
    write_docs_page(page, ["# Title"])
    assert page.read_text() == f"{BEGIN_GENERATED}\n# Title\n{END_GENERATED}\n"


def test_performance_page_from_a_saved_result(tmp_path: Path, capsys) -> None:
    saved = ROOT / "benchmarks" / "results" / "issue15_bench_full_idle_2026-12-15.json"
    report = json.loads(saved.read_text())
    page = tmp_path / "performance.md"
    assert main(["bench", "--from-json", str(saved), "--docs", str(page)]) == 0
    text = page.read_text()
    assert f"--from-json {saved} --docs {page}" in text
    names = [r[0] for r in table(text, "| scenario | bare us/step")[1:]]
    assert names == [r["name"] for r in report["scenarios"]]
    assert len(table(text, "| scenario | steps | bare process s")) == 1 + len(
        report["process_table"]["rows"]
    )
    assert "not recorded" in text  # that result predates the machine record
    out = capsys.readouterr().out  # the tables are printed as well
    assert "| scenario | bare us/step" in out


def test_from_json_refuses_what_is_not_a_result(tmp_path: Path, capsys) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text('{"rows": []}')
    assert main(["bench", "--from-json", str(bad), "--docs", str(tmp_path / "p.md")]) == 2
    assert "not a result" in capsys.readouterr().err
    assert main(["report", "--from", str(tmp_path), "--docs", str(tmp_path / "p.md")]) == 2
    assert main(["report", "--from", str(tmp_path)]) == 2
    assert not (tmp_path / "p.md").exists()


@pytest.mark.parametrize("page", ["results.md", "performance.md"])
def test_shipped_pages_are_generated_pages(page: str) -> None:
    text = (ROOT / "docs" / page).read_text()
    assert text.count(BEGIN_GENERATED) == 1 and text.count(END_GENERATED) == 1
    generated = text.split(BEGIN_GENERATED, 1)[1].split(END_GENERATED, 1)[0]
    assert "--docs docs/" + page in generated


def test_version_flag_prints_the_version() -> None:
    import veloce_mj

    proc = subprocess.run(
        [sys.executable, "-m", "veloce_mj.cli", "--version"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == f"veloce {veloce_mj.__version__}"
    assert re.fullmatch(r"\d+\.\d+\.\d+\S*", veloce_mj.__version__)


def test_changelog_names_this_version() -> None:
    """The newest release of CHANGELOG.md is pyproject's version, and 'Unreleased' is above
    it (Keep a Changelog)."""
    import tomllib

    version = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    heads = re.findall(r"^## \[([^\]]+)\]", (ROOT / "CHANGELOG.md").read_text(), re.M)
    assert heads[:2] == ["Unreleased", version], heads
