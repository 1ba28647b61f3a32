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

Under a time budget the context rolls a batch out in chunks and stops at the deadline
(:meth:`SearchContext.extend`: the members not rolled out are not ``ok``, and
``Candidates.rolled`` says how many were); a planner whose call ended early may set
:attr:`FeasiblePlanner.iterations_done`.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field, fields, replace
from typing import Any, ClassVar

import numpy as np

from aomj.events import Event, ExtensionsAdded
from aomj.problem import Problem
from aomj.propagate import Extensions, Propagator
from aomj.tree import Tree

#: candidate rollouts one planner call prepares at most: a larger batch (many iterations, or
#: one iteration of many candidates) is split, so that the time budget is checked between parts
MAX_CALL_CANDIDATES = 4096

#: with a deadline, a batch is rolled out in chunks of about this many seconds (judged by the
#: run's own rollouts so far), and one that passes the deadline ends the batch there
CHUNK_SECONDS = 0.05
#: member-steps (members x steps) of the first chunk, before any rollout has been timed
FIRST_CHUNK_STEPS = 4096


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
    propagate_time: float = 0.0  # seconds in the propagator (rollouts and their checks)
    member_steps: int = 0  # members x (steps + 1) asked of the propagator, to time a chunk
    #: per feasibility-bound column (Space.check_columns), the out-of-bounds extensions whose
    #: first bad state is outside it there
    out_of_bounds_by_column: np.ndarray | None = None


@dataclass
class Candidates:
    """A batch of rolled-out candidate extensions: parent rows, controls, outcomes, which are
    useful (feasible, and c + h(x) < bound), and their c + h(x) where the bound test computed it
    (None before a first path bounds the cost). ``rolled``: members ``[0, rolled)`` were rolled
    out; the rest were not (the deadline passed first) and are not ``ok``."""

    parents: np.ndarray
    controls: np.ndarray
    ext: Extensions
    ok: np.ndarray
    f: np.ndarray | None = None
    rolled: int = -1

    def __post_init__(self) -> None:
        if self.rolled < 0:
            self.rolled = len(self.parents)

    def resized(self, size: int) -> Candidates:
        """The first ``size`` members, padded where there are fewer with members that are not
        ``ok`` (copies of the last one)."""
        n = len(self.parents)
        idx = np.arange(size) if n >= size else np.concatenate([np.arange(n), np.full(size - n, n - 1)])
        ext = take_extensions(self.ext, idx)
        ok = self.ok[idx]
        ok[n:] = False
        return Candidates(self.parents[idx], self.controls[idx], ext, ok, None if self.f is None else self.f[idx],
                          min(self.rolled, size))

    @staticmethod
    def concat(parts: list[Candidates]) -> Candidates:
        """One batch from consecutive batches (the rolled members of all but the last must be
        all of them)."""
        if len(parts) == 1:
            return parts[0]
        f = None
        if any(p.f is not None for p in parts):
            f = np.concatenate([p.f if p.f is not None else np.full(len(p.parents), np.inf) for p in parts])
        return Candidates(np.concatenate([p.parents for p in parts]), np.concatenate([p.controls for p in parts]),
                          _concat_extensions([p.ext for p in parts]), np.concatenate([p.ok for p in parts]), f,
                          sum(p.rolled for p in parts))


def take_extensions(ext: Extensions, idx: np.ndarray) -> Extensions:
    """Members ``idx`` of a batch's outcomes (``rollout_steps`` kept: the batch's)."""
    return replace(ext, **{f.name: getattr(ext, f.name)[idx] for f in fields(Extensions)
                           if f.name != "rollout_steps" and getattr(ext, f.name) is not None})


def _concat_extensions(parts: list[Extensions]) -> Extensions:
    """Consecutive batches' outcomes as one (recorded paths padded by their last column)."""
    if len(parts) == 1:
        return parts[0]
    out: dict[str, Any] = {}
    for f in fields(Extensions):
        vals = [getattr(p, f.name) for p in parts]
        if f.name == "rollout_steps":
            out[f.name] = sum(vals)
        elif vals[0] is None:
            out[f.name] = None
        elif f.name in ("path", "path_cost"):
            width = max(v.shape[1] for v in vals)
            out[f.name] = np.concatenate([np.concatenate([v, np.repeat(v[:, -1:], width - v.shape[1], axis=1)],
                                                         axis=1) if v.shape[1] < width else v for v in vals])
        else:
            out[f.name] = np.concatenate(vals)
    return Extensions(**out)


