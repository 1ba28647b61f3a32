"""aomj.fileio: a write that fails (a full disk, for real on a small tmpfs and through a write
that raises ENOSPC) is one OutputError naming the file; the previous file stays intact and no
temporary file is left behind."""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

import pytest

from aomj.errors import OutputError
from aomj.fileio import atomic_path, atomic_write_bytes, atomic_write_text
from fullfs import fill, small_tmpfs


def test_writes_and_replaces(tmp_path):
    p = tmp_path / "sub" / "f.txt"
    assert atomic_write_text(p, "one") == p
    atomic_write_text(p, "two")
    assert p.read_text() == "two"
    assert sorted(x.name for x in p.parent.iterdir()) == ["f.txt"]
    mode = stat.S_IMODE(p.stat().st_mode)
    umask = os.umask(0)
    os.umask(umask)
    assert mode == 0o666 & ~umask  # as an ordinary open() would create it, not mkstemp's 0600


def test_enospc_keeps_the_previous_file(tmp_path, monkeypatch):
    p = tmp_path / "f.bin"
    p.write_bytes(b"previous")
    real_open = open

    class Full:
        def __init__(self, f):
            self.f = f

        def write(self, data):
            raise OSError(errno.ENOSPC, "No space left on device")

        def __getattr__(self, name):
            return getattr(self.f, name)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.f.close()

    def full_open(file, mode="r", *a, **kw):
        f = real_open(file, mode, *a, **kw)
        return Full(f) if "w" in mode else f

    monkeypatch.setattr("builtins.open", full_open)
    with pytest.raises(OutputError) as ei:
        atomic_write_bytes(p, b"new contents")
    monkeypatch.undo()
    msg = str(ei.value)
    assert str(p) in msg and "No space left on device" in msg and "\n" not in msg
    assert ei.value.path == str(p)
    assert p.read_bytes() == b"previous"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["f.bin"]


def test_an_exception_in_the_block_removes_the_temporary_file(tmp_path):
    p = tmp_path / "f"
    p.write_text("previous")
    with pytest.raises(ZeroDivisionError):
        with atomic_path(p) as tmp:
            tmp.write_text("half")
            1 / 0
    assert p.read_text() == "previous" and sorted(x.name for x in tmp_path.iterdir()) == ["f"]


def test_a_real_full_filesystem(tmp_path):
    with small_tmpfs(tmp_path) as fs:
        p = fs / "t.json"
        atomic_write_text(p, "previous")
        fill(fs)
        with pytest.raises(OutputError, match="No space left on device") as ei:
            atomic_write_text(p, "x" * 100_000)
        assert str(p) in str(ei.value)
        assert p.read_text() == "previous"
        assert sorted(x.name for x in fs.iterdir()) == ["filler", "t.json"]
        # once there is room again the same call succeeds
        (fs / "filler").unlink()
        atomic_write_text(p, "x" * 1000)
        assert p.read_text() == "x" * 1000


def test_unwritable_folder(tmp_path):
    if os.geteuid() == 0:
        pytest.skip("root writes anywhere")
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o500)
    try:
        with pytest.raises(OutputError, match="Permission denied"):
            atomic_write_text(d / "f", "x")
    finally:
        d.chmod(0o700)


def test_a_folder_in_the_way(tmp_path):
    (tmp_path / "f").mkdir()
    with pytest.raises(OutputError) as ei:
        atomic_write_text(tmp_path / "f", "x")
    assert str(tmp_path / "f") in str(ei.value)
    assert sorted(x.name for x in tmp_path.iterdir()) == ["f"]
    assert Path(tmp_path / "f").is_dir()
