"""``aomj.plan`` under faults: rollouts that blow the simulation up, problems without a solution,
interrupts at any point, and results that never contradict themselves.
"""

from __future__ import annotations

import math
import shutil
import time
import warnings
from pathlib import Path

import mujoco
import numpy as np
import pytest

import aomj
from aomj.events import NewBest, Progress
from models_for_tests import BLOWUP_TOML, BLOWUP_XML

MODELS = Path(__file__).resolve().parent.parent / "models"


@pytest.fixture(scope="module")
def blowup(tmp_path_factory) -> aomj.Problem:
    d = tmp_path_factory.mktemp("blowup")
    (d / "blowup.xml").write_text(BLOWUP_XML)
    (d / "blowup.toml").write_text(BLOWUP_TOML)
    return aomj.load_problem(d / "blowup.toml")


def walled_kink(d: Path) -> Path:
    """kink with a wall across the whole workspace at x = 0.8: the goal is unreachable."""
    xml = (MODELS / "kink.xml").read_text().replace(
        '<body name="robot">',
        '<geom name="wall" class="obstacle" pos="0.8 0.5 0" size="0.01 0.5 0.05"/>\n    <body name="robot">')
    assert "wall" in xml
    (d / "kink.xml").write_text(xml)
    shutil.copy(MODELS / "kink.toml", d / "kink.toml")
    return d / "kink.toml"


def consistent(res: aomj.PlanResult) -> None:
    """A result never contradicts itself."""
    if res.solved:
        assert res.trajectory is not None and math.isfinite(res.cost)
        assert res.trajectory.cost == res.cost == res.history[-1][2]
        assert res.time_to_first == res.history[0][0]
    else:
        assert res.trajectory is None and res.cost == math.inf and res.history == []
        assert res.time_to_first is None and res.to_json()["cost"] is None
    costs = [c for _, _, c in res.history]
    assert all(b < a for a, b in zip(costs, costs[1:]))


@pytest.mark.parametrize("planner", ["ao-rrt", "ao-est"])
def test_diverging_rollouts_are_infeasible_and_planning_goes_on(blowup, planner):
    res = aomj.plan(blowup, planner, iterations=600, seed=1, nthread=2)
    consistent(res)
    assert res.diverged > 0, res.to_json()
    assert res.diverged <= res.extensions - res.feasible
    assert res.solved, res.to_json()
    tr = res.trajectory
    assert np.isfinite(tr.states).all() and (tr.controls[:, 1] == 0).all()
    rep = aomj.replay(blowup, tr)
    assert rep.reached_goal and rep.out_of_bounds == 0
    assert rep.cost == pytest.approx(res.cost, rel=1e-9)


def test_unstable_steps_are_not_printed_or_logged(blowup, tmp_path, monkeypatch, capfd):
    """MuJoCo's own handler prints every unstable step and appends it to MUJOCO_LOG.TXT in the
    working directory (a 2-s CLI plan on this model: 38k lines on stderr, a 4.5 MB file);
    while planning they are collected instead, and MuJoCo's handler is back afterwards."""
    monkeypatch.chdir(tmp_path)
    before = mujoco.get_mju_user_warning()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # and no MujocoWarning: instability is not reported
        res = aomj.plan(blowup, "ao-rrt", iterations=300, seed=1, nthread=2)
    assert res.diverged > 0
    out, err = capfd.readouterr()
    assert "WARNING" not in out + err
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
    assert mujoco.get_mju_user_warning() is before


def test_every_control_diverges_no_exception(tmp_path):
    """Only the blowing-up controls: nothing is ever added, the run ends as unsolved."""
    (tmp_path / "blowup.xml").write_text(BLOWUP_XML)
    (tmp_path / "blowup.toml").write_text(
        BLOWUP_TOML.replace("[[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]]", "[[0.0, 1.0], [0.0, -1.0]]"))
    p = aomj.load_problem(tmp_path / "blowup.toml")
    for planner in ("ao-rrt", "ao-est"):
        res = aomj.plan(p, planner, iterations=40, seed=0, nthread=1)
        consistent(res)
        assert not res.solved and res.nodes == 1
        assert res.diverged == res.extensions > 0


