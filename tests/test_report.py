"""`veloce report`: every table, checked against independent values (issues 6 and 16).

One shortened report is generated per module (``--quick --duration 0.02 --no-case-plots``,
in this process: a few seconds). Its tables are parsed back from ``report.md`` and every cell
is compared with what the report says it shows:

* the thesis' printed values, typed below from the thesis text (Tables 5.3, 5.4, 6.2, 6.3),
  to the precision the report prints (half a unit of the last printed digit);
* our indices, with the numbers of ``results.json`` (the runs' computed metrics), to the
  printed precision; the FO/IO ratio cells with the ratio of those numbers;
* the run lengths with the ``--duration`` asked for, and the number of runs with the study
  the report's documentation describes.

Separately: the worker pool gives the numbers of the in-process runner, the per-case plots
are written, ``override`` is ``Scenario.with_overrides``, and the Markdown table helper.
"""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path
from typing import Any

import pytest

from veloce_mj.cli import main as cli_main
from veloce_mj.engine import scenario
from veloce_mj.outputs import markdown
from veloce_mj.report import runner, study
from veloce_mj.report.thesis import THESIS

DURATION = 0.02  # s: every run of the smoke report
RECORD_PERIOD = 1e-3  # s: the report records at 1 kHz

#: The thesis' tables as printed (thesis text, chapters 5 and 6), typed from the thesis.
THESIS_TEXT = {
    "5.3": """
| IO case | 5.9 | 1.5126 | 22 | 6.0734 | 0.3984 | 0.0974 | 26.2650 |
| FO case | 4.7 | 1.2204 | 17.2 | 4.9217 | 0.3150 | 0.0802 | 26.2580 |
""",
    "5.4": """
| IO case | 9.2 | 1.9882 | 42.3 | 8.5543 | 0.9854 | 0.2177 | 99.7900 |
| FO case | 8.8 | 1.8621 | 40.0 | 8.0959 | 0.7194 | 0.1604 | 99.7829 |
""",
    "6.2": """
| IO adaptation | 1.6 | 0.3023 | 1.0492 | 0.2693 | 0.2487 | 0.1203 | 28.3998 |
| FO adaptation | 0.7269 | 0.2370 | 0.8547 | 0.1822 | 0.2084 | 0.1159 | 28.3738 |
| FO filter | 0.9706 | 0.2868 | 1.016 | 0.2475 | 0.2380 | 0.1191 | 28.3918 |
""",
    "6.3": """
| IO adaptation | 2.5293 | 0.6260 | 3.5930 | 0.8100 | 0.4938 | 0.1505 | 34.6105 |
| FO adaptation | 1.9247 | 0.4944 | 2.8212 | 0.6341 | 0.3759 | 0.1336 | 34.5996 |
| FO filter | 2.3454 | 0.5876 | 3.3170 | 0.7489 | 0.4610 | 0.1456 | 34.6049 |
""",
}
#: Columns of the thesis' tables (Appendix 7 indices), in its order.
INDICES = ("IAE_c", "IAE_J", "ITAE_c", "ITAE_J", "RMSE_c", "RMSE_J", "IUE")
#: results.json key of each index.
JSON_KEY = dict(
    zip(INDICES, ("iae_c", "iae_j", "itae_c", "itae_j", "rmse_c", "rmse_j", "iue"), strict=True)
)
#: Thesis table -> (row label -> scenario), the cases of the thesis' chapters 5 and 6.
CASES = {
    "5.3": {"IO": "mrac_pd_io", "FO": "mrac_pd_fo"},
    "5.4": {"IO": "mrac_pd_io_payload", "FO": "mrac_pd_fo_payload"},
    "6.2": {
        "IO adaptation": "l1_ff_io",
        "FO adaptation": "l1_ff_fo_adaptation",
        "FO filter": "l1_ff_fo_filter",
    },
    "6.3": {
        "IO adaptation": "l1_ff_io_payload",
        "FO adaptation": "l1_ff_fo_adaptation_payload",
        "FO filter": "l1_ff_fo_filter_payload",
    },
}
PERIODS_MS = ("1", "0.5", "0.2", "0.1")
#: The smoke report: report.md's text, results.json, the output folder.
Smoke = tuple[str, dict[str, Any], Path]


def thesis_values(number: str) -> dict[str, tuple[float, ...]]:
    """Row label (``IO``, ``FO adaptation``, ...) -> the printed values of a thesis table."""
    out = {}
    for line in THESIS_TEXT[number].strip().splitlines():
        label, *cells = [c.strip() for c in line.strip("|").split("|")]
        out[label.removesuffix(" case")] = tuple(float(c) for c in cells)
    return out


