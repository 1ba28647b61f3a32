"""``aomj.plan(..., workers=N)``: searches in worker processes that share their best cost
(:mod:`aomj.parallel`): the path replays, seeds reproduce, the shared bound prunes, stops keep
the best path, and bad input gets one clear error.
"""

from __future__ import annotations

import math
import signal
import time

import numpy as np
import pytest

import aomj
from aomj.events import Progress
from aomj.parallel import _Exchange, child_generators, plan_parallel
from aomj.planners.anytime import AnytimeSearch, Budget, SharedPath
from aomj.planners.registry import get_planner
from aomj.settings import make_settings


@pytest.fixture(scope="module")
def kink() -> aomj.Problem:
    return aomj.load_problem("kink")


def test_two_workers_plan_a_path_that_replays(kink):
    seen: list[Progress] = []
    res = aomj.plan(kink, "ao-rrt", iterations=400, seed=3, workers=2, listeners=[seen.append])
    assert res.solved and len(res.workers) == 2
    assert [w["worker"] for w in res.workers] == [0, 1]
    assert all(w["iterations"] == 400 for w in res.workers) and res.iterations == 800
    assert res.cost == min(w["cost"] for w in res.workers if w["solved"])
    assert res.nodes == sum(w["nodes"] for w in res.workers)
    assert all(0 < w["physics_time"] < w["wall_time"] <= res.wall_time for w in res.workers)
    costs = [c for _, _, c in res.history]
    assert costs == sorted(costs, reverse=True) and costs[-1] == res.cost
    assert res.time_to_first == res.history[0][0] <= res.wall_time
    rep = aomj.replay(kink, res.trajectory)
    assert rep.reached_goal and rep.obstacle_contacts == 0 and rep.out_of_bounds == 0
    assert rep.cost == pytest.approx(res.cost, rel=1e-9)
    assert res.trajectory.meta["workers"] == 2 and res.trajectory.meta["worker"] in (0, 1)
    assert res.to_json()["workers"] == res.workers
    assert all(isinstance(e, Progress) for e in seen)


def _fingerprint(res: aomj.PlanResult) -> tuple:
    t = res.trajectory
    return (res.cost, [(w["cost"], w["nodes"], w["pruned"], w["iterations"]) for w in res.workers],
            t.controls.tobytes() if t is not None else None, t.steps.tobytes() if t is not None else None)


def test_same_seed_same_workers_same_trees(kink, monkeypatch):
    """An iteration budget shares the costs in lockstep: each worker's tree, and so the result,
    depends on the seed alone, not on how the processes were scheduled (here one worker or the
    other is slowed down)."""
    exchange = _Exchange.exchange
    runs = []
    for slow in (0, 1):
        def slowed(self, step, search, slow=slow):
            if self.i == slow:
                time.sleep(0.01)
            return exchange(self, step, search)

        monkeypatch.setattr(_Exchange, "exchange", slowed)  # the forked workers inherit it
        runs.append(aomj.plan(kink, "ao-rrt", iterations=400, seed=5, workers=2))
    monkeypatch.setattr(_Exchange, "exchange", exchange)
    assert all(w["solved"] and w["pruned"] > 0 for r in runs for w in r.workers)
    assert _fingerprint(runs[0]) == _fingerprint(runs[1])
    other = aomj.plan(kink, "ao-rrt", iterations=400, seed=6, workers=2)
    assert _fingerprint(other) != _fingerprint(runs[0])
    assert child_generators(2, 5, None)[1].random() == \
        np.random.default_rng(np.random.SeedSequence(5).spawn(2)[1]).random()


def test_workers_sharing_nothing_are_the_plain_plans_of_their_seeds(kink):
    """share="none" (the measurements' baseline): worker i grows exactly the tree of one search
    drawing from child generator i; sharing costs changes the tree of the worker behind."""
    alone = plan_parallel(kink, "ao-rrt", 2, time_limit=None, iterations=400, seed=5, rng=None, settings=None,
                          on_improve=None, listeners=[], nthread=1, blas_threads=1, stop=None, share="none")
    shared = aomj.plan(kink, "ao-rrt", iterations=400, seed=5, workers=2)
    for i, gen in enumerate(child_generators(2, 5, None)):
        one = aomj.plan(kink, "ao-rrt", iterations=400, rng=gen, nthread=1)
        w = alone.workers[i]
        assert (w["cost"], w["nodes"], w["pruned"]) == (one.cost, one.nodes, one.pruned)
    assert _fingerprint(alone) != _fingerprint(shared)
    with pytest.raises(aomj.PlannerError, match="share must be one of costs, paths, none, got 'all'"):
        plan_parallel(kink, "ao-rrt", 2, time_limit=None, iterations=10, seed=5, rng=None, settings=None,
                      on_improve=None, listeners=[], nthread=1, blas_threads=1, stop=None, share="all")