@pytest.mark.parametrize("planner", ["ao-rrt", "ao-est"])
def test_no_solution_within_budget(tmp_path, planner):
    p = aomj.load_problem(walled_kink(tmp_path))
    res = aomj.plan(p, planner, iterations=300, seed=0, nthread=1)
    consistent(res)
    assert not res.solved and res.stop_reason == "iterations" and res.iterations >= 300
    assert res.collided > 0 and res.nodes > 1


def test_time_budget_is_kept(tmp_path):
    p = aomj.load_problem(walled_kink(tmp_path))
    res = aomj.plan(p, "ao-rrt", time_limit=0.5, seed=0, nthread=1)
    consistent(res)
    assert res.stop_reason == "time" and 0.5 <= res.wall_time < 1.5


def test_stop_ends_planning_with_the_best_so_far():
    asked = [0]

    def stop() -> bool:
        asked[0] += 1
        return asked[0] > 500

    res = aomj.plan("kink", "ao-est", iterations=100_000, seed=3, nthread=1, stop=stop)
    assert res.stop_reason == "interrupted" and asked[0] == 501  # asked once per loop, ended at once
    consistent(res)
    assert res.solved
    rep = aomj.replay(aomj.load_problem("kink"), res.trajectory)
    assert rep.reached_goal and rep.obstacle_contacts == 0 and rep.cost == pytest.approx(res.cost, rel=1e-9)


def test_stop_from_another_thread_is_the_whole_budget():
    """``stop`` alone is a budget: a plan in a worker thread runs until the caller sets an event."""
    import threading

    done = threading.Event()
    out: list[aomj.PlanResult] = []
    worker = threading.Thread(target=lambda: out.append(aomj.plan("kink", "sst", seed=0, nthread=1, stop=done.is_set)))
    worker.start()
    time.sleep(0.3)
    assert worker.is_alive()
    done.set()
    worker.join(timeout=20)
    assert not worker.is_alive() and out[0].stop_reason == "interrupted" and out[0].iterations > 0
    consistent(out[0])


class _Interrupt:
    """A listener that raises KeyboardInterrupt (as Ctrl-C would) at the n-th event."""

    def __init__(self, n: int):
        self.n = n
        self.seen = 0
        self.bests: list[float] = []

    def __call__(self, ev) -> None:
        if isinstance(ev, NewBest):
            self.bests.append(ev.cost)
        self.seen += 1
        if self.seen == self.n:
            raise KeyboardInterrupt


@pytest.mark.parametrize("n", [1, 2, 3, 5, 8, 13, 40, 120])
def test_interrupt_at_any_event_returns_a_consistent_result(n):
    lst = _Interrupt(n)
    res = aomj.plan("kink", "ao-rrt", iterations=20000, seed=2, nthread=1, listeners=[lst])
    assert res.stop_reason == "interrupted" and lst.seen == n
    consistent(res)
    assert [c for _, _, c in res.history] == lst.bests
    if res.solved:
        rep = aomj.replay(aomj.load_problem("kink"), res.trajectory)
        assert rep.reached_goal and rep.obstacle_contacts == 0
        assert rep.cost == pytest.approx(res.cost, rel=1e-9)


def test_on_improve_and_progress_agree_with_history():
    calls: list[tuple[float, int, float]] = []
    progress: list[Progress] = []
    res = aomj.plan("kink", "ao-rrt", iterations=800, seed=5, nthread=1, on_improve=lambda *a: calls.append(a),
                    listeners=[lambda ev: progress.append(ev) if isinstance(ev, Progress) else None])
    consistent(res)
    assert res.solved and calls == res.history
    assert all(p.best >= res.cost for p in progress)


@pytest.mark.parametrize("planner", ["ao-est", "sst"])
def test_progress_reports_the_time_inside_mujoco(planner):
    """Progress carries the seconds spent in MuJoCo's rollouts so far: growing, part of the
    elapsed time, and never more than the result's total (the scale study splits Python from
    physics with it)."""
    progress: list[Progress] = []
    res = aomj.plan("kink", planner, time_limit=0.7, seed=1, nthread=1,
                    listeners=[lambda ev: progress.append(ev) if isinstance(ev, Progress) else None])
    assert len(progress) >= 2
    phys = [p.physics_time for p in progress]
    assert phys == sorted(phys) and phys[0] > 0
    assert all(p.physics_time < p.time for p in progress)
    assert phys[-1] <= res.physics_time


