"""The anytime loop every registered planner runs in.

:class:`AnytimeSearch` owns what all of them share: the budget (:class:`Budget`, with a
deadline the search context checks between rollout chunks), progress events, the best path so
far (cost, trajectory and history replaced in one assignment, so an interrupt between any two
bytecodes never leaves them disagreeing), the result, Ctrl-C and listeners that raise. A
planner implements :meth:`AnytimeSearch.step` (one call's worth of iterations, returning the
rows whose cost is new) and may react to a better path in :meth:`AnytimeSearch.improved`.

Searches that run side by side (:mod:`aomj.parallel`) pass :meth:`AnytimeSearch.run` a
:class:`SharedBest`, polled after every step: when another search has reached a lower cost, the
planner takes that search's path into its tree (:meth:`AnytimeSearch.adopt`, where the planner
:meth:`AnytimeSearch.adopts`) or hears of its cost (:meth:`AnytimeSearch.external_bound`).
"""

from __future__ import annotations

import math
import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol

import numpy as np

from aomj.errors import ListenerError
from aomj.events import Dispatch, NewBest, Progress, notify_improve
from aomj.planners.base import SearchContext
from aomj.problem import Problem
from aomj.propagate import Propagator
from aomj.result import PlanResult
from aomj.settings import settings_dict
from aomj.space import state_column_names
from aomj.trajectory import Trajectory
from aomj.tree import Tree


@dataclass
class Budget:
    """When to stop: wall-clock seconds and/or iterations, or once ``stop()``
    returns True (asked every iteration: a stop requested from another thread, or by a signal
    handler, which cannot be lost the way an exception raised mid-iteration can)."""

    time_limit: float | None = None
    iterations: int | None = None
    stop: Callable[[], bool] | None = None

    def exhausted(self, iterations: int, elapsed: float) -> str | None:
        """The stop reason ("interrupted", "iterations" or "time") once the budget is spent, else None."""
        if self.stop is not None and self.stop():
            return "interrupted"
        if self.iterations is not None and iterations >= self.iterations:
            return "iterations"
        if self.time_limit is not None and elapsed >= self.time_limit:
            return "time"
        return None


@dataclass
class SharedPath:
    """Another search's best path to the goal: its nodes after the root, as tree columns."""

    cost: float
    state: np.ndarray
    x: np.ndarray
    costs: np.ndarray
    control: np.ndarray
    steps: np.ndarray
    sites: np.ndarray


class SharedBest(Protocol):
    """The best cost of searches running side by side, as one of them sees it."""

    def exchange(self, step: int, search: "AnytimeSearch") -> tuple[float, SharedPath | None]:
        """Publish ``search``'s state after its ``step``-th step (1, 2, ...); return the lowest
        cost any other search has reached (inf: none yet) and that search's path, where it is shared."""


def trajectory_from_rows(problem: Problem, planner: str, tree: Tree, path: np.ndarray, cost: float,
                         seed: int | None) -> Trajectory:
    """The trajectory along tree rows ``path`` (root first)."""
    r = path[1:]
    return Trajectory(
        problem=problem.name, spec=str(problem.spec_path), digest=problem.digest,
        start_state=tree.state[0].copy(), controls=tree.control[r].copy(), steps=tree.steps[r].copy(),
        states=tree.state[r].copy(), costs=tree.cost[r].copy(), cost=cost, timestep=problem.dt,
        meta={"planner": planner, "seed": seed},
    )


def out_of_bounds_by_coordinate(problem: Problem, by_column: np.ndarray | None) -> dict[str, int]:
    """Out-of-bounds counts per feasibility-bound column as {coordinate name: count}, most first,
    the coordinates never out of bounds left out."""
    if by_column is None:
        return {}
    names = state_column_names(problem.model)
    pairs = [(names.get(int(col), f"column {int(col)}"), int(k))
             for col, k in zip(problem.space.check_columns, by_column) if k > 0]
    return dict(sorted(pairs, key=lambda kv: -kv[1]))


def closest_to_goal(problem: Problem, tree: Tree) -> float | None:
    """How far outside the goal region the tree's state nearest to it lies (None: empty tree)."""
    if tree.n == 0:
        return None
    return float(np.min(problem.goal.distance_to(tree.x[:tree.n], tree.sites[:tree.n])))