# --------------------------------------------------------------------------- parsing


def split_row(line: str) -> list[str]:
    """Cells of a Markdown table line (``\\|`` is a literal bar, not a separator)."""
    cells, cur, escaped = [], "", False
    for ch in line.strip()[1:-1]:
        if escaped:
            cur, escaped = cur + ch, False
        elif ch == "\\":
            escaped = True
        elif ch == "|":
            cells.append(cur.strip())
            cur = ""
        else:
            cur += ch
    return [*cells, cur.strip()]


def tables_after(text: str, heading: str) -> list[list[dict[str, str]]]:
    """Every Markdown table between the heading line starting with ``heading`` and the next
    heading, as rows of column -> cell (a repeated column title, such as ``thesis``, gets
    ``#<its index>`` appended)."""
    section = text.split("\n" + heading, 1)[1].split("\n", 1)[1]
    out: list[list[dict[str, str]]] = []
    lines: list[str] = []
    for line in section.splitlines() + [""]:
        if line.startswith("#"):
            break
        if line.startswith("|"):
            lines.append(line)
        elif lines:
            out.append(_rows(lines))
            lines = []
    if lines:
        out.append(_rows(lines))
    return out


def _rows(lines: list[str]) -> list[dict[str, str]]:
    header = split_row(lines[0])
    assert set(lines[1].replace("|", "")) <= {"-", ":"}, lines[1]
    names = [
        h if header.count(h) == 1 else f"{h}#{header[:i].count(h)}" for i, h in enumerate(header)
    ]
    rows = []
    for line in lines[2:]:
        cells = split_row(line)
        assert len(cells) == len(names), line
        rows.append(dict(zip(names, cells, strict=True)))
    return rows


def half_unit(cell: str) -> float:
    """Half a unit of the last digit printed in ``cell`` (``0.3984`` -> 5e-5, ``1.2e-05`` ->
    5e-8); 0 for ``0`` (printed only for an exact zero)."""
    mantissa, _, exponent = cell.partition("e")
    decimals = len(mantissa.split(".")[1]) if "." in mantissa else 0
    if cell == "0":
        return 0.0
    return 0.5 * 10.0 ** (-decimals) * 10.0 ** (int(exponent) if exponent else 0)


def assert_printed(cell: str, value: float | None, what: str) -> None:
    """``cell`` is ``value`` at the printed precision (``-`` when there is no value)."""
    if value is None or not math.isfinite(value):
        assert cell == "-", f"{what}: expected '-', got {cell!r}"
        return
    tol = half_unit(cell) * (1 + 1e-9) + 1e-15
    assert abs(float(cell) - value) <= tol, f"{what}: printed {cell}, value {value!r}"


# --------------------------------------------------------------------------- the report


@pytest.fixture(scope="module")
def smoke(tmp_path_factory: pytest.TempPathFactory) -> Smoke:
    """The shortened report: (report.md text, results.json, output folder)."""
    out = tmp_path_factory.mktemp("report")
    args = ["report", "--quick", "--duration", f"{DURATION:g}", "--no-case-plots"]
    args += ["--out", str(out), "--jobs", "1", "--quiet"]
    assert cli_main(args) == 0
    text = (out / "report.md").read_text()
    results = json.loads((out / "results.json").read_text())
    return text, results, out


def metric(results: dict[str, Any], key: str, index: str, which: str = "metrics") -> float:
    """Index ``index`` (a thesis column name, or a results.json key) of run ``key``."""
    res = results[key]
    assert res["status"] == "completed", (key, res.get("message"))
    return float(res[which][JSON_KEY.get(index, index)])


def test_every_section_and_run(smoke: Smoke) -> None:
    text, results, out = smoke
    assert "QUICK MODE" in text and f"shortened to {DURATION:g} s" in text
    for number in CASES:
        assert f"## Table {number}:" in text
        assert f"### Table {number} at every control period" in text
    for heading in ("## Physics-step check", "## Fig 5.3", "## Fig 6.15", "## Where we differ"):
        assert heading in text
    assert "**error**" not in text and "**diverged**" not in text
    # the study of the report's documentation: 10 thesis cases and 4 baselines at 4 periods,
    # 3 physics-step cases at 4 steps, 6 Fig 5.3 targets, 6 Fig 6.15 betas
    assert len(results) == (10 + 4) * 4 + 3 * 4 + 6 + 6
    for key, res in results.items():
        assert res["status"] == "completed", (key, res.get("message"))
        # --duration reaches every run, the Fig 5.3 moves included
        assert abs(res["duration"] - DURATION) <= RECORD_PERIOD + 1e-9, key
    for fig in ("fig5_3_single_moves.png", "fig6_15_beta.png"):
        assert (out / "plots" / fig).stat().st_size > 1000
    assert not (out / "plots" / "mrac_pd_io").exists()  # --no-case-plots


