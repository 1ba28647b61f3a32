"""The lock of a bench folder: while a bench writes ``OUT``, ``OUT/bench.lock`` names it (pid,
host, start time, command), and a second bench on the same folder stops with
:class:`BenchLockedError` naming the holder instead of interleaving its records.

The lock is the file's ``flock``, which the system releases when the holder exits however it
ends (a SIGKILL included); the file's contents say who holds it. A lock file left by a holder
that is gone (a dead pid on this host, or a pid since reused by another program) is stale: the
next bench takes it over and says so. A lock file written on another host whose ``flock`` is
free cannot be told from a live holder whose lock this filesystem does not share, so it is
refused, with the file to remove if that bench is not running.

Taking the lock also removes the temporary files that an atomic write killed midway left in
the folder (``.<name>.<random>.tmp``, see :mod:`aomj.fileio`).
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import socket
import sys
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, TextIO

from aomj.errors import AomjError
from aomj.fileio import output_error

try:
    import fcntl
except ImportError:  # pragma: no cover - not on POSIX: the pid check alone
    fcntl = None  # type: ignore[assignment]

__all__ = ["LOCK_NAME", "BenchLock", "BenchLockedError", "LockHolder"]

LOCK_NAME = "bench.lock"


class BenchLockedError(AomjError):
    """Another bench holds the folder's lock; ``holder`` says who."""

    def __init__(self, message: str, holder: "LockHolder | None" = None):
        super().__init__(message)
        self.holder = holder


def _process_start(pid: int) -> str | None:
    """The process's start time (clock ticks since boot, from /proc), None where unknown."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
        return stat[stat.rindex(")") + 2:].split()[19]
    except (OSError, ValueError, IndexError):
        return None


def _process_state(pid: int) -> str | None:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
        return stat[stat.rindex(")") + 2:].split()[0]
    except (OSError, ValueError, IndexError):
        return None


@dataclass
class LockHolder:
    """Who holds (or held) a bench folder's lock."""

    pid: int
    host: str
    started: str
    command: str = ""
    pid_start: str | None = None

    @classmethod
    def me(cls) -> "LockHolder":
        return cls(os.getpid(), socket.gethostname(), datetime.now(timezone.utc).isoformat(timespec="seconds"),
                   " ".join([Path(sys.argv[0]).name, *sys.argv[1:]]) if sys.argv and sys.argv[0] else "",
                   _process_start(os.getpid()))

    @classmethod
    def parse(cls, text: str) -> "LockHolder | None":
        try:
            d = json.loads(text)
            return cls(int(d["pid"]), str(d["host"]), str(d["started"]), str(d.get("command", "")),
                       d.get("pid_start"))
        except (ValueError, KeyError, TypeError):
            return None

    def to_json(self) -> str:
        return json.dumps({"pid": self.pid, "host": self.host, "started": self.started, "command": self.command,
                           "pid_start": self.pid_start}) + "\n"

    def describe(self) -> str:
        cmd = f" (`{self.command}`)" if self.command else ""
        return f"pid {self.pid} on host {self.host}, started {self.started}{cmd}"

    def running(self) -> bool | None:
        """Whether the holder still runs: None when it is on another host (cannot tell)."""
        if self.host != socket.gethostname():
            return None
        try:
            os.kill(self.pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:
            pass
        if _process_state(self.pid) in ("Z", "X"):
            return False
        now = _process_start(self.pid)
        return not (self.pid_start is not None and now is not None and now != self.pid_start)


def _read(fd: int) -> str:
    os.lseek(fd, 0, os.SEEK_SET)
    chunks = []
    while True:
        b = os.read(fd, 65536)
        if not b:
            break
        chunks.append(b)
    return b"".join(chunks).decode("utf-8", "replace")


class BenchLock:
    """The lock of the bench folder ``folder``, held between :meth:`acquire` and
    :meth:`release` (or inside ``with``). ``warn`` gets the line about a stale lock taken over.
    """

    def __init__(self, folder: str | Path, warn: TextIO | None = sys.stderr):
        self.folder = Path(folder)
        self.path = self.folder / LOCK_NAME
        self.warn = warn
        self.fd: int | None = None
        #: a stale lock was taken over; ``took_over`` names its holder where the file was readable
        self.stale = False
        self.took_over: LockHolder | None = None
        #: temporary files of killed atomic writes removed when the lock was taken
        self.removed_temporaries = 0

    def _busy(self, holder: LockHolder | None, why: str = "") -> BenchLockedError:
        who = holder.describe() if holder else "another process (it has not written its details yet)"
        return BenchLockedError(f"{self.folder} is in use by another aomj bench: {who}{why}; wait for it to "
                                f"finish or use another --out (lock file {self.path})", holder)

    def _open_locked(self) -> int:
        """Open the lock file and take its flock (BenchLockedError if another holds it)."""
        for _ in range(50):
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
            except OSError as e:
                raise output_error(self.path, e) from None
            if fcntl is not None:
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except OSError as e:
                    if e.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                        return fd  # no flock on this filesystem: the pid check alone
                    holder = LockHolder.parse(_read(fd))
                    os.close(fd)
                    raise self._busy(holder) from None
            try:  # the holder before us may have removed the file as we opened it: lock the new one
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                return fd
            os.close(fd)
        raise BenchLockedError(f"{self.path}: cannot take the lock: the file keeps changing")

    def acquire(self) -> "BenchLock":
        self.folder.mkdir(parents=True, exist_ok=True)
        fd = self._open_locked()
        try:
            text = _read(fd)
            if text.strip():
                old = LockHolder.parse(text)
                running = old.running() if old is not None else False
                if old is not None and running is None:
                    raise BenchLockedError(
                        f"{self.folder} is locked by an aomj bench on another host: {old.describe()}; aomj cannot "
                        f"tell whether it still runs: if it does not, remove {self.path}", old)
                if running:
                    raise self._busy(old, " (it runs, though its lock is not held: does this filesystem "
                                          "support flock?)")
                self.stale, self.took_over = True, old
            me = LockHolder.me()
            os.ftruncate(fd, 0)
            os.lseek(fd, 0, os.SEEK_SET)
            os.write(fd, me.to_json().encode())
            os.fsync(fd)
        except BaseException:
            os.close(fd)
            raise
        self.fd = fd
        self.removed_temporaries = self._remove_temporaries()
        if self.warn is not None and self.stale:
            gone = self.took_over.describe() if self.took_over is not None else "an unreadable lock file"
            extra = (f"; removed {self.removed_temporaries} temporary file(s) of interrupted writes"
                     if self.removed_temporaries else "")
            self.warn.write(f"aomj bench: {self.path}: taking over the stale lock of {gone}, which is no "
                            f"longer running{extra}\n")
            self.warn.flush()
        return self

    def _remove_temporaries(self) -> int:
        n = 0
        for d in [self.folder, *(p for p in (self.folder / "trajectories").glob("*") if p.is_dir())]:
            for tmp in d.glob(".*.tmp"):
                with contextlib.suppress(OSError):
                    tmp.unlink()
                    n += 1
        return n

    def release(self) -> None:
        """Remove the lock file, then let go of its flock."""
        if self.fd is None:
            return
        with contextlib.suppress(OSError):
            self.path.unlink()
        os.close(self.fd)
        self.fd = None

    def __enter__(self) -> "BenchLock":
        return self.acquire() if self.fd is None else self

    def __exit__(self, *exc: Any) -> None:
        self.release()
