"""A digest chain over a run log's metadata records.

MCAP's CRCs cover the chunks (the messages) and, where a reader checks it, the data section
as a whole; the metadata records (the scenario, the parameters, the result, the metrics,
``log_end``) sit outside the chunks, so a flipped bit in one of them would replay silently.
The writer therefore follows every batch of metadata records (the start records, the end
records, ``log_end``) with a *digest record* named ``sha256:<n>``, holding the SHA-256 of
the n metadata records before it (digest records excluded), each as the UTF-8 of
``json.dumps([name, sorted (key, value) pairs])`` fed in order. A reader recomputes the
chain record by record: a digest that disagrees, a digest record out of place, or a
finalized log (one with ``log_end``) whose last metadata record is not the digest covering
``log_end`` is damage. A log cut short keeps the digests of the batches written before the
cut, so its start records are checked too. Logs written before the chain existed have no
digest record at all and are read as before (nothing to check them against).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping, Sequence

#: Name prefix of a digest record; the count of records it covers follows.
PREFIX = "sha256:"
#: The key of a digest record holding the hex digest.
KEY = "sha256"
#: The metadata record a finalized log ends with (before its last digest).
END = "log_end"


def _encoded(name: str, record: Mapping[str, str]) -> bytes:
    """The bytes one metadata record adds to the chain."""
    text = json.dumps([name, sorted(record.items())], ensure_ascii=False)
    return text.encode("utf-8", "surrogatepass")


class Chain:
    """The running digest of the metadata records written so far (the writer's side)."""

    def __init__(self) -> None:
        self._hash = hashlib.sha256()
        self.count = 0

    def add(self, name: str, record: Mapping[str, str]) -> None:
        """Feed one metadata record (not a digest record)."""
        self._hash.update(_encoded(name, record))
        self.count += 1

    def record(self) -> tuple[str, dict[str, str]]:
        """The digest record of everything fed so far: (name, {KEY: hex})."""
        return f"{PREFIX}{self.count}", {KEY: self._hash.hexdigest()}


def is_digest(name: str) -> bool:
    """Whether a metadata record's name is a digest record's."""
    return name.startswith(PREFIX)


def verify(records: Sequence[tuple[str, Mapping[str, str]]]) -> tuple[int, str] | None:
    """Check a log's metadata records, in file order, against their digest records.

    Parameters
    ----------
    records : sequence of (str, mapping)
        Every metadata record of the log: (name, {key: value}), as read.

    Returns
    -------
    tuple of (int, str) or None
        The index of the record where the chain breaks and what is wrong (for the reader's
        damage message), or None when every digest holds, or when the log has no digest
        record (written before the chain).
    """
    if not any(is_digest(name) for name, _ in records):
        return None
    chain = Chain()
    for i, (name, record) in enumerate(records):
        if not is_digest(name):
            chain.add(name, record)
            continue
        expected_name, expected = chain.record()
        if name != expected_name or dict(record) != expected:
            return i, f"the digest record {name!r} does not match the {i} records before it"
    names = [name for name, _ in records]
    if END in names and (not is_digest(names[-1]) or names.index(END) != len(names) - 2):
        return names.index(END), f"the {END!r} record is not followed by its digest"
    return None
