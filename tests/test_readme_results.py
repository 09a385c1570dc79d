"""The documentation's results table (``docs/results.md``) is what the code gives.

``veloce report --plant ideal,hardware --seeds N --docs docs/results.md`` writes the page; its
RMSE table (header ``| case | ...``) has, per case, the RMSE_c on the ideal plant (columns
``ideal nominal``, ``ideal payload``) and on the hardware preset over N seeds
(``mean +- std (min-max)``; columns ``hardware nominal (N seeds)``, ``hardware payload (N
seeds)``); the columns are found by their titles, and an ideal cell's first word is its value
(a thesis value in brackets after it, or in columns of its own, is not read). Each ideal cell
is recomputed with the report's own task runner at the report's 0.1 ms control period and
compared at the printed precision (the recomputed value, rounded to the printed number of
decimals, must equal the printed value); one cell in the default suite
(:data:`DEFAULT_IDEAL_CELL`), every cell in the long tests (``-m slow``). The hardware
cells of one row are recomputed over their N seeds in the long tests (mean, sample std,
min, max, each at its printed precision); every hardware cell with ``-m benchmark`` (120
full runs). A change in any controller's or plant effect's behaviour, or a page that was
not regenerated, fails here.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from veloce_mj import report

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "docs" / "results.md"
#: Row label (start) -> (nominal scenario, payload scenario, error against q_m).
ROWS = {
    "PD-FF": ("pd_ff", "pd_ff_payload", False),
    "MRAC-PD IO": ("mrac_pd_io", "mrac_pd_io_payload", True),
    "MRAC-PD FO": ("mrac_pd_fo", "mrac_pd_fo_payload", True),
    "L1-FF IO": ("l1_ff_io", "l1_ff_io_payload", False),
    "L1-FF FO adaptation": ("l1_ff_fo_adaptation", "l1_ff_fo_adaptation_payload", False),
    "L1-FF FO filter": ("l1_ff_fo_filter", "l1_ff_fo_filter_payload", False),
}
#: The columns read: (plant, nominal or payload), in the order of a row's cells.
COLUMNS = (("ideal", 0), ("ideal", 1), ("hardware", 0), ("hardware", 1))
#: The hardware row recomputed by default (the cheapest: 4.2 s runs).
DEFAULT_HARDWARE_ROW = "L1-FF IO"


def results_table_lines() -> list[str]:
    """The lines of the page's RMSE table (its header starts with ``| case |``)."""
    lines = RESULTS.read_text().splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.startswith("| case |"))
    end = next((i for i in range(start, len(lines)) if not lines[i].startswith("|")), len(lines))
    return lines[start:end]


def split_row(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def readme_table() -> tuple[int, dict[str, list[str]]]:
    """(hardware seeds N from the header, row label -> its cells in :data:`COLUMNS` order)
    of the results page's RMSE table."""
    header, _, *body = results_table_lines()
    titles = split_row(header)
    where = []
    for plant, column in COLUMNS:
        kind = ("nominal", "payload")[column]
        found = [i for i, t in enumerate(titles) if t.startswith(f"{plant} {kind}")]
        assert len(found) == 1, (plant, kind, titles)
        where.append(found[0])
    seeds = re.search(r"(\d+) seeds", titles[where[2]])
    assert seeds, titles
    rows = {}
    for line in body:
        cells = split_row(line)
        assert len(cells) == len(titles), line
        label = next(k for k in sorted(ROWS, key=len, reverse=True) if cells[0].startswith(k))
        rows[label] = [cells[i] for i in where]
    return int(seeds.group(1)), rows


def rmse(stem: str, vs_qm: bool, overrides: dict[str, object]) -> float:
    over = {**report.period_overrides(1e-4), **overrides}
    task = report.Task(stem, str(ROOT / "scenarios" / f"{stem}.toml"), over, vs_qm=vs_qm)
    out = report.run_task(task)
    assert out["status"] == "completed", out.get("message")
    return float(out["metrics_qm" if vs_qm else "metrics"]["rmse_c"])


def assert_printed(printed: str, value: float, what: str) -> None:
    """``value`` rounded as ``printed`` is (fixed, or scientific as ``2.01e-04``) is it."""
    mantissa, _, _ = printed.partition("e")
    decimals = len(mantissa.split(".")[1]) if "." in mantissa else 0
    kind = "e" if "e" in printed else "f"
    assert f"{value:.{decimals}{kind}}" == printed, (
        f"{what}: computed {value:.6g}, docs/results.md {printed}"
    )


def test_every_results_row_is_covered() -> None:
    seeds, rows = readme_table()
    assert set(rows) == set(ROWS)
    assert seeds >= 2


#: The ideal cell the default suite recomputes (the L1-FF headline); every other ideal cell
#: is a long test (marker ``slow``, CI's second step): each is a full run of up to 11 s of
#: simulated time at a 0.1 ms control period.
DEFAULT_IDEAL_CELL = ("L1-FF IO", 0)
IDEAL = [
    pytest.param(
        label,
        i,
        marks=[] if (label, i) == DEFAULT_IDEAL_CELL else [pytest.mark.slow],
        id=f"{label}-{kind}",
    )
    for label in ROWS
    for i, kind in enumerate(("nominal", "payload"))
]


@pytest.mark.parametrize("label, column", IDEAL)
def test_ideal_result(label: str, column: int) -> None:
    printed = readme_table()[1][label][column].split()[0]
    stem, vs_qm = ROWS[label][:2][column], ROWS[label][2]
    assert_printed(printed, rmse(stem, vs_qm, {}), label)


def check_hardware_cell(label: str, column: int) -> None:
    seeds, rows = readme_table()
    printed = rows[label][2 + column]
    m = re.fullmatch(r"([\d.]+) \+- ([\d.]+) \(([\d.]+)-([\d.]+)\)", printed)
    assert m, printed
    stem, vs_qm = ROWS[label][:2][column], ROWS[label][2]
    values = np.array(
        [rmse(stem, vs_qm, {"plant.preset": "hardware", "seed": s}) for s in range(seeds)]
    )
    stats = (values.mean(), values.std(ddof=1), values.min(), values.max())
    for cell, value, what in zip(m.groups(), stats, ("mean", "std", "min", "max"), strict=True):
        assert_printed(cell, float(value), f"{label} hardware {what}")


@pytest.mark.slow  # one run per seed of the page (10 by default)
def test_hardware_result() -> None:
    check_hardware_cell(DEFAULT_HARDWARE_ROW, 0)


HARDWARE = [(label, i) for label in ROWS for i in (0, 1)]


@pytest.mark.benchmark
@pytest.mark.parametrize(
    "label, column", HARDWARE, ids=[f"{a}-{'nominal payload'.split()[b]}" for a, b in HARDWARE]
)
def test_every_hardware_result(label: str, column: int) -> None:
    check_hardware_cell(label, column)
