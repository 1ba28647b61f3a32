"""Atomic output files: every file aomj writes (trajectories, recordings, bench records and
figures) goes to a temporary file beside its destination, is flushed to disk and renamed into
place, so a destination holds either its previous contents or the complete new ones, never a
half-written file, whatever stops the process or fills the disk.

A write that fails for a reason outside the program (a full disk, no permission, a read-only
filesystem) raises :class:`OutputError`, one line naming the file and the reason.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from aomj.errors import OutputError

__all__ = ["OutputError", "atomic_path", "atomic_write_bytes", "atomic_write_text", "output_error", "publish",
           "temp_beside"]


def output_error(path: str | os.PathLike[str], exc: OSError) -> OutputError:
    """The one-line error for a failed write of ``path``."""
    reason = exc.strerror or str(exc)
    return OutputError(f"{path}: cannot write: {reason} (the previous file, if any, is unchanged)", path=str(path))


def _umask() -> int:
    try:  # Linux: read it without changing it (os.umask would, for a moment, for every thread)
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def temp_beside(path: str | os.PathLike[str]) -> Path:
    """A new empty temporary file beside ``path`` (``.<name>.<random>.tmp``), its folder created
    if missing; an OSError becomes :class:`OutputError`."""
    dest = Path(path)
    try:
        dest.parent.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=".tmp", dir=dest.parent)
        os.close(fd)
    except OSError as e:
        raise output_error(dest, e) from None
    return Path(name)


def publish(tmp: Path, path: str | os.PathLike[str]) -> None:
    """Rename the complete temporary file ``tmp`` (from :func:`temp_beside`) onto ``path``,
    with the mode an ordinary open() would have given it; on an OSError ``tmp`` is removed,
    ``path`` is untouched and :class:`OutputError` is raised."""
    try:
        # mkstemp creates the file 0600; give it the mode an ordinary open() would
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except OSError as e:
        tmp.unlink(missing_ok=True)
        raise output_error(path, e) from None


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """A temporary path beside ``path`` for a writer that wants a file name (``.<name>.<random>.tmp``).

    When the block ends normally the temporary file is fsynced and renamed onto ``path``; when it
    raises, the temporary file is removed and ``path`` is untouched. OSErrors (from the block or
    from the rename) become :class:`OutputError`.
    """
    tmp = temp_beside(path)
    try:
        yield tmp
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
    except OSError as e:
        tmp.unlink(missing_ok=True)
        raise output_error(path, e) from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    publish(tmp, path)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (see the module docstring); returns the path."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
    return Path(path)


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; returns the path."""
    return atomic_write_bytes(path, text.encode("utf-8"))