class AnytimeSearch(ABC):
    """A planner run under a budget: the loop, with hooks for the planner.

    While :meth:`run` runs: ``ctx`` (the search context), ``it`` (iterations so far), ``best``
    (the best path's cost, inf before one), ``best_row`` and ``best_path`` (its goal row and
    rows from the root, in the tree as it was found) and ``best_uids``.
    """

    #: build the trajectory at every improvement (False: only at the end, see final_trajectory)
    build_on_improve: ClassVar[bool] = True

    def __init__(self, problem: Problem, name: str, settings: Any, rng: np.random.Generator,
                 nthread: int | None = None):
        self.problem = problem
        self.name = name
        self.settings = settings
        self.rng = rng
        self.nthread = nthread
        self.best = math.inf
        self.best_row = -1
        self.best_path = np.empty(0, dtype=np.int64)
        self.best_uids = np.empty(0, dtype=np.int64)
        self.it = 0
        self.seed: int | None = None
        #: the lowest cost another search has reached (inf: none, or running alone)
        self.external = math.inf
        self._incumbent: tuple[float, Trajectory | None, list[tuple[float, int, float]]] = (math.inf, None, [])

    # -- hooks -----------------------------------------------------------------------------
    def setup(self) -> None:
        """Build planner state over ``self.ctx`` (a tree holding the root only)."""

    @abstractmethod
    def step(self, limit: int | None) -> tuple[int, np.ndarray]:
        """One call: at most ``limit`` iterations (None: no iteration budget). Returns the
        iterations done and the rows whose cost is new or changed (checked against the goal)."""

    def improved(self, time_s: float) -> str | None:
        """A better path was found (``best``, ``best_path``; at ``time_s`` of the run): a stop
        reason to end the run (e.g. "converged"), or None."""
        return None

    def adopts(self) -> bool:
        """Whether another search's best path may join this tree (:meth:`adopt`). Default: no."""
        return False

    def nodes_added(self, rows: np.ndarray) -> None:
        """Rows appended to the tree from outside the planner (:meth:`adopt`). Default: nothing."""

    def adopt(self, path: SharedPath) -> str | None:
        """Add another search's best path to the tree, as a branch from the root, and take it as
        this search's best (:meth:`improved` follows, as for a path of its own): a stop reason, or None."""
        t = self.ctx.tree
        k = len(path.costs)
        parents = np.concatenate([[0], np.arange(t.n, t.n + k - 1)]).astype(np.int64)
        rows = t.add(parents, path.state, path.x, path.costs, path.control, path.steps, path.sites)
        self.nodes_added(rows)
        return self._offer(rows[-1:], None)

    def external_bound(self, cost: float) -> str | None:
        """Another search running beside this one reached a path of ``cost``, below ``best``
        (called after every step while that holds): a stop reason, or None. Default: nothing."""
        return None

    def current_bound(self) -> float:
        """The cost bound of the current feasible problem (for progress events)."""
        return self.best

    def node_count(self) -> int:
        return self.ctx.tree.n

    def final_trajectory(self) -> tuple[Trajectory | None, float]:
        """The trajectory to return and its cost (default: the one built at the last improvement)."""
        return self._incumbent[1], self._incumbent[0]

    # -- helpers ---------------------------------------------------------------------------
    def new_tree(self) -> Tree:
        p = self.problem
        return Tree(p.start_state, p.start_x, p.start_sites(), p.model.nu)

    def trajectory(self, path: np.ndarray, cost: float) -> Trajectory:
        return trajectory_from_rows(self.problem, self.name, self.ctx.tree, path, cost, self.seed)

    # -- the loop --------------------------------------------------------------------------
    def _offer(self, rows: np.ndarray, on_improve: Any) -> str | None:
        """Check ``rows`` against the goal; record a better path. Returns a stop reason."""
        if len(rows) == 0:
            return None
        p = self.problem
        t = self.ctx.tree
        rows = np.asarray(rows, dtype=np.int64)
        goal_rows = rows[p.goal.contains(t.x[rows], t.sites[rows])]
        if len(goal_rows) == 0:
            return None
        total = t.cost[goal_rows] + p.cost.phi(t.x[goal_rows])
        j = int(np.argmin(total))
        if not total[j] < self.best:
            return None
        cost = float(total[j])
        row = int(goal_rows[j])
        path = t.path_to(row)
        traj = self.trajectory(path, cost) if self.build_on_improve else None
        tnow = time.perf_counter() - self.ctx.t0
        # one assignment, so a Ctrl-C/SIGTERM (raised between any two bytecodes) cannot leave
        # a result whose cost, trajectory and history disagree
        self._incumbent = (cost, traj, self._incumbent[2] + [(tnow, self.it, cost)])
        self.best, self.best_row, self.best_path, self.best_uids = cost, row, path, t.uid[path].copy()
        emit = self.ctx.emit
        if emit is not None:
            emit(NewBest(self.it, tnow, cost, self.best_uids.copy(), t.x[path].copy(), t.cost[path].copy()))
        if on_improve is not None:
            notify_improve(on_improve, tnow, self.it, cost)
        return self.improved(tnow)

    def run(self, budget: Budget, listeners: Any = (), on_improve: Any = None, record_paths: bool = False,
            seed: int | None = None, shared: SharedBest | None = None) -> PlanResult:
        """Plan under ``budget``; ``shared``: the best cost of searches running beside this one."""
        p = self.problem
        emit = Dispatch(listeners) if listeners else None
        failure: ListenerError | None = None
        prop = Propagator(p, self.nthread)
        self.ctx = ctx = SearchContext(problem=p, propagator=prop, tree=self.new_tree(), rng=self.rng, emit=emit,
                                       record_paths=record_paths)
        self.seed = seed
        self._incumbent = (math.inf, None, [])
        self.external = math.inf
        steps = 0
        stop = "iterations"
        ctx.t0 = t0 = time.perf_counter()
        if budget.time_limit is not None:
            ctx.deadline = t0 + budget.time_limit
        last_progress = t0
        try:
            self.setup()
            while True:
                now = time.perf_counter()
                spent = budget.exhausted(self.it, now - t0)
                if spent is not None:
                    stop = spent
                    break
                if emit is not None and now - last_progress > 0.2:
                    last_progress = now
                    emit(Progress(self.it, now - t0, ctx.tree.n, self.best, self.current_bound(), prop.rollout_time))
                ctx.iteration = self.it
                done, rows = self.step(None if budget.iterations is None else budget.iterations - self.it)
                self.it += done
                ctx.counters.iterations = self.it
                reason = self._offer(rows, on_improve)
                if reason is None and shared is not None:
                    steps += 1
                    cost, path = shared.exchange(steps, self)
                    if path is not None and cost < self.best and self.adopts():
                        reason = self.adopt(path)
                    self.external = min(self.external, cost)
                    if reason is None and self.external < self.best:  # also after a path of its own that is not as cheap
                        reason = self.external_bound(self.external)
                if reason is not None:
                    stop = reason
                    break
        except KeyboardInterrupt:
            stop = "interrupted"
        except ListenerError as e:
            stop, failure = "listener failed", e
        try:
            traj, cost = self.final_trajectory()
        finally:
            prop.close()
        history = self._incumbent[2]
        if traj is not None and history and cost != history[-1][2]:
            t_, i_, _ = history[-1]
            history = history[:-1] + [(t_, i_, cost)]
        c = ctx.counters
        result = PlanResult(
            problem=p.name, planner=self.name, seed=seed, solved=traj is not None,
            cost=cost if traj is not None else math.inf, trajectory=traj, history=history,
            time_to_first=history[0][0] if history else None, iterations=self.it, nodes=self.node_count(),
            pruned=c.pruned, rollout_steps=c.rollout_steps, extensions=c.extensions, feasible=c.feasible,
            collided=c.collided, out_of_bounds=c.out_of_bounds, diverged=c.diverged, truncated=c.truncated,
            wall_time=time.perf_counter() - t0, physics_time=prop.rollout_time, propagate_time=c.propagate_time,
            stop_reason=stop, settings=settings_dict(self.settings),
            out_of_bounds_by_coordinate=out_of_bounds_by_coordinate(p, c.out_of_bounds_by_column),
            closest=None if traj is not None else closest_to_goal(p, ctx.tree),
        )
        if failure is not None:
            failure.result = result
            raise failure
        return result
