"""Same seed, same run: bit-identical trees, trajectories and improvement histories, with
multithreaded rollouts; different seeds give different trees.

Iteration budgets only (a time budget stops at a wall-clock-dependent iteration); so that the
planners' tuning does not make the budgets stale, a run also stops (as Ctrl-C would) a fixed
number of iterations after its first solution, which is as deterministic as the run itself.
The tree is compared through the ExtensionsAdded/NodesPruned events: every node's uid, parent,
state and cost, in order.
"""

from __future__ import annotations


import numpy as np
import pytest

import aomj
from aomj.events import ExtensionsAdded, NewBest, NodesPruned, TreeDigest
from aomj.space import uniform

# (problem, planner, iteration budget, seed): seeds that find a first solution early
CASES = [
    ("kink", "ao-rrt", 600, 0),
    ("kink", "ao-est", 6000, 2),
    ("pendulum", "ao-rrt", 6000, 2),
    ("pendulum", "ao-est", 6000, 2),
]
AFTER_FIRST = 150  # iterations planned on after the first solution

_PROBLEMS: dict[str, aomj.Problem] = {}


def problem(name: str) -> aomj.Problem:
    if name not in _PROBLEMS:
        _PROBLEMS[name] = aomj.load_problem(name)
    return _PROBLEMS[name]


class CountingDigest(TreeDigest):
    """The tree's digest, its counts, and its new bests; with ``stop_after_first``, a Ctrl-C
    that many iterations after the first path."""

    def __init__(self, stop_after_first: int | None = None):
        super().__init__()
        self.stop_after_first = stop_after_first
        self.added = 0
        self.pruned = 0
        self.bests: list[tuple[int, float]] = []

    def __call__(self, ev) -> None:
        super().__call__(ev)
        if isinstance(ev, ExtensionsAdded):
            self.added += len(ev.uids)
            if self.stop_after_first is not None and self.bests \
                    and ev.iteration >= self.bests[0][0] + self.stop_after_first:
                raise KeyboardInterrupt
        elif isinstance(ev, NodesPruned):
            self.pruned += len(ev.uids)
        elif isinstance(ev, NewBest):
            self.bests.append((ev.iteration, ev.cost))


def run(name: str, planner: str, iterations: int, seed: int, nthread: int = 2,
        stop_after_first: int | None = None):
    d = CountingDigest(stop_after_first)
    res = aomj.plan(problem(name), planner, iterations=iterations, seed=seed, nthread=nthread, listeners=[d])
    return res, d


def assert_same(a: aomj.PlanResult, b: aomj.PlanResult, same_meta: bool = True) -> None:
    assert a.solved == b.solved
    assert a.cost == b.cost or (np.isinf(a.cost) and np.isinf(b.cost))
    assert [(i, c) for _, i, c in a.history] == [(i, c) for _, i, c in b.history]
    for k in ("iterations", "nodes", "pruned", "rollout_steps", "extensions", "feasible", "collided",
              "out_of_bounds", "diverged", "stop_reason"):
        assert getattr(a, k) == getattr(b, k), k
    if a.solved:
        ta, tb = a.trajectory, b.trajectory
        for k in ("controls", "steps", "states", "costs", "start_state"):
            np.testing.assert_array_equal(getattr(ta, k), getattr(tb, k), err_msg=k)
            assert getattr(ta, k).tobytes() == getattr(tb, k).tobytes(), k
        ja, jb = ta.to_json(), tb.to_json()
        if not same_meta:
            del ja["meta"], jb["meta"]
        assert ta.cost == tb.cost and ja == jb


@pytest.mark.parametrize("name, planner, iterations, seed", CASES)
def test_same_seed_same_run(name, planner, iterations, seed):
    a, da = run(name, planner, iterations, seed, stop_after_first=AFTER_FIRST)
    b, db = run(name, planner, iterations, seed, stop_after_first=AFTER_FIRST)
    assert a.solved, (name, planner, a.to_json())
    assert da.added > 0
    assert_same(a, b)
    assert da.hexdigest() == db.hexdigest()
    assert da.bests == db.bests == [(i, c) for _, i, c in a.history]


def test_thread_count_does_not_change_the_run():
    a, da = run("kink", "ao-rrt", 600, 0, nthread=1)
    b, db = run("kink", "ao-rrt", 600, 0, nthread=2)
    assert_same(a, b)
    assert da.hexdigest() == db.hexdigest()


def test_explicit_rng_equals_seed():
    a = aomj.plan(problem("kink"), "ao-rrt", iterations=300, seed=7, nthread=2)
    b = aomj.plan(problem("kink"), "ao-rrt", iterations=300, rng=np.random.default_rng(7), nthread=2)
    assert_same(a, b, same_meta=False)
    assert a.trajectory.meta["seed"] == 7


