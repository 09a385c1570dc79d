"""The thesis' result tables as printed: Tables 5.3, 5.4, 6.2 and 6.3, and the indices' names.

:data:`THESIS` holds the printed values (thesis chapter 5, Tables 5.3 and 5.4, MRAC-PD;
chapter 6, Tables 6.2 and 6.3, L1-FF), in the order of :data:`METRIC_KEYS`. Units as the
thesis defines them in Appendix 7, with its erratum: Tables 5.3/5.4 swap the labels, the
Cartesian indices are in mm (IAE mm s, ITAE mm s^2, RMSE mm), the joint indices in deg, IUE in
N m s. :data:`TABLES` says which shipped scenario regenerates each row.
"""

from __future__ import annotations

from dataclasses import dataclass

#: The indices of every table, in the thesis' column order.
METRIC_KEYS = ("iae_c", "iae_j", "itae_c", "itae_j", "rmse_c", "rmse_j", "iue")
#: Column titles of the indices (the thesis' names).
METRIC_LABELS = {
    "iae_c": "IAE_c",
    "iae_j": "IAE_J",
    "itae_c": "ITAE_c",
    "itae_j": "ITAE_J",
    "rmse_c": "RMSE_c",
    "rmse_j": "RMSE_J",
    "iue": "IUE",
}

#: The thesis' printed values (Tables 5.3, 5.4, 6.2, 6.3), in the order of METRIC_KEYS.
THESIS: dict[str, dict[str, tuple[float, ...]]] = {
    "5.3": {
        "IO": (5.9, 1.5126, 22.0, 6.0734, 0.3984, 0.0974, 26.2650),
        "FO": (4.7, 1.2204, 17.2, 4.9217, 0.3150, 0.0802, 26.2580),
    },
    "5.4": {
        "IO": (9.2, 1.9882, 42.3, 8.5543, 0.9854, 0.2177, 99.7900),
        "FO": (8.8, 1.8621, 40.0, 8.0959, 0.7194, 0.1604, 99.7829),
    },
    "6.2": {
        "IO adaptation": (1.6, 0.3023, 1.0492, 0.2693, 0.2487, 0.1203, 28.3998),
        "FO adaptation": (0.7269, 0.2370, 0.8547, 0.1822, 0.2084, 0.1159, 28.3738),
        "FO filter": (0.9706, 0.2868, 1.016, 0.2475, 0.2380, 0.1191, 28.3918),
    },
    "6.3": {
        "IO adaptation": (2.5293, 0.6260, 3.5930, 0.8100, 0.4938, 0.1505, 34.6105),
        "FO adaptation": (1.9247, 0.4944, 2.8212, 0.6341, 0.3759, 0.1336, 34.5996),
        "FO filter": (2.3454, 0.5876, 3.3170, 0.7489, 0.4610, 0.1456, 34.6049),
    },
}


@dataclass(frozen=True)
class Table:
    """One thesis table: its rows (thesis label -> scenario file) and what it is about.

    Attributes
    ----------
    number : str
        The thesis' table number, e.g. ``"5.3"`` (a key of :data:`THESIS`).
    title : str
        What the table is about (the report's section title).
    rows : tuple of (label, scenario file name)
        The thesis' row label and the shipped scenario that regenerates it; the first row
        is the integer-order (IO) case the fractional rows are compared with.
    mrac : bool
        MRAC-PD table: errors are also reported against the reference-model output q_m.
    """

    number: str
    title: str
    rows: tuple[tuple[str, str], ...]
    mrac: bool = False

    @property
    def io_label(self) -> str:
        """The label of the integer-order row (the first)."""
        return self.rows[0][0]

    def thesis_row(self, label: str) -> dict[str, float]:
        """The thesis' printed values of row ``label``, index key -> value."""
        return dict(zip(METRIC_KEYS, THESIS[self.number][label], strict=True))


TABLES = (
    Table(
        "5.3",
        "MRAC-PD, nominal conditions (Appendix 6, T = 0.5 s)",
        (("IO", "mrac_pd_io.toml"), ("FO", "mrac_pd_fo.toml")),
        mrac=True,
    ),
    Table(
        "5.4",
        "MRAC-PD, 2 kg payload changing every 2 s (Appendix 6, T = 0.5 s)",
        (("IO", "mrac_pd_io_payload.toml"), ("FO", "mrac_pd_fo_payload.toml")),
        mrac=True,
    ),
    Table(
        "6.2",
        "L1-FF, nominal conditions (Appendix 6, T = 0.2 s)",
        (
            ("IO adaptation", "l1_ff_io.toml"),
            ("FO adaptation", "l1_ff_fo_adaptation.toml"),
            ("FO filter", "l1_ff_fo_filter.toml"),
        ),
    ),
    Table(
        "6.3",
        "L1-FF, 2 kg payload changing every 2.8 s (designed trajectory, T = 0.5 s)",
        (
            ("IO adaptation", "l1_ff_io_payload.toml"),
            ("FO adaptation", "l1_ff_fo_adaptation_payload.toml"),
            ("FO filter", "l1_ff_fo_filter_payload.toml"),
        ),
    ),
)