@dataclass
class Prerolled:
    """Outcomes of extensions rolled out already (:meth:`SearchContext.preroll`): start rows,
    controls, durations, their outcomes, and the bound and ``truncate`` they were rolled under."""

    parents: np.ndarray
    controls: np.ndarray
    steps: np.ndarray
    ext: Extensions
    bound: float
    truncate: bool

    def lookup(self, parents: np.ndarray, controls: np.ndarray, steps: np.ndarray, bound: float,
               truncate: bool) -> np.ndarray | None:
        """Per member, the row here rolled out from the same start row with the same control
        and duration under the same bound and ``truncate`` (-1: none); None where none can."""
        if bound != self.bound or truncate != self.truncate or not len(self.parents):
            return None
        def key(p: np.ndarray, u: np.ndarray, k: np.ndarray) -> list[bytes]:
            rows = np.ascontiguousarray(np.column_stack([p.astype(np.float64), k.astype(np.float64), u]))
            return [r.tobytes() for r in rows]
        mine = {b: i for i, b in enumerate(key(self.parents, self.controls, self.steps))}
        return np.array([mine.get(b, -1) for b in key(parents, controls, steps)], dtype=np.int64)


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
        deadline: the perf_counter time the run's time budget ends (None: no time budget).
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
    deadline: float | None = None
    #: outcomes rolled out already as the next :meth:`extend` would roll them (:meth:`preroll`)
    prerolled: Prerolled | None = None

    def out_of_time(self) -> bool:
        """Whether the run's time budget is spent."""
        return self.deadline is not None and time.perf_counter() >= self.deadline

    def heuristic(self, x: np.ndarray, sites: np.ndarray) -> np.ndarray:
        return self.problem.cost.h(x, sites)

    def f(self, rows: np.ndarray) -> np.ndarray:
        """c + h(x) of tree rows (an index array of any shape, and the result has its shape):
        a lower bound on the cost of every path through them."""
        t = self.tree
        flat = np.ravel(rows)
        return (t.cost[flat] + self.heuristic(t.x[flat], t.sites[flat])).reshape(np.shape(rows))

    def goal_distance(self, x: np.ndarray, sites: np.ndarray) -> np.ndarray:
        """The distance to the goal region, 0 inside (goal biasing; :meth:`aomj.goal.Goal.distance_to`)."""
        return self.problem.goal.distance_to(x, sites)

    def _chunk(self, n: int, steps: int) -> int:
        """Members per rollout call for ``n`` members of up to ``steps`` steps: all of them
        without a deadline; with one, about ``CHUNK_SECONDS`` worth at the run's rate so far."""
        if self.deadline is None:
            return n
        per = steps + 1
        c = self.counters
        if c.member_steps == 0 or c.propagate_time <= 0:
            return max(1, min(n, FIRST_CHUNK_STEPS // per))
        rate = c.propagate_time / c.member_steps
        return max(16, min(n, int(CHUNK_SECONDS / (rate * per))))

    def _propagate(self, parents: np.ndarray, controls: np.ndarray, steps: np.ndarray,
                   **kw: Any) -> tuple[Extensions, int]:
        """:meth:`Propagator.propagate` from tree rows, in chunks of members when a deadline is
        set (the same outcome per member: a rollout does not depend on the others in its batch);
        a chunk that ends past the deadline is the last. Returns the outcomes (members not
        rolled out are infeasible, ending at their parent) and how many were rolled out."""
        t = self.tree
        n = len(parents)
        c = self.counters
        size = self._chunk(n, int(steps.max()) if n else 0)
        parts: list[Extensions] = []
        done = 0
        while True:
            sl = slice(done, min(n, done + size))
            t_start = time.perf_counter()
            ext = self.propagator.propagate(t.state[parents[sl]], t.cost[parents[sl]], controls[sl], steps[sl],
                                            record=self.record_paths, **kw)
            c.propagate_time += time.perf_counter() - t_start
            c.member_steps += int((steps[sl] + 1).sum())
            parts.append(ext)
            done = sl.stop
            if done >= n:
                break
            if self.out_of_time():
                parts.append(self._not_rolled(parents[done:]))
                break
            size = self._chunk(n - done, int(steps[done:].max()))
        return _concat_extensions(parts), done

    def _not_rolled(self, parents: np.ndarray) -> Extensions:
        """Outcomes for members never rolled out: infeasible, where they started."""
        t = self.tree
        n = len(parents)
        z = np.zeros(n, dtype=bool)
        path = path_cost = None
        if self.record_paths:
            path, path_cost = t.x[parents][:, None, :].copy(), t.cost[parents][:, None].copy()
        return Extensions(feasible=z, steps=np.zeros(n, np.int64), state=t.state[parents].copy(),
                          x=t.x[parents].copy(), cost=t.cost[parents].copy(), sites=t.sites[parents].copy(),
                          in_goal=z, first_bad=np.zeros(n, np.int64), collided=z, out_of_bounds=z, diverged=z,
                          truncated=z, over_bound=z, path=path, path_cost=path_cost, rollout_steps=0)

    def count(self, ext: Extensions, rolled: int) -> None:
        """Add a batch's outcomes (``rolled`` members were rolled out) to the run's counters."""
        c = self.counters
        c.rollout_steps += ext.rollout_steps
        c.extensions += rolled
        c.collided += int(ext.collided.sum())
        c.out_of_bounds += int(ext.out_of_bounds.sum())
        if ext.out_of_bounds.any():
            sp = self.problem.space
            v = ext.state[ext.out_of_bounds][:, sp.check_columns]
            hits = ((v < sp.check_lower) | (v > sp.check_upper)).sum(axis=0)
            c.out_of_bounds_by_column = hits if c.out_of_bounds_by_column is None else c.out_of_bounds_by_column + hits
        c.diverged += int(ext.diverged.sum())
        c.truncated += int(ext.truncated.sum())
        c.feasible += int(ext.feasible.sum())
        c.over_bound += int(ext.over_bound.sum())

    def extend(self, parents: np.ndarray, bound: float, controls: np.ndarray | None = None,
               steps: np.ndarray | None = None, truncate: bool = False) -> Candidates:
        """Roll out one extension from each parent row (random controls/durations unless given).

        Returns the extensions and the mask of useful ones: feasible and with
        c + h(x) < bound (anything else can never lead to a path cheaper than the bound).
        Past the deadline the members not yet rolled out are left out (``Candidates.rolled``).
        """
        cs = self.problem.controls
        parents = np.asarray(parents)
        n = len(parents)
        if controls is None:
            controls = cs.sample(self.rng, n)
        if steps is None:
            steps = cs.sample_steps(self.rng, n)
        pre, self.prerolled = self.prerolled, None
        known = pre.lookup(parents, controls, steps, bound, truncate) if pre is not None else None
        if known is None or (known < 0).all():
            ext, rolled = self._as_extensions(parents, controls, steps, bound, truncate)
        else:
            assert pre is not None
            ext, rolled = self._extend_known(parents, controls, steps, bound, truncate, pre, known)
        ok = ext.feasible.copy()
        ok[rolled:] = False
        f = None
        if np.isfinite(bound) and ok.any():
            f = ext.cost + self.heuristic(ext.x, ext.sites)
            under = f < bound
            self.counters.over_bound += int((ok & ~under).sum())
            ok &= under
        return Candidates(parents, controls, ext, ok, f, rolled)

    def _extend_known(self, parents: np.ndarray, controls: np.ndarray, steps: np.ndarray, bound: float,
                      truncate: bool, pre: Prerolled, known: np.ndarray) -> tuple[Extensions, int]:
        """:meth:`extend`'s rollouts where some members (``known >= 0``: their rows in ``pre``)
        were rolled out already: only the others are rolled and counted. Returns the outcomes
        in the members' order and how many members from the first were rolled out."""
        todo = np.flatnonzero(known < 0)
        have = np.flatnonzero(known >= 0)
        parts = [take_extensions(pre.ext, known[have])]
        parts[0] = replace(parts[0], rollout_steps=0)  # paid for already, where they were rolled
        rolled = len(parents)
        if len(todo):
            new, done = self._as_extensions(parents[todo], controls[todo], steps[todo], bound, truncate)
            if done < len(todo):  # the deadline passed: the members from the first one not rolled
                rolled = int(todo[done])
            parts.insert(0, new)
        ext = _concat_extensions(parts)
        order = np.empty(len(parents), dtype=np.int64)
        order[np.concatenate([todo, have])] = np.arange(len(parents))
        return take_extensions(ext, order), rolled

    def preroll(self, parents: np.ndarray, controls: np.ndarray, steps: np.ndarray, ext: Extensions,
                bound: float, truncate: bool) -> None:
        """Offer outcomes rolled out exactly as :meth:`extend` rolls an extension (the same start
        row, control, duration, ``bound`` and ``truncate``, as :meth:`roll` with ``bound`` does,
        and cut into no more parts than exact chunking allows): the next :meth:`extend` call takes
        each of its members that matches one of them instead of rolling it again (the same
        numbers: the rollout is the same), and forgets the rest."""
        self.prerolled = Prerolled(np.asarray(parents), np.asarray(controls), np.asarray(steps), ext, bound,
                                   truncate)

    def roll(self, parents: np.ndarray, controls: np.ndarray, steps: np.ndarray,
             inexact_chunks: int = 0, bound: float | None = None, truncate: bool = False) -> Candidates:
        """Roll out given controls and durations from tree rows to their full length (no goal
        stop, no bound), counted like :meth:`extend`; ``ok`` is feasibility. ``inexact_chunks``:
        stop infeasible members early even where that is not exact (trials that only rank;
        :meth:`Propagator.propagate`). With ``bound``, roll them as :meth:`extend` would under
        that bound (stopping at the goal and over the bound; ``truncate`` too), so that the
        outcomes can be offered to it (:meth:`preroll`)."""
        parents = np.asarray(parents)
        if bound is None:
            ext, rolled = self._propagate(parents, controls, steps, inexact_chunks=inexact_chunks)
            self.count(ext, rolled)
        else:
            ext, rolled = self._as_extensions(parents, controls, steps, bound, truncate, inexact_chunks)
        return Candidates(parents, controls, ext, ext.feasible.copy(), None, rolled)

    def _as_extensions(self, parents: np.ndarray, controls: np.ndarray, steps: np.ndarray, bound: float,
                       truncate: bool, inexact_chunks: int = 0) -> tuple[Extensions, int]:
        """Roll out and count members as :meth:`extend` rolls an extension: stopped at the goal
        and over ``bound`` (``truncate``: at the bound's crossing). Returns the outcomes and how
        many members from the first were rolled out."""
        ext, rolled = self._propagate(parents, controls, steps, stop_at_goal=True, cost_bound=bound,
                                      truncate=truncate, stop_over_bound=True, inexact_chunks=inexact_chunks)
        self.count(ext, rolled)
        return ext, rolled

    def split(self, rows: np.ndarray, steps: np.ndarray, bound: float) -> tuple[np.ndarray, np.ndarray]:
        """New nodes inside the edges into ``rows``: edge i's own control rolled out again from
        its parent for ``steps[i]`` steps (fewer than the edge's), so each is a state that edge
        passed through, with its cost. Those with c + h(x) < ``bound`` (the test :meth:`extend`
        applies; a node kept on the best path can lie above the bound) are appended as children
        of the edges' parents. Returns the indices into ``rows`` that got one, and their rows.
        Past the deadline the edges not yet rolled out get none."""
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
        c = self.counters
        n = len(rows)
        size = self._chunk(n, int(steps.max()))
        parts = []
        done = 0
        while done < n:
            sl = slice(done, min(n, done + size))
            before = self.propagator.rollout_steps
            t_start = time.perf_counter()
            parts.append(self.propagator.prefix(t.state[parents[sl]], t.cost[parents[sl]], controls[sl], steps[sl]))
            c.propagate_time += time.perf_counter() - t_start
            c.member_steps += int((steps[sl] + 1).sum())
            c.rollout_steps += self.propagator.rollout_steps - before
            done = sl.stop
            if done < n:
                if self.out_of_time():
                    break
                size = self._chunk(n - done, int(steps[done:].max()))
        if len(parts) == 1:
            state, x, cost, sites = parts[0]
        else:
            state, x, cost, sites = (np.concatenate([p[i] for p in parts]) for i in range(4))
        keep = np.flatnonzero(cost + self.heuristic(x, sites) < bound)
        if not len(keep):
            return none, none
        parents = parents[:done][keep]
        new = t.add(parents, state[keep], x[keep], cost[keep], controls[keep], steps[keep], sites[keep])
        if self.emit is not None:
            self.announce(new, parents)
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
                self.announce(rows, parents, ext.path[which], ext.path_cost[which], ext.steps[which])
            else:
                self.announce(rows, parents)
        return rows

    def announce(self, rows: np.ndarray, parents: np.ndarray, paths: np.ndarray | None = None,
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
    #: set by a call that ended early (its batch passed the deadline): the iterations it did
    iterations_done: int | None = None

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


class NearestToGoal:
    """The tree row nearest the goal region (:meth:`SearchContext.goal_distance`; the first of
    equals), kept as the tree grows: rows are only appended between tree changes, so each call
    measures only the new ones. Make a new one after a tree change (pruning reorders rows)."""

    def __init__(self, ctx: SearchContext):
        self.ctx = ctx
        self._seen, self._best, self._dist = 0, -1, np.inf

    def row(self) -> int:
        t = self.ctx.tree
        if self._seen < t.n:
            d = self.ctx.goal_distance(t.x[self._seen: t.n], t.sites[self._seen: t.n])
            j = int(np.argmin(d))
            if d[j] < self._dist:
                self._best, self._dist = self._seen + j, float(d[j])
            self._seen = t.n
        return self._best
