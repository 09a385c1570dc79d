"""The README's results table (`veloce report`, 0.1 ms control period) is what the code gives.

Each row of the table under "Results against the thesis" is recomputed with the report's own
task runner at the report's 0.1 ms control period and compared at the precision printed in
the README: the recomputed value, rounded to the printed number of decimals, must equal the
printed value (a tolerance of half a unit of the last printed digit). A change in any
controller's behaviour, or a README that was not regenerated, fails here.
"""

import re
from pathlib import Path

import pytest

from veloce_mj import report

ROOT = Path(__file__).resolve().parent.parent
#: README row label (start) -> (nominal scenario, payload scenario, error against q_m).
ROWS = {
    "PD-FF": ("pd_ff", "pd_ff_payload", False),
    "MRAC-PD IO": ("mrac_pd_io", "mrac_pd_io_payload", True),
    "MRAC-PD FO": ("mrac_pd_fo", "mrac_pd_fo_payload", True),
    "L1-FF IO": ("l1_ff_io", "l1_ff_io_payload", False),
    "L1-FF FO adaptation": ("l1_ff_fo_adaptation", "l1_ff_fo_adaptation_payload", False),
    "L1-FF FO filter": ("l1_ff_fo_filter", "l1_ff_fo_filter_payload", False),
}


def readme_rows() -> dict[str, tuple[str, str]]:
    text = (ROOT / "README.md").read_text().split("## Results against the thesis", 1)[1]
    out = {}
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 3 and re.match(r"[\d.]+", cells[1]):
            label = next(k for k in sorted(ROWS, key=len, reverse=True) if cells[0].startswith(k))
            out[label] = (cells[1].split()[0], cells[2].split()[0])
        if line.startswith("## ") and out:
            break
    return out


def test_every_readme_row_is_covered():
    assert set(readme_rows()) == set(ROWS)


CASES = [(label, i) for label in ROWS for i in (0, 1)]


@pytest.mark.parametrize(
    "label, column", CASES, ids=[f"{a}-{'nominal payload'.split()[b]}" for a, b in CASES]
)
def test_readme_result(label, column):
    printed = readme_rows()[label][column]
    stem, vs_qm = ROWS[label][column], ROWS[label][2]
    task = report.Task(
        stem, str(ROOT / "scenarios" / f"{stem}.toml"), report.period_overrides(1e-4), vs_qm=vs_qm
    )
    out = report.run_task(task)
    assert out["status"] == "completed", out.get("message")
    value = out["metrics_qm" if vs_qm else "metrics"]["rmse_c"]
    decimals = len(printed.split(".")[1])
    assert f"{value:.{decimals}f}" == printed, f"{label}: computed {value:.6f}, README {printed}"
