"""MuJoCo's warnings while planning (aomj.mjwarnings): collected by kind, instability kept
quiet, other kinds reported once, and MuJoCo's handler put back however collectors nest."""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
import warnings

import mujoco
import pytest

from aomj.mjwarnings import MujocoWarning, collect, kind
from models_for_tests import BLOWUP_TOML, BLOWUP_XML

UNSTABLE_MSG = "Nan, Inf or huge value in QACC at DOF 1. The simulation is unstable. Time = 0.0100."


def test_kind_drops_the_time_and_numbers():
    assert kind(UNSTABLE_MSG) == "Nan, Inf or huge value in QACC at DOF #. The simulation is unstable."
    assert kind("Too many contacts 12") == "Too many contacts #"


def test_instability_is_counted_and_not_reported():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with collect() as c:
            handler = mujoco.get_mju_user_warning()
            for _ in range(3):
                handler(UNSTABLE_MSG)
    assert c.unstable == 3 and c.others() == {}


def test_other_kinds_are_reported_once_with_their_counts():
    with pytest.warns(MujocoWarning, match=r"2 x 'Pre-allocated constraint buffer is full\.'") as rec:
        with collect() as c:
            handler = mujoco.get_mju_user_warning()
            handler(UNSTABLE_MSG)
            handler("Pre-allocated constraint buffer is full. Time = 0.5000.")
            handler("Pre-allocated constraint buffer is full. Time = 0.6000.")
    assert len(rec) == 1 and c.unstable == 1


def test_the_previous_handler_is_back_after_nested_and_concurrent_collectors():
    seen: list[str] = []
    original = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(seen.append)
    try:
        mine = mujoco.get_mju_user_warning()
        inside = threading.Event()
        leave = threading.Event()

        def other_run():
            with collect():
                inside.set()
                leave.wait(5)

        t = threading.Thread(target=other_run)
        with collect() as outer:
            t.start()
            assert inside.wait(5)
            with collect() as inner:
                mujoco.get_mju_user_warning()(UNSTABLE_MSG)
        # the outer one ended while the thread's still runs: the handler stays installed
        leave_handler = mujoco.get_mju_user_warning()
        leave.set()
        t.join(5)
        assert leave_handler is not mine
        assert mujoco.get_mju_user_warning() is mine
        assert outer.unstable == inner.unstable == 1 and seen == []
    finally:
        mujoco.set_mju_user_warning(original)


CTRL_C_SCRIPT = """
import os, signal, sys, threading, time
import aomj
p = aomj.load_problem(sys.argv[1])
for k, delay in enumerate((0.1, 0.25, 0.4, 0.55)):
    armed = []

    def arm(event, delay=delay):  # the signal comes a while after planning has started
        if not armed:
            armed.append(threading.Timer(delay, os.kill, (os.getpid(), signal.SIGINT)))
            armed[0].start()

    r = aomj.plan(p, "ao-rrt" if k % 2 == 0 else "ao-est", time_limit=20, seed=k, nthread=1, listeners=[arm])
    assert r.stop_reason == "interrupted" and r.diverged > 0, (r.stop_reason, r.diverged, r.iterations, r.wall_time)
    print("interrupted", k, flush=True)
"""


def _signals_as_in_a_terminal() -> None:
    """In the child before exec: SIGINT delivered as to a command typed in a terminal (a suite
    started as a background job inherits SIGINT ignored, and Python then keeps ignoring it)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


def test_ctrl_c_on_a_blowing_up_model_returns_the_best_so_far(tmp_path):
    """Ctrl-C while MuJoCo is warning about unstable steps in the planning thread. With a
    Python function as MuJoCo's warning handler, Python delivered the KeyboardInterrupt inside
    it, the exception could not unwind through MuJoCo's C, and the process aborted (7 of 8
    timed SIGINTs); the handler is now a list append, which never sees the signal."""
    (tmp_path / "blowup.xml").write_text(BLOWUP_XML)
    (tmp_path / "blowup.toml").write_text(BLOWUP_TOML)
    (tmp_path / "run.py").write_text(CTRL_C_SCRIPT)
    r = subprocess.run([sys.executable, "run.py", "blowup.toml"], cwd=tmp_path, capture_output=True, text=True,
                       timeout=120, preexec_fn=_signals_as_in_a_terminal)
    assert r.returncode == 0, (r.returncode, r.stdout, r.stderr[-2000:])
    assert r.stdout.split() == ["interrupted", "0", "interrupted", "1", "interrupted", "2", "interrupted", "3"]
    assert "WARNING" not in r.stderr and not (tmp_path / "MUJOCO_LOG.TXT").exists()
