"""A bench folder's lock: a second bench on a busy folder exits 2 naming the holder (in this
process or another), a stale lock (its holder dead, or its pid reused) is taken over with a
line on stderr, a lock from another host is refused, and the lock is gone once a bench ends."""

from __future__ import annotations

import io
import json
import os
import signal
import socket
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from aomj.bench import LOCK_NAME, BenchConfig, BenchLock, BenchLockedError, run_bench
from aomj.cli import main

ROOT = Path(__file__).resolve().parent.parent
ARGV = ["bench", "--problems", "kink", "--planners", "ao-rrt", "--trials", "1", "--iterations", "20",
        "--workers", "0", "--no-plot", "--quiet"]

HOLD = textwrap.dedent("""
    import sys, time
    from aomj.bench import BenchLock
    lock = BenchLock(sys.argv[1]).acquire()
    print("locked", flush=True)
    time.sleep(60)
""")


@pytest.fixture
def holder(tmp_path):
    """Another process holding the lock of tmp_path/b."""
    out = tmp_path / "b"
    p = subprocess.Popen([sys.executable, "-c", HOLD, str(out)], stdout=subprocess.PIPE, text=True, cwd=ROOT)
    assert p.stdout.readline().strip() == "locked"
    yield out, p
    if p.poll() is None:
        p.kill()
        p.wait()


def test_busy_folder_exits_2_naming_the_holder(holder, capsys):
    out, p = holder
    assert main([*ARGV, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert f"pid {p.pid} on host {socket.gethostname()}" in err[0] and "in use by another aomj bench" in err[0]
    assert str(out / LOCK_NAME) in err[0]
    assert not (out / "runs.jsonl").exists()  # nothing ran, nothing was appended
    info = json.loads((out / LOCK_NAME).read_text())  # the holder's lock is untouched
    assert info["pid"] == p.pid and info["host"] == socket.gethostname() and info["started"]


def test_lock_of_a_killed_bench_is_taken_over(holder):
    out, p = holder
    p.send_signal(signal.SIGKILL)
    p.wait()
    assert json.loads((out / LOCK_NAME).read_text())["pid"] == p.pid  # left behind
    (out / ".summary.csv.k1ll3d00.tmp").write_text("half")  # an atomic write the kill cut short
    err = io.StringIO()
    res = run_bench(BenchConfig(["kink"], ["ao-rrt"], trials=1, iterations=20), out, workers=0, plot=False,
                    progress=err)
    assert res.exit_code == 0 and res.took_over_lock
    line = next(x for x in err.getvalue().splitlines() if "stale lock" in x)
    assert f"pid {p.pid}" in line and "no longer running" in line and "removed 1 temporary file" in line
    assert not (out / ".summary.csv.k1ll3d00.tmp").exists()
    assert not (out / LOCK_NAME).exists()  # released at the end


def _lock_file(out: Path, **kw):
    out.mkdir(parents=True, exist_ok=True)
    info = {"pid": os.getpid(), "host": socket.gethostname(), "started": "2026-01-01T00:00:00+00:00",
            "command": "aomj bench", "pid_start": None, **kw}
    (out / LOCK_NAME).write_text(json.dumps(info))


def test_a_reused_pid_is_stale(tmp_path):
    """The lock names a live process, but not the one that took it (another start time)."""
    out = tmp_path / "b"
    _lock_file(out, pid=os.getppid(), pid_start="1")
    err = io.StringIO()
    with BenchLock(out, warn=err) as lock:
        assert lock.stale and lock.took_over.pid == os.getppid()
        assert json.loads((out / LOCK_NAME).read_text())["pid"] == os.getpid()
    assert "stale lock" in err.getvalue()


def test_a_live_holder_without_flock_is_busy(tmp_path):
    """The lock names a live process that took it (same start time) though its flock is free
    (a filesystem without flock): busy, not stale."""
    from aomj.bench.lock import _process_start

    out = tmp_path / "b"
    _lock_file(out, pid=os.getppid(), pid_start=_process_start(os.getppid()))
    with pytest.raises(BenchLockedError, match=f"pid {os.getppid()}"):
        BenchLock(out, warn=None).acquire()


def test_a_lock_from_another_host_is_refused(tmp_path):
    out = tmp_path / "b"
    _lock_file(out, pid=12345, host="some-other-host")
    with pytest.raises(BenchLockedError, match=r"another host: pid 12345 on host some-other-host.*remove .*bench.lock"):
        BenchLock(out, warn=None).acquire()


def test_two_locks_in_one_process(tmp_path):
    with BenchLock(tmp_path, warn=None):
        with pytest.raises(BenchLockedError, match=f"pid {os.getpid()}"):
            BenchLock(tmp_path, warn=None).acquire()
    with BenchLock(tmp_path, warn=None) as again:  # released: free again
        assert not again.stale
    assert not (tmp_path / LOCK_NAME).exists()


def test_released_after_a_bench_and_after_an_error(tmp_path, capsys):
    out = tmp_path / "b"
    assert main([*ARGV, "--out", str(out)]) == 0
    assert not (out / LOCK_NAME).exists()
    # a bench that stops with an error (a changed budget) releases the lock too
    changed = [*ARGV]
    changed[changed.index("--iterations") + 1] = "30"
    assert main([*changed, "--out", str(out)]) == 2
    assert "new --out" in capsys.readouterr().err
    assert not (out / LOCK_NAME).exists()
    assert main([*ARGV, "--out", str(out)]) == 0
