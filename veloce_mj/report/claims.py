"""The thesis' three conclusions as ratios of RMSE_c, each tested against 1.

* **FO beats IO** (chapters 5 and 6): every fractional row over its integer-order twin,
  Tables 5.3, 5.4 (MRAC-PD, against q_m and against q_d), 6.2, 6.3 (L1-FF).
* **L1-FF beats MRAC-PD** (chapter 6): Table 6.2 over Table 5.3 and Table 6.3 over Table 5.4,
  row by row (IO with IO, FO adaptation with FO), as the thesis compares them: on different
  trajectories (Appendix 6 at T = 0.2 s vs 0.5 s; the designed payload trajectory vs
  Appendix 6 with the 2 s payload), MRAC-PD against q_m (the thesis' figures match only
  there) and against q_d.
* **Adaptive beats PD-FF under payload**: every payload case (Tables 5.4, 6.3) over the PD-FF
  baseline on the same scenario, all against q_d (the trajectory PD-FF tracks); the thesis
  prints no PD-FF value for these cases.

A claim "A beats B" is the claim A / B < 1, judged with a margin
(:func:`veloce_mj.report.statistics.verdict`).
"""

from __future__ import annotations

from dataclasses import dataclass

from .conditions import TableCase
from .runner import MetricsKind
from .thesis import TABLES, Table

FO_BEATS_IO = "FO beats IO"
L1_BEATS_MRAC = "L1-FF beats MRAC-PD"
ADAPTIVE_BEATS_PDFF = "adaptive beats PD-FF under payload"
#: The three conclusions, in the report's order.
CLAIMS = (FO_BEATS_IO, L1_BEATS_MRAC, ADAPTIVE_BEATS_PDFF)
#: The index every ratio is taken of.
RATIO_INDEX = "rmse_c"
_REF: dict[MetricsKind, str] = {"metrics": "q_d", "metrics_qm": "q_m"}


@dataclass(frozen=True)
class RatioSpec:
    """One ratio of a claim: RMSE_c of ``num`` over RMSE_c of ``den``.

    Attributes
    ----------
    claim : str
        One of :data:`CLAIMS`.
    name : str
        The row's name in the report, e.g. ``5.3 FO / IO (vs q_m)``.
    num, den : TableCase
        The two runs (same seeds on both sides: paired).
    num_which, den_which : MetricsKind
        The reference each side is measured against (``metrics`` q_d, ``metrics_qm`` q_m).
    thesis : float or None
        The same ratio of the thesis' printed values (None: the thesis prints none).
    """

    claim: str
    name: str
    num: TableCase
    den: TableCase
    num_which: MetricsKind = "metrics"
    den_which: MetricsKind = "metrics"
    thesis: float | None = None


def _rmse(table: Table, label: str) -> float:
    return table.thesis_row(label)[RATIO_INDEX]


def _table(number: str) -> Table:
    return next(t for t in TABLES if t.number == number)


def _refs(mrac: bool) -> tuple[MetricsKind, ...]:
    return ("metrics_qm", "metrics") if mrac else ("metrics",)


def _fo_over_io() -> list[RatioSpec]:
    out = []
    for t in TABLES:
        io_label, io_file = t.rows[0]
        for which in _refs(t.mrac):
            for label, fname in t.rows[1:]:
                ref = f" (vs {_REF[which]})" if t.mrac else ""
                out.append(
                    RatioSpec(
                        FO_BEATS_IO,
                        f"{t.number} {label} / {io_label}{ref}",
                        TableCase(fname),
                        TableCase(io_file),
                        which,
                        which,
                        _rmse(t, label) / _rmse(t, io_label),
                    )
                )
    return out


def _l1_over_mrac() -> list[RatioSpec]:
    out = []
    pairs = (("6.2", "5.3"), ("6.3", "5.4"))
    rows = (("IO adaptation", "IO"), ("FO adaptation", "FO"))
    for which in _refs(True):
        for l1_no, mrac_no in pairs:
            l1, mrac = _table(l1_no), _table(mrac_no)
            for l1_label, mrac_label in rows:
                out.append(
                    RatioSpec(
                        L1_BEATS_MRAC,
                        f"{l1_no} {l1_label} / {mrac_no} {mrac_label} (MRAC vs {_REF[which]})",
                        TableCase(dict(l1.rows)[l1_label]),
                        TableCase(dict(mrac.rows)[mrac_label]),
                        "metrics",
                        which,
                        _rmse(l1, l1_label) / _rmse(mrac, mrac_label),
                    )
                )
    return out


def _adaptive_over_pdff() -> list[RatioSpec]:
    out = []
    for number in ("5.4", "6.3"):
        t = _table(number)
        base = TableCase(t.rows[0][1], baseline=True)
        for label, fname in t.rows:
            out.append(
                RatioSpec(
                    ADAPTIVE_BEATS_PDFF,
                    f"{number} {label} / PD-FF (vs q_d)",
                    TableCase(fname),
                    base,
                )
            )
    return out


#: Every ratio of every claim, in the report's order.
RATIOS: tuple[RatioSpec, ...] = (*_fo_over_io(), *_l1_over_mrac(), *_adaptive_over_pdff())
