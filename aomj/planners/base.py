"""The feasible-planner interface and the search context it grows a tree in.

A *feasible* kinodynamic planner (RRT, EST, your own) grows a tree in state-cost space toward
the goal set G_cbar = {(x, c): x in G, c <= cbar - Phi(x)}, using only forward rollouts. The
AO-x meta-planner (:mod:`aomj.planners.ao`) owns the tree, the cost bound cbar and pruning;
a feasible planner implements one method, :meth:`FeasiblePlanner.iterate`, and may keep
acceleration structures that it rebuilds in :meth:`FeasiblePlanner.tree_changed`.

Writing your own::

    from dataclasses import dataclass
    import numpy as np
    from aomj.planners import FeasiblePlanner, register_feasible

    @dataclass
    class RandomTreeSettings:
        candidates: int = 4

    class RandomTree(FeasiblePlanner):
        '''Extend a uniformly random node with random controls; keep the first feasible one.'''
        Settings = RandomTreeSettings

        def iterate(self, bound):
            ctx = self.ctx
            src = ctx.rng.integers(len(ctx.tree), size=self.settings.candidates)
            cand = ctx.extend(src, bound)
            return ctx.insert(cand, np.flatnonzero(cand.ok)[:1])

    register_feasible("ao-random", RandomTree, "AO-x over a random tree")
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from aomj.events import Event, ExtensionsAdded
from aomj.problem import Problem
from aomj.propagate import Extensions, Propagator
from aomj.tree import Tree


@dataclass
class Counters:
    """What a run did, for the result and for benchmarks."""

    iterations: int = 0
    extensions: int = 0
    feasible: int = 0
    collided: int = 0
    out_of_bounds: int = 0
    diverged: int = 0
    truncated: int = 0
    over_bound: int = 0
    pruned: int = 0
    rollout_steps: int = 0
    physics_time: float = 0.0


@dataclass
class Candidates:
    """A batch of rolled-out candidate extensions: parent rows, controls, outcomes, which are
    useful (feasible, and c + h(x) < bound), and their c + h(x) where the bound test computed it
    (None before a first path bounds the cost)."""

    parents: np.ndarray
    controls: np.ndarray
    ext: Extensions
    ok: np.ndarray
    f: np.ndarray | None = None


@dataclass
class SearchContext:
    """Everything a feasible planner works with.

    Attributes:
        problem, propagator: the problem and its batched MuJoCo propagation.
        tree: the shared state-cost tree (rows; see :class:`aomj.tree.Tree`).
        rng: the run's random generator (the only source of randomness).
        counters: run counters.
        emit: event sink (None when nobody listens, so planners build no events).
        record_paths: whether extension events carry the rolled-out intermediate states.
        iteration, t0: current iteration and the run's start time (perf_counter).
    """

    problem: Problem
    propagator: Propagator
    tree: Tree
    rng: np.random.Generator
    counters: Counters = field(default_factory=Counters)
    emit: Callable[[Event], None] | None = None
    record_paths: bool = False
    iteration: int = 0
    t0: float = 0.0

    def heuristic(self, x: np.ndarray, sites: np.ndarray) -> np.ndarray:
        return self.problem.cost.h(x, sites)

    def f(self, rows: np.ndarray) -> np.ndarray:
        """c + h(x) of tree rows (an index array of any shape, and the result has its shape):
        a lower bound on the cost of every path through them."""
        t = self.tree
        flat = np.ravel(rows)
        return (t.cost[flat] + self.heuristic(t.x[flat], t.sites[flat])).reshape(np.shape(rows))

    def goal_distance(self, x: np.ndarray, sites: np.ndarray) -> np.ndarray:
        """Euclidean distance to the goal region over all goal coordinates (goal biasing)."""
        g = self.problem.goal
        v = sites if g.kind == "site" else x
        return g.distance(v, np.arange(3 if g.kind == "site" else len(g.columns)))

    def extend(self, parents: np.ndarray, bound: float, controls: np.ndarray | None = None,
               steps: np.ndarray | None = None, truncate: bool = False) -> Candidates:
        """Roll out one extension from each parent row (random controls/durations unless given).

        Returns the extensions and the mask of useful ones: feasible and with
        c + h(x) < bound (anything else can never lead to a path cheaper than the bound).
        """
        t = self.tree
        cs = self.problem.controls
        n = len(parents)
        if controls is None:
            controls = cs.sample(self.rng, n)
        if steps is None:
            steps = cs.sample_steps(self.rng, n)
        t_start = time.perf_counter()
        ext = self.propagator.propagate(t.state[parents], t.cost[parents], controls, steps,
                                        record=self.record_paths, stop_at_goal=True, cost_bound=bound,
                                        truncate=truncate, stop_over_bound=True)
        c = self.counters
        c.physics_time += time.perf_counter() - t_start
        c.rollout_steps += ext.rollout_steps
        c.extensions += n
        c.collided += int(ext.collided.sum())
        c.out_of_bounds += int(ext.out_of_bounds.sum())
        c.diverged += int(ext.diverged.sum())
        c.truncated += int(ext.truncated.sum())
        ok = ext.feasible.copy()
        c.feasible += int(ok.sum())
        c.over_bound += int(ext.over_bound.sum())
        f = None
        if np.isfinite(bound) and ok.any():
            f = ext.cost + self.heuristic(ext.x, ext.sites)
            under = f < bound
            c.over_bound += int((ok & ~under).sum())
            ok &= under
        return Candidates(np.asarray(parents), controls, ext, ok, f)

    def split(self, rows: np.ndarray, steps: np.ndarray, bound: float) -> tuple[np.ndarray, np.ndarray]:
        """New nodes inside the edges into ``rows``: edge i's own control rolled out again from
        its parent for ``steps[i]`` steps (fewer than the edge's), so each is a state that edge
        passed through, with its cost. Those with c + h(x) < ``bound`` (the test :meth:`extend`
        applies; a node kept on the best path can lie above the bound) are appended as children
        of the edges' parents. Returns the indices into ``rows`` that got one, and their rows."""
        t = self.tree
        rows = np.asarray(rows, dtype=np.int64)
        steps = np.asarray(steps, dtype=np.int64)
        none = np.empty(0, dtype=np.int64)
        if len(rows) == 0:
            return none, none
        if (steps < 1).any() or (steps >= t.steps[rows]).any() or (t.parent[rows] < 0).any():
            raise ValueError("split: each step count must lie inside a non-root node's edge")
        parents = t.parent[rows]
        controls = t.control[rows].copy()
        before = self.propagator.rollout_steps
        t_start = time.perf_counter()
        state, x, cost, sites = self.propagator.prefix(t.state[parents], t.cost[parents], controls, steps)
        self.counters.physics_time += time.perf_counter() - t_start
        self.counters.rollout_steps += self.propagator.rollout_steps - before
        keep = np.flatnonzero(cost + self.heuristic(x, sites) < bound)
        if not len(keep):
            return none, none
        parents = parents[keep]
        new = t.add(parents, state[keep], x[keep], cost[keep], controls[keep], steps[keep], sites[keep])
        if self.emit is not None:
            self._announce(new, parents)
        return keep, new

    def insert(self, cand: Candidates, which: np.ndarray) -> np.ndarray:
        """Add candidates ``which`` (indices into the batch) as children of their parents."""
        if len(which) == 0:
            return np.empty(0, dtype=np.int64)
        t = self.tree
        ext = cand.ext
        parents = cand.parents[which]
        rows = t.add(parents, ext.state[which], ext.x[which], ext.cost[which],
                     cand.controls[which], ext.steps[which], ext.sites[which])
        if self.emit is not None:
            if ext.path is not None and ext.path_cost is not None:
                self._announce(rows, parents, ext.path[which], ext.path_cost[which], ext.steps[which])
            else:
                self._announce(rows, parents)
        return rows

    def _announce(self, rows: np.ndarray, parents: np.ndarray, paths: np.ndarray | None = None,
                  path_cost: np.ndarray | None = None, lengths: np.ndarray | None = None) -> None:
        """Tell the listeners about new tree rows: each edge's rolled-out path where it was
        recorded, else the segment from its parent."""
        assert self.emit is not None
        t = self.tree
        if paths is None or path_cost is None or lengths is None:
            paths = np.stack([t.x[parents], t.x[rows]], axis=1)
            path_cost = np.stack([t.cost[parents], t.cost[rows]], axis=1)
            lengths = np.ones(len(rows), dtype=np.int64)
        self.emit(ExtensionsAdded(self.iteration, time.perf_counter() - self.t0, t.uid[rows].copy(),
                                  t.uid[parents].copy(), t.x[rows].copy(), t.cost[rows].copy(),
                                  paths, path_cost, lengths))


class FeasiblePlanner(ABC):
    """A feasible kinodynamic planner in state-cost space (one iteration at a time).

    Subclasses set ``Settings`` (a dataclass) and implement :meth:`iterate`.
    """

    Settings: ClassVar[type]
    @property
    def iterations_per_call(self) -> int:
        """How many of the planner's own iterations one :meth:`iterate` call performs at most
        (1 here; a batching planner overrides it)."""
        return 1

    #: set by the meta-planner before a call when fewer iterations remain in the budget; a
    #: batching planner does at most this many iterations in that call
    call_limit: int | None = None

    def __init__(self, ctx: SearchContext, settings: Any):
        self.ctx = ctx
        self.settings = settings
        self.tree_changed()

    @abstractmethod
    def iterate(self, bound: float) -> np.ndarray:
        """Grow the tree by one iteration under cost bound ``bound``; return the new rows."""

    def tree_changed(self) -> None:
        """The tree was pruned/compacted or reset: rebuild any structure over its rows."""

    def nodes_added(self, rows: np.ndarray) -> None:
        """Rows appended to the tree by the meta-planner (not by this planner)."""
