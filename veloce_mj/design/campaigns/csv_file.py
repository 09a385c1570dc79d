"""``runs.csv`` of a campaign: one row per run, appended and flushed as runs finish.

Columns (:func:`campaign_columns`): ``run_id, index, variant, sample, seed``, one column per
varying override key (JSON for non-scalars), ``status, message, J``, every metric (units in
the names) and ``wall_time_s``. Floats are written by their shortest round-trip repr, so a
row reads back exactly. An existing file is resumed (:class:`CsvSink`): its run ids are the
runs already done, and a torn last line (a crash mid-write) is dropped.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from veloce_mj.design.campaigns.spec import CampaignSpec, canonical_json
from veloce_mj.design.campaigns.task import metric_columns
from veloce_mj.errors import OutputError

CSV_NAME = "runs.csv"
META_COLUMNS = ("run_id", "index", "variant", "sample", "seed")
RESULT_COLUMNS = ("status", "message", "J")


def campaign_columns(spec: CampaignSpec) -> list[str]:
    """The CSV header of a campaign, each column once, in order."""
    columns = [*META_COLUMNS, *spec.swept_keys(), *RESULT_COLUMNS, *metric_columns(), "wall_time_s"]
    return list(dict.fromkeys(columns))


def _cell(v: object) -> str:
    """The CSV text of a value: "" for None, true/false, shortest repr for floats, JSON for
    the rest that is not a scalar."""
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, int | str):
        return str(v)
    if isinstance(v, np.floating | np.integer):
        return repr(v.item())
    return canonical_json(v)


class CsvSink:
    """Append-only CSV of run rows, flushed after each row; resumes an existing file.

    Parameters
    ----------
    path : Path
        The CSV file.
    columns : Sequence[str]
        The header. An existing file must have the same header; a torn last line (a crash
        mid-write) is dropped.

    Attributes
    ----------
    done : set[str]
        Run ids in the file.
    """

    def __init__(self, path: Path, columns: Sequence[str]):
        self.path, self.columns = path, list(columns)
        self.done: set[str] = set()
        if path.exists() and path.stat().st_size > 0:
            self._recover()
            self._f = path.open("a", newline="")
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            self._f = path.open("w", newline="")
            csv.writer(self._f).writerow(self.columns)
            self._f.flush()
        self._w = csv.writer(self._f)

    def _recover(self) -> None:
        data = self.path.read_bytes()
        if not data.endswith(b"\n"):  # torn last row
            data = data[: data.rfind(b"\n") + 1]
            self.path.write_bytes(data)
        with self.path.open(newline="") as f:
            reader = csv.reader(f)
            header = next(reader, None)
            if header != self.columns:
                raise OutputError(
                    f"{self.path} has other columns than this campaign (a different spec?); "
                    "use another output folder or remove it"
                )
            for row in reader:
                if row:
                    self.done.add(row[0])

    def write(self, row: Mapping[str, Any]) -> None:
        """Append one row (missing columns empty) and flush it to disk."""
        self._w.writerow([_cell(row.get(c)) for c in self.columns])
        self._f.flush()
        self.done.add(str(row["run_id"]))

    def close(self) -> None:
        """Close the file."""
        self._f.close()


def read_rows(path: str | os.PathLike[str]) -> list[dict[str, str]]:
    """The rows of a campaign CSV as dicts of strings."""
    with Path(path).open(newline="") as f:
        return list(csv.DictReader(f))


def cell_float(s: str | None) -> float:
    """A CSV cell as a float (NaN for a missing, empty or non-numeric cell)."""
    if s is None:  # a short row read by csv.DictReader
        return math.nan
    try:
        return float(s)
    except ValueError:
        return math.nan