def test_one_worker_is_the_plain_plan(kink):
    a = aomj.plan(kink, "ao-rrt", iterations=150, seed=2, nthread=1)
    b = aomj.plan(kink, "ao-rrt", iterations=150, seed=2, nthread=1, workers=1)
    assert (a.cost, a.nodes, a.pruned, a.extensions) == (b.cost, b.nodes, b.pruned, b.extensions)
    assert b.workers == [] and "workers" not in b.to_json()


class _Told:
    """A SharedBest that tells the search another one reached ``cost`` from iteration ``after`` on."""

    def __init__(self, cost: float, after: int):
        self.cost, self.after = cost, after

    def exchange(self, step: int, search: AnytimeSearch) -> tuple[float, SharedPath | None]:
        return (self.cost if search.it >= self.after else math.inf), None


def _search(problem: aomj.Problem, planner: str, seed: int) -> AnytimeSearch:
    info = get_planner(planner)
    runner = info.factory(problem, make_settings(info.settings, {}, None), np.random.default_rng(seed), 1)
    assert isinstance(runner, AnytimeSearch)
    return runner


@pytest.mark.parametrize("planner", ["ao-rrt", "ao-est"])
def test_an_external_bound_prunes_and_bounds_the_search(kink, planner):
    """Told of another worker's cost, a search prunes every node whose c + h exceeds the bound
    it implies, and grows none above it afterwards."""
    free = _search(kink, planner, 1)
    alone = free.run(Budget(iterations=300), seed=1)
    told_cost = 1.3
    s = _search(kink, planner, 1)
    res = s.run(Budget(iterations=300), seed=1, shared=_Told(told_cost, after=100))
    bound = told_cost - s.step_below  # type: ignore[attr-defined]
    f = s.ctx.f(np.arange(s.ctx.tree.n))
    assert s.current_bound() <= bound
    assert np.all(f <= bound + 1e-9), f.max()
    assert res.pruned > 0
    assert alone.nodes > 0 and np.max(free.ctx.f(np.arange(free.ctx.tree.n))) > bound


def test_the_search_holding_the_best_path_keeps_its_bound(kink):
    s = _search(kink, "ao-rrt", 4)
    res = s.run(Budget(iterations=300), seed=4)
    assert res.solved
    bound, n = s.current_bound(), s.ctx.tree.n
    assert s.external_bound(res.cost + 0.5) is None
    assert s.current_bound() == bound and s.ctx.tree.n == n


class _Handed:
    """A SharedBest that hands the search another search's best path from iteration ``after`` on."""

    def __init__(self, path: SharedPath, after: int):
        self.path, self.after = path, after

    def exchange(self, step: int, search: AnytimeSearch) -> tuple[float, SharedPath | None]:
        return (self.path.cost, self.path) if search.it >= self.after else (math.inf, None)


@pytest.mark.parametrize("planner", ["ao-rrt"])
def test_an_adopted_path_becomes_the_best_and_the_search_improves_on_it(kink, planner):
    a = _search(kink, planner, 1)
    ra = a.run(Budget(iterations=600), seed=1)
    assert ra.solved
    t = a.ctx.tree
    rows = np.searchsorted(t.uid[: t.n], a.best_uids)[1:]
    path = SharedPath(ra.cost, t.state[rows], t.x[rows], t.cost[rows], t.control[rows], t.steps[rows], t.sites[rows])
    b = _search(kink, planner, 2)
    rb = b.run(Budget(iterations=300), seed=2, shared=_Handed(path, after=50))
    assert rb.cost <= ra.cost and any(c == ra.cost for _, _, c in rb.history)
    assert b.current_bound() < ra.cost
    f = b.ctx.f(np.arange(b.ctx.tree.n))
    assert np.all(f[~np.isin(b.ctx.tree.uid[: b.ctx.tree.n], b.best_uids)] <= b.current_bound() + 1e-9)
    rep = aomj.replay(kink, rb.trajectory)
    assert rep.reached_goal and rep.obstacle_contacts == 0
    assert rep.cost == pytest.approx(rb.cost, rel=1e-9)


