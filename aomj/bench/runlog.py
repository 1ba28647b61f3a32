"""The run log, ``OUT/runs.jsonl``: one complete JSON record per line, appended durably as runs
finish, repaired on open (a last line cut off mid-write is dropped), and the current record of
each run (:func:`latest`)."""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Iterable
from pathlib import Path
from typing import TextIO

from aomj.bench.config import RunKey
from aomj.bench.worker import RECORD_FORMAT, Record
from aomj.errors import AomjError
from aomj.fileio import output_error

__all__ = ["RunLog", "latest", "load_records", "record_key"]


def record_key(rec: Record) -> RunKey:
    """(problem, planner, seed) of a record."""
    return (rec["problem"], rec["planner"], int(rec["seed"]))


class RunLog:
    """``runs.jsonl``: one complete JSON record per line, appended durably."""

    def __init__(self, path: str | Path):
        self.path = Path(path)

    def read(self, repair: bool = False, warn: TextIO | None = None) -> list[Record]:
        """Every complete record in file order.

        A last line without its newline was cut off mid-write (records are written with one
        ``write`` ending in a newline): it is skipped, and with ``repair`` cut off the file. So is
        a garbled last line. A garbled line before the last is damage this does not guess about:
        AomjError.
        """
        if not self.path.exists():
            return []
        data = self.path.read_bytes()
        cut = data.rfind(b"\n") + 1  # end of the last complete line
        lines = data[:cut].split(b"\n")[:-1]
        records: list[Record] = []
        pos = 0
        for n, line in enumerate(lines):
            if line.strip():
                try:
                    rec = json.loads(line)
                    if not isinstance(rec, dict) or rec.get("format") != RECORD_FORMAT:
                        raise ValueError("not a record")
                except ValueError:
                    if n < len(lines) - 1:
                        raise AomjError(f"{self.path}:{n + 1}: not a benchmark record; the file is damaged "
                                        f"(fix or remove that line, or use a new --out)") from None
                    cut = pos
                    break
                records.append(rec)
            pos += len(line) + 1
        if cut < len(data):
            if warn is not None:
                warn.write(f"aomj bench: {self.path}: ignoring an incomplete last line ({len(data) - cut} bytes)"
                           f"{'; cut off' if repair else ''}\n")
            if repair:
                try:
                    with open(self.path, "r+b") as f:
                        f.truncate(cut)
                        f.flush()
                        os.fsync(f.fileno())
                except OSError as e:
                    raise output_error(self.path, e) from None
        return records

    def append(self, rec: Record) -> None:
        """Append ``rec`` as one line with a single write, then flush and fsync. A write that
        fails (a full disk) raises OutputError and leaves no partial line behind."""
        line = (json.dumps(rec, allow_nan=False, separators=(",", ":")) + "\n").encode()
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
        except OSError as e:
            raise output_error(self.path, e) from None
        try:
            start = os.fstat(fd).st_size
            try:
                view = memoryview(line)
                while view:
                    n = os.write(fd, view)
                    view = view[n:]
                os.fsync(fd)
            except OSError as e:
                with contextlib.suppress(OSError):
                    os.ftruncate(fd, start)  # no partial line: the log stays as it was
                raise output_error(self.path, e) from None
        finally:
            os.close(fd)


def latest(records: Iterable[Record]) -> dict[RunKey, Record]:
    """The last record of each (problem, planner, seed), except that a later error does not
    replace an earlier finished run."""
    out: dict[RunKey, Record] = {}
    for r in records:
        k = record_key(r)
        if k in out and out[k].get("error") is None and r.get("error") is not None:
            continue
        out[k] = r
    return out


def load_records(out: str | Path) -> list[Record]:
    """The current record of every run in a bench directory (see :func:`latest`)."""
    return list(latest(RunLog(Path(out) / "runs.jsonl").read()).values())
