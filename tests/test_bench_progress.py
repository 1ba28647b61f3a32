"""The bench's live progress: the display (redrawn every second on a terminal with the runs in
flight and their best cost, plain lines elsewhere, config order), the progress messages of
local worker processes, and stopping workers: an interrupted executor stops its runs, and a
killed bench leaves no workers behind."""

from __future__ import annotations

import io
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

from aomj.bench import BenchConfig, ProgressDisplay, execute_local, validate

ROOT = Path(__file__).resolve().parent.parent


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


class Terminal(io.StringIO):
    def isatty(self):
        return True


def progress(key, t, it, best):
    return {"kind": "progress", "key": list(key), "time": t, "iteration": it, "nodes": it, "best": best}


def record(key, solved=True, cost=1.0):
    return {"problem": key[0], "planner": key[1], "seed": key[2], "solved": solved, "cost": cost,
            "time_to_first": 0.1, "counters": {"iterations": 10}, "error": None}


A, B, C = ("kink", "ao-rrt", 0), ("kink", "ao-rrt", 1), ("pendulum", "ao-est", 0)


def test_terminal_display_redraws_every_second_with_the_runs_in_flight():
    clock, term = Clock(), Terminal()
    d = ProgressDisplay(3, 0, term, order=[A, B, C], clock=clock)
    d.tick()
    d.message({"kind": "start", "key": list(C)})
    d.message({"kind": "start", "key": list(A)})
    assert [r.key for r in d.runs()] == [A, C]  # the configuration's order, not arrival order
    before = term.getvalue()
    clock.t = 0.5
    d.message(progress(A, 0.5, 1200, 0.91))
    assert term.getvalue() == before  # not yet a second since the last redraw
    clock.t = 1.0
    d.message(progress(A, 1.0, 2400, 0.875))
    out = term.getvalue()[len(before):]
    assert "kink ao-rrt seed 0: 1.0 s, 2400 it, best 0.875" in out
    assert "pendulum ao-est seed 0: 0.0 s, 0 it, no solution yet" in out
    assert out.index("kink ao-rrt seed 0") < out.index("pendulum ao-est")
    assert "\x1b[" in out  # redrawn in place
    # no run finished, and the display still moves on: the next second redraws the time
    clock.t = 2.0
    d.tick()
    assert "elapsed 2s" in term.getvalue().rsplit("\x1b[J", 1)[-1]
    d.record(record(A))
    last = term.getvalue().rsplit("\x1b[J", 1)[-1]
    assert "1/3 runs" in last and "kink ao-rrt seed 0" not in last and "pendulum ao-est seed 0" in last
    d.message(progress(A, 1.6, 3000, 0.87))  # a late message of a finished run
    assert A not in d.in_flight
    d.close()
    assert term.getvalue().endswith("\n")


def test_plain_display_prints_a_line_every_so_often():
    clock, log = Clock(), io.StringIO()
    d = ProgressDisplay(2, 0, log, order=[A, B], every=10.0, clock=clock)
    d.tick()
    d.message({"kind": "start", "key": list(B)})
    d.message(progress(B, 3.0, 500, None))
    assert log.getvalue().count("\n") == 1  # the first line only
    clock.t = 10.0
    d.message(progress(B, 10.0, 900, 2.5))
    lines = log.getvalue().splitlines()
    assert len(lines) == 2 and "in flight: kink ao-rrt seed 1 (10.0 s, 900 it, best 2.5)" in lines[1]
    d.record(record(A))
    d.record(record(B))
    lines = log.getvalue().splitlines()
    assert len(lines) == 3 and lines[-1].startswith("aomj bench: 2/2 runs") and "in flight" not in lines[-1]


def test_finished_lines():
    log = io.StringIO()
    d = ProgressDisplay(2, 0, log, show_finished=True, every=1e9)
    d.record(record(A, cost=0.875))
    d.record({**record(B), "error": {"type": "RuntimeError", "message": "boom"}})
    out = log.getvalue()
    assert "kink ao-rrt seed 0: cost 0.875, first at 0.10 s, 10 it" in out
    assert "kink ao-rrt seed 1: FAILED RuntimeError: boom" in out and "1 failed" in out


def _specs(time_limit, trials=2):
    return validate(BenchConfig(["kink"], ["ao-rrt"], trials=trials, time_limit=time_limit))[0]


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def test_local_workers_report_progress_and_stop_when_closed():
    """Runs in worker processes send start and progress messages (time, iterations, best cost
    so far) while they plan, and the executor ticks every `tick` seconds in between, so a
    display can redraw with no run finished. Closed (an interrupted bench), the executor stops
    its workers' 30-s runs through the stop event (no private access to the pool): they are
    gone well within the grace period."""
    msgs, ticks = [], 0
    gen = execute_local(_specs(30.0), 2, on_message=msgs.append, tick=0.2)

    def solved_keys():
        return {tuple(m["key"]) for m in msgs if m["kind"] == "progress" and m["best"] is not None}

    t_end = time.monotonic() + 60
    while len(solved_keys()) < 2 and time.monotonic() < t_end:
        assert next(gen) is None  # a tick: no 30-s run has finished
        ticks += 1
    assert ticks >= 2 and solved_keys() == {("kink", "ao-rrt", 0), ("kink", "ao-rrt", 1)}
    for seed in (0, 1):
        mine = [m for m in msgs if m["key"] == ["kink", "ao-rrt", seed]]
        assert mine[0]["kind"] == "start" and mine[0]["pid"] != os.getpid()
        prog = [m for m in mine if m["kind"] == "progress"]
        assert [m["time"] for m in prog] == sorted(m["time"] for m in prog)
        assert [m["iteration"] for m in prog] == sorted(m["iteration"] for m in prog)
        bests = [m["best"] for m in prog if m["best"] is not None]
        assert bests == sorted(bests, reverse=True)
    pids = {m["pid"] for m in msgs if m["kind"] == "start"}
    assert len(pids) == 2 and all(_alive(p) for p in pids)
    t0 = time.monotonic()
    gen.close()
    assert time.monotonic() - t0 < 3.0  # well inside the grace period: they stopped, not killed
    deadline = time.monotonic() + 5
    while any(_alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(_alive(p) for p in pids)


def test_workers_of_a_killed_bench_exit():
    """SIGKILL of the process running a bench: its worker processes notice and exit instead of
    planning (or waiting) on for nobody."""
    script = textwrap.dedent("""
        import sys
        from aomj.bench import BenchConfig, execute_local, validate
        specs = validate(BenchConfig(["kink"], ["ao-rrt"], trials=1, time_limit=60.0))[0]
        def on_message(m):
            if m["kind"] == "progress":
                print(m["key"], flush=True)
        for _ in execute_local(specs, 1, on_message=on_message, tick=0.2):
            pass
    """)
    p = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        assert p.stdout.readline()  # the worker is planning
        children = _descendants(p.pid)
        assert children
        p.send_signal(signal.SIGKILL)
        p.wait(10)
        deadline = time.monotonic() + 6
        while any(_alive(c) for c in children) and time.monotonic() < deadline:
            time.sleep(0.1)
        left = [c for c in children if _alive(c)]
        assert not left, f"workers left behind: {left}"
    finally:
        if p.poll() is None:
            p.kill()


def _descendants(pid):
    """Every live descendant of ``pid`` (from /proc)."""
    parents = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
                parents[int(d.name)] = int(stat[stat.rindex(")") + 2:].split()[1])
            except (OSError, ValueError, IndexError):
                pass
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        kids = [c for c, pp in parents.items() if pp == p]
        out += kids
        todo += kids
    return out
