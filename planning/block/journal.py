"""The block's journal: one JSON line per finished stop, written as results arrive.

The first line is a header ``{"journal": "harvest-arm block", "spec": digest, "stops": N}``;
every further line is one stop's record. A line cut short by an interruption is ignored on
reading, so ``--resume`` re-plans only the stops whose records are missing (or failed).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from arm.errors import InvalidInput
from planning.commands._common import to_jsonable

HEADER = "harvest-arm block"


class Journal:
    """Append-only JSON-lines file of stop records."""

    def __init__(self, path: Path, *, digest: str, stops: int, resume: bool):
        """Open ``path``: a fresh journal, or (``resume``) the one there, which must match.

        Raises:
            InvalidInput: ``--resume`` with a journal of another block.
        """
        self.path = Path(path)
        self.done: dict[str, dict] = {}
        if resume and self.path.exists():
            self.done = read_journal(self.path, digest=digest)
            self._file = self.path.open("a")
        else:
            self._file = self.path.open("w")
            self._write({"journal": HEADER, "spec": digest, "stops": stops})

    def add(self, record: dict) -> None:
        """Append one stop's record (flushed to disk at once)."""
        self._write(record)
        if record.get("status") == "done":
            self.done[record["key"]] = record

    def _write(self, value: dict) -> None:
        self._file.write(json.dumps(to_jsonable(value)) + "\n")
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        self._file.close()


def read_journal(path: Path, *, digest: str) -> dict[str, dict]:
    """The finished stops (key -> record) of the journal at ``path``; the last record of a key
    wins; failed stops are left out (a resumed block plans them again)."""
    lines = Path(path).read_text().splitlines()
    try:
        header = json.loads(lines[0]) if lines else {}
    except json.JSONDecodeError:
        header = {}
    if header.get("journal") != HEADER:
        raise InvalidInput("--resume", str(path), "a block journal (its first line is missing)")
    if header.get("spec") != digest:
        raise InvalidInput(
            "--resume", str(path), "the journal of this block (it was written for another one)"
        )
    done: dict[str, dict] = {}
    for line in lines[1:]:
        try:
            record = json.loads(line)
        except json.JSONDecodeError:
            continue  # cut short by the interruption
        if record.get("status") == "done":
            done[record["key"]] = record
        else:
            done.pop(record.get("key"), None)
    return done