@pytest.mark.parametrize("name, planner", [("kink", "ao-rrt"), ("kink", "ao-est"), ("pendulum", "ao-rrt"),
                                           ("pendulum", "ao-est")])
def test_different_seeds_different_trees(name, planner):
    digests = {run(name, planner, 200, seed)[1].hexdigest() for seed in (0, 1, 2)}
    assert len(digests) == 3


@pytest.mark.parametrize("name, planner, iterations, seed", [("kink", "ao-est", 800, 2), ("kink", "ao-rrt", 1200, 0)])
def test_a_time_budget_rolls_out_in_chunks_and_grows_the_same_tree(name, planner, iterations, seed, monkeypatch):
    """With a time budget every batch is rolled out in chunks (here many small ones), checking
    the deadline between them; a rollout does not depend on the rest of its batch, so while the
    deadline is not reached the tree is bit for bit the one grown without a time budget."""
    from aomj.planners import base
    from aomj.propagate import Propagator

    calls = [0]
    propagate = Propagator.propagate

    def count(self, *args, **kw):
        calls[0] += 1
        return propagate(self, *args, **kw)

    monkeypatch.setattr(Propagator, "propagate", count)
    a, da = run(name, planner, iterations, seed, nthread=1)
    batches, calls[0] = calls[0], 0
    monkeypatch.setattr(base, "CHUNK_SECONDS", 1e-5)
    monkeypatch.setattr(base, "FIRST_CHUNK_STEPS", 64)
    d = CountingDigest()
    b = aomj.plan(problem(name), planner, iterations=iterations, time_limit=1000.0, seed=seed, nthread=1,
                  listeners=[d])
    assert b.stop_reason == "iterations" and calls[0] > 2 * batches  # chunked: more calls than batches
    assert d.hexdigest() == da.hexdigest() and da.added > 0 and len(a.history) > 1 and a.pruned > 0
    assert b.cost == a.cost and [(i, c) for _, i, c in a.history] == [(i, c) for _, i, c in b.history]
    assert (a.nodes, a.iterations, a.extensions) == (b.nodes, b.iterations, b.extensions)


@pytest.mark.parametrize("size", [(64, 4), (7, 3), (1, 1), (0, 2)])
def test_fast_uniform_draws_numpys_numbers(size):
    """aomj.space.uniform replaces Generator.uniform with array bounds in every sampler, so a
    seed must keep giving the trees it gave: the same numbers, bit for bit, and the same state."""
    lo = np.array([-1.0, 0.3, -np.pi, 5.0])[: size[1]]
    hi = np.array([1.0, 0.7, np.pi, 1e3])[: size[1]]
    a, b = np.random.default_rng(3), np.random.default_rng(3)
    assert np.array_equal(uniform(a, lo, hi, size), b.uniform(lo, hi, size=size))
    assert a.random() == b.random()


@pytest.mark.parametrize("name, planner", [("kink", "ao-est"), ("pendulum", "ao-rrt"), ("box", "ao-est")])
def test_rollouts_grouped_by_length_grow_the_same_tree(name, planner, monkeypatch):
    """A batch rolled out in several calls, grouped by duration (aomj.propagate.length_groups),
    grows bit for bit the tree that one call per batch grows, in fewer MuJoCo steps."""
    from aomj.propagate import Propagator

    grouped, dg = run(name, planner, 400, 1, nthread=1)
    monkeypatch.setattr(Propagator, "max_calls", 1)
    whole, dw = run(name, planner, 400, 1, nthread=1)
    assert dg.added > 0 and dg.hexdigest() == dw.hexdigest()
    assert grouped.cost == whole.cost or (np.isinf(grouped.cost) and np.isinf(whole.cost))
    assert grouped.rollout_steps < whole.rollout_steps


@pytest.mark.parametrize("shape", [(64, 51, 2), (7, 1), (5, 0), (0, 3), (4, 5, 8), (6, 9)])
def test_all_last_is_numpys_all_over_the_last_axis(shape):
    """aomj.space.all_last replaces np.all(axis=-1) in the bounds and box-goal checks of every
    rollout, so it must give numpy's answer for every shape (an empty axis: all True)."""
    from aomj.space import all_last

    a = np.random.default_rng(1).random(shape) < 0.8
    assert all_last(a).dtype == bool and np.array_equal(all_last(a), np.all(a, axis=-1))
    assert all_last(a).shape == np.all(a, axis=-1).shape