def test_thesis_constants_are_the_printed_tables() -> None:
    for number, rows in CASES.items():
        printed = thesis_values(number)
        assert set(printed) == set(rows)
        for label, values in printed.items():
            assert THESIS[number][label] == values, (number, label)


@pytest.mark.parametrize("number", list(CASES))
def test_comparison_table(smoke: Smoke, number: str) -> None:
    text, results, _ = smoke
    (rows,) = tables_after(text, f"## Table {number}: ")
    thesis = thesis_values(number)
    mrac = number.startswith("5.")
    refs = [("q_d", "metrics")] + ([("q_m", "metrics_qm")] if mrac else [])
    by_case = {(r["case"], r["error vs"]): r for r in rows}
    io = next(iter(CASES[number]))
    for ref, which in refs:
        for label, stem in CASES[number].items():
            row = by_case[(label, ref)]
            for i, index in enumerate(INDICES):
                ours = metric(results, f"{stem}@0.1ms", index, which)
                assert_printed(row[f"{index} ours"], ours, f"{number} {label} {ref} {index}")
                assert_printed(row[f"thesis#{i}"], thesis[label][i], f"{number} thesis {index}")
            assert row["status"] == "ok"
        for label, stem in list(CASES[number].items())[1:]:
            row = by_case[(f"ratio {label} / {io}", ref)]
            io_stem = CASES[number][io]
            for i, index in enumerate(INDICES):
                a = metric(results, f"{stem}@0.1ms", index, which)
                b = metric(results, f"{io_stem}@0.1ms", index, which)
                ratio = a / b if b else None
                assert_printed(row[f"{index} ours"], ratio, f"{number} ratio {label} {index}")
                th = thesis[label][i] / thesis[io][i]
                assert_printed(row[f"thesis#{i}"], th, f"{number} thesis ratio {index}")
    base = by_case[("PD-FF baseline (Kp 600, Kd 4)", "q_d")]
    for index in INDICES:
        ours = metric(results, f"{CASES[number][io]}+pd_ff@0.1ms", index)
        assert_printed(base[f"{index} ours"], ours, f"{number} PD-FF {index}")


@pytest.mark.parametrize("number", list(CASES))
def test_period_table(smoke: Smoke, number: str) -> None:
    text, results, _ = smoke
    (rows,) = tables_after(text, f"### Table {number} at every control period")
    mrac = number.startswith("5.")
    io = next(iter(CASES[number]))
    expected = [
        (label, ref, p)
        for label in CASES[number]
        for ref in (("q_d", "q_m") if mrac else ("q_d",))
        for p in PERIODS_MS
    ] + [("PD-FF baseline", "q_d", p) for p in PERIODS_MS]
    assert [(r["case"], r["error vs"], r["period ms"]) for r in rows] == expected
    units = ("mm s", "deg s", "mm s^2", "deg s^2", "mm", "deg", "N m s")
    columns = {index: f"{index} {unit}" for index, unit in zip(INDICES, units, strict=True)}
    for r in rows:
        baseline = r["case"] == "PD-FF baseline"
        stem = CASES[number][io] + "+pd_ff" if baseline else CASES[number][r["case"]]
        which = "metrics_qm" if r["error vs"] == "q_m" else "metrics"
        key = f"{stem}@{r['period ms']}ms"
        for index, column in columns.items():
            assert_printed(r[column], metric(results, key, index, which), f"{key} {index}")
        assert_printed(r["max torque N m"], metric(results, key, "max_torque", which), key)


def test_physics_check_table(smoke: Smoke) -> None:
    text, results, _ = smoke
    (rows,) = tables_after(text, "## Physics-step check")
    cases = ("l1_ff_io", "l1_ff_io+pd_ff", "mrac_pd_io")
    steps_ms = ("0.5", "0.25", "0.1", "0.05")
    assert [(r["case"], r["physics step ms"]) for r in rows] == [
        (c, s) for c in cases for s in steps_ms
    ]
    for r in rows:
        key = f"check:{r['case']}:{float(r['physics step ms']) * 1e-3:g}"
        assert_printed(r["RMSE_c mm (vs q_d)"], metric(results, key, "RMSE_c"), key)
        assert_printed(r["RMSE_J deg"], metric(results, key, "RMSE_J"), key)
        assert_printed(r["IUE N m s"], metric(results, key, "IUE"), key)
        qm = metric(results, key, "RMSE_c", "metrics_qm") if r["case"] == "mrac_pd_io" else None
        assert_printed(r["RMSE_c vs q_m mm"], qm, key)