def test_workers_sharing_paths_plan_a_path_that_replays(kink):
    res = plan_parallel(kink, "ao-rrt", 2, time_limit=None, iterations=400, seed=5, rng=None, settings=None,
                        on_improve=None, listeners=[], nthread=1, blas_threads=1, stop=None, share="paths")
    costs_only = plan_parallel(kink, "ao-rrt", 2, time_limit=None, iterations=400, seed=5, rng=None, settings=None,
                               on_improve=None, listeners=[], nthread=1, blas_threads=1, stop=None)
    assert res.solved and all(w["solved"] for w in res.workers)
    assert _fingerprint(res) != _fingerprint(costs_only)  # the worker behind took the other's path
    rep = aomj.replay(kink, res.trajectory)
    assert rep.reached_goal and rep.obstacle_contacts == 0
    assert rep.cost == pytest.approx(res.cost, rel=1e-9)


def test_stop_returns_the_best_path_so_far(kink):
    found: list[float] = []
    t0 = time.monotonic()
    res = aomj.plan(kink, "ao-rrt", time_limit=60, seed=0, workers=2,
                    on_improve=lambda t, it, c: found.append(c), stop=lambda: bool(found))
    assert time.monotonic() - t0 < 30
    assert res.stop_reason == "interrupted" and res.solved and len(res.workers) == 2
    assert res.cost <= found[0]
    rep = aomj.replay(kink, res.trajectory)
    assert rep.reached_goal and rep.obstacle_contacts == 0
    assert rep.cost == pytest.approx(res.cost, rel=1e-9)


def test_a_worker_that_raises_is_one_clear_error(kink, monkeypatch):
    from aomj.planners.rrt import RRT

    def boom(self, bound):
        raise RuntimeError("boom in the feasible planner")

    monkeypatch.setattr(RRT, "iterate", boom)  # the forked workers inherit it
    t0 = time.monotonic()
    # both workers raise; whichever is heard first is the one named
    with pytest.raises(aomj.PlannerError, match=r"worker [01] of 2 \(ao-rrt on kink\) failed: RuntimeError: boom"):
        aomj.plan(kink, "ao-rrt", time_limit=60, seed=0, workers=2)
    assert time.monotonic() - t0 < 30


@pytest.mark.parametrize("bad", [0, -2, 1.5, True, "2", None])
def test_bad_workers_is_one_clear_error(kink, bad):
    with pytest.raises(aomj.PlannerError, match="workers must be a positive integer"):
        aomj.plan(kink, "ao-rrt", iterations=10, workers=bad)


def test_a_recorder_needs_one_worker(kink):
    with pytest.raises(aomj.PlannerError, match="recorder .* needs workers=1"):
        aomj.plan(kink, "ao-rrt", iterations=10, workers=2, recorder=lambda ev: None)


def test_cli_workers(tmp_path, capsys):
    from aomj.cli import main

    assert main(["plan", "kink", "--iterations", "10", "--workers", "0"]) == 2
    assert "--workers must be a positive integer" in capsys.readouterr().err
    assert main(["plan", "kink", "--iterations", "10", "--workers", "2", "--rrd", str(tmp_path / "r.rrd")]) == 2
    assert "need --workers 1" in capsys.readouterr().err
    out = tmp_path / "k.json"
    assert main(["plan", "kink", "--iterations", "300", "--workers", "2", "--out", str(out)]) == 0
    traj = aomj.Trajectory.load(out)
    assert aomj.replay(traj.resolve_problem(), traj).reached_goal


def test_ctrl_c_writes_the_best_path_of_the_workers(tmp_path):
    from test_cli import plan_then_signal

    rc, out, err = plan_then_signal(tmp_path, signal.SIGINT, ["--out", "T.json", "--workers", "2"])
    assert rc == 130 and "interrupted" in err and "Traceback" not in err, (out, err)
    traj = aomj.Trajectory.load(tmp_path / "T.json")
    rep = aomj.replay(traj.resolve_problem(), traj)
    assert rep.reached_goal and rep.obstacle_contacts == 0
    assert rep.cost == pytest.approx(traj.cost, rel=1e-9)