@pytest.mark.parametrize("planner", ["ao-rrt", "sst"])
def test_a_failing_listener_stops_planning_and_keeps_the_result(planner):
    """A listener that raises ends the run at once; the error says which listener and why,
    chains the original exception, and carries the result so far (the best path included)."""
    seen = []

    def fragile(ev):
        seen.append(ev)
        if isinstance(ev, aomj.events.NewBest):
            raise OSError("disk full")

    with pytest.raises(aomj.ListenerError, match="fragile raised OSError: disk full") as info:
        aomj.plan("kink", planner=planner, iterations=20000, seed=0, nthread=1, listeners=[fragile])
    r = info.value.result
    assert isinstance(r, aomj.PlanResult) and isinstance(info.value.__cause__, OSError)
    assert r.stop_reason == "listener failed" and r.iterations < 20000
    assert r.solved and r.trajectory is not None and r.history[-1][2] == r.cost
    best = [ev for ev in seen if isinstance(ev, aomj.events.NewBest)]
    assert len(best) == 1 and best[0].cost == r.cost


def test_a_failing_on_improve_is_a_listener_error():
    def boom(t, it, cost):
        raise ValueError("bad")

    with pytest.raises(aomj.ListenerError, match="boom raised ValueError: bad") as info:
        aomj.plan("kink", planner="ao-est", iterations=5000, seed=0, nthread=1, on_improve=boom)
    assert info.value.result.stop_reason == "listener failed" and info.value.result.solved


def _blas_threads() -> dict[str, int]:
    from threadpoolctl import threadpool_info

    return {i["filepath"]: i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"}


def test_planning_runs_blas_on_one_thread_and_restores_it():
    from threadpoolctl import threadpool_limits

    seen: list[dict[str, int]] = []

    def listener(ev):
        if not seen:
            seen.append(_blas_threads())

    with threadpool_limits(limits=2, user_api="blas"):
        before = _blas_threads()
        assert before and set(before.values()) == {2}  # numpy's wheels bundle OpenBLAS
        aomj.plan("kink", "ao-rrt", iterations=50, seed=0, nthread=1, listeners=[listener])
        # every BLAS library runs on one thread, scipy's too (it loads when plan looks up the planner)
        assert seen[0].keys() >= before.keys() and set(seen[0].values()) == {1}
        after = _blas_threads()
        assert {f: after[f] for f in before} == before
        seen.clear()
        aomj.plan("kink", "ao-rrt", iterations=50, seed=0, nthread=1, listeners=[listener], blas_threads=None)
        assert {f: seen[0][f] for f in before} == before


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "1"])
def test_bad_blas_threads_is_a_clear_error(bad):
    with pytest.raises(aomj.PlannerError, match="blas_threads must be a positive integer or None"):
        aomj.plan("kink", "ao-rrt", iterations=5, seed=0, blas_threads=bad)


@pytest.mark.parametrize("planner, settings", [("ao-est", {"candidates": 100_000}),
                                               ("ao-rrt", {"control_samples": 100_000}),
                                               ("sst", {"batch": 100_000})])
def test_a_huge_batch_keeps_a_short_time_budget(planner, settings):
    """A 0.2-s budget with a batch that takes seconds to roll out: the search context rolls it
    out in chunks and stops at the deadline, so the run ends within half a second of the budget
    with a consistent result that counts only what was rolled out."""
    p = aomj.load_problem("kink")
    t = time.perf_counter()
    res = aomj.plan(p, planner, time_limit=0.2, seed=0, nthread=1, settings=settings)
    wall = time.perf_counter() - t
    assert res.stop_reason == "time" and 0.2 <= res.wall_time and wall < 0.2 + 0.5, (wall, res.to_json())
    assert 0 < res.extensions < 100_000 and res.iterations < 100_000
    consistent(res)