def test_fig615_table(smoke: Smoke) -> None:
    text, results, _ = smoke
    (rows,) = tables_after(text, "## Fig 6.15:")
    assert [r["beta"] for r in rows] == ["0.6", "0.7", "0.75", "0.8", "0.9", "1"]
    for r in rows:
        key = f"fig615:{r['beta']}"
        assert_printed(r["RMSE_c mm"], metric(results, key, "RMSE_c"), key)
        # the runs end at 0.02 s: no sample in the windows after the payload changes
        assert r["max abs x error after 2.8 s (move) mm"] == "-"
        assert r["after 5.6 s (dwell) mm"] == "-"


def test_worker_pool_gives_the_in_process_numbers(smoke: Smoke) -> None:
    """The pool path of `veloce report` (spawned workers; one task spawns one worker)."""
    _, results, _ = smoke
    key = "mrac_pd_io@0.1ms"
    over = {**study.period_overrides(1e-4), "duration": DURATION}
    task = runner.Task(key, str(study.scenario_dir() / "mrac_pd_io.toml"), over, vs_qm=True)
    pooled = runner.run_tasks([task], jobs=2)[key]
    assert pooled["status"] == "completed", pooled.get("message")
    assert pooled["metrics"] == results[key]["metrics"]
    assert pooled["metrics_qm"] == results[key]["metrics_qm"]


def test_case_plots_and_arrays(tmp_path: Path) -> None:
    sdir = study.scenario_dir()
    task = runner.Task(
        "mrac",
        str(sdir / "mrac_pd_io.toml"),
        {**study.period_overrides(1e-3), "duration": 0.05},
        vs_qm=True,
        plots=str(tmp_path),
        keep=("t", "x", "x_err"),
        label="MRAC-PD IO",
    )
    out = runner.run_task(task)
    assert out["status"] == "completed"
    for name in ("cartesian_error.png", "torques.png", "error_vs_reference_model.png"):
        assert (tmp_path / name).stat().st_size > 1000
    a = out["arrays"]
    assert set(a) == {"t", "x", "x_err"}
    assert len(a["t"]) == len(a["x"]) == len(a["x_err"]) == 51  # 0..50 ms at 1 kHz
    assert a["t"][-1] == pytest.approx(0.05, abs=1e-9)


def test_period_overrides_set_the_control_period_physics_step_and_recording() -> None:
    path = study.scenario_dir() / "l1_ff_io.toml"
    s = scenario.load(path)
    over = {
        **study.period_overrides(5e-4),
        "duration": 1.0,
        "controller.params.adaptation_order": 0.75,
    }
    o = s.with_overrides(over)
    assert o["simulation"]["control_period"] == 5e-4
    assert o["simulation"]["timestep"] == 1e-4  # the report's physics step
    assert o["simulation"]["record_every"] == 2  # 1 kHz at 0.5 ms
    assert o["controller"]["params"]["adaptation_order"] == 0.75
    # a parameter the override does not touch keeps the file's value
    k = tomllib.loads(Path(path).read_text())["controller"]["params"]["k"]
    assert o["controller"]["params"]["k"] == k


# --------------------------------------------------------------------------- Markdown


def test_markdown_table_look() -> None:
    lines = markdown.table(["case", "a|b", "n"], [["IO", "1.000", ""], ["x|y", "-", "2"]])
    assert lines == [
        "| case | a\\|b | n |",
        "|---|---|---|",
        "| IO | 1.000 | |",
        "| x\\|y | - | 2 |",
    ]
    assert [split_row(ln) for ln in lines[2:]] == [["IO", "1.000", ""], ["x|y", "-", "2"]]
    assert markdown.table(["a", "b"], [], align=["left", "right"])[1] == "|:---|---:|"


def test_markdown_table_rejects_ragged_rows() -> None:
    with pytest.raises(ValueError, match="row 1 has 1 cells for 2 columns"):
        markdown.table(["a", "b"], [["1", "2"], ["3"]])
    with pytest.raises(ValueError):
        markdown.table(["a"], [], align=["left", "left"])
