"""The AO-x meta-planner (Hauser & Zhou, Algorithm 2) over any feasible planner, and the
bounded-suboptimal variant (Algorithm 1) as the ``epsilon`` setting.

First solve the feasible problem P_inf, then repeatedly P_cbar with cbar = the best cost so far
(minus epsilon; where path costs come in whole multiples of the problem's cost quantum, minus
0.99 of it, which loses no cheaper path: :func:`bound_step`). The tree is kept across bound
changes, and whenever the bound drops every node with c + h(x) > cbar is pruned (h: the
problem's admissible heuristic, 0 if none), except the ancestors of kept nodes and the best
path. With a heuristic, a root whose h exceeds the bound certifies that no cheaper path exists:
the run stops as converged.

The same loop with ``restart = true`` is the paper's M-x baseline (rerun the feasible planner
from scratch, keep the best path), and with ``prune`` it is M-x-Prune.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from aomj.errors import ListenerError
from aomj.events import BoundChanged, Dispatch, NewBest, NodesPruned, Progress, notify_improve
from aomj.planners.base import FeasiblePlanner, SearchContext
from aomj.problem import Problem
from aomj.propagate import Propagator
from aomj.result import PlanResult
from aomj.settings import nonnegative
from aomj.trajectory import Trajectory
from aomj.tree import Tree


@dataclass
class MetaSettings:
    """Settings of the AO-x meta-planner."""

    epsilon: float = field(default=0.0, metadata={
        "help": "bounded-suboptimal step: the next bound is best - epsilon (Algorithm 1); 0 = AO-x"})
    quantum: bool = field(default=True, metadata={
        "help": "where every path's cost is a whole multiple of the problem's cost quantum q, the "
                "next bound is best - 0.99 q (no cheaper path is lost); False = the paper's best"})
    prune: bool = field(default=True, metadata={"help": "prune nodes with c + h(x) > bound when it drops"})
    restart: bool = field(default=False, metadata={
        "help": "rerun the feasible planner from scratch after each solution (the M-x baseline)"})
    bounded: bool = field(default=True, metadata={
        "help": "plan in state-cost space under the bound (False: plain feasible runs, as M-x)"})
    max_nodes: int | None = field(default=200_000, metadata={
        "help": "memory cap: past it, the nodes with the highest c + h(x) are dropped down to 3/4 of "
                "the cap (their ancestors and the best path stay); None = unbounded"})

    def validate(self) -> None:
        from aomj.errors import SettingsError

        nonnegative(self, "epsilon")
        if self.max_nodes is not None and self.max_nodes < 16:
            raise SettingsError(f"setting 'max_nodes' must be >= 16 or None, got {self.max_nodes!r}")


def bound_step(epsilon: float, quantum: float | None) -> float:
    """How far below the best cost the next bound goes: epsilon (Algorithm 1), or, where every
    path's cost is a whole multiple of ``quantum``, 0.99 of it if that is more. The next cheaper
    path costs at most best - quantum, so that bound loses none, and it prunes every node that
    could only lead to a path as expensive as the best; the 1 % margin covers rounding."""
    return max(epsilon, 0.99 * quantum) if quantum is not None else epsilon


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


class MetaPlanner:
    """AO-x (or M-x) around a feasible planner class."""

    def __init__(self, problem: Problem, name: str, feasible: type[FeasiblePlanner], settings: Any,
                 rng: np.random.Generator, nthread: int | None = None):
        self.problem = problem
        self.name = name
        self.feasible_cls = feasible
        self.settings = settings
        self.rng = rng
        self.nthread = nthread

    def run(self, budget: Budget, listeners: list[Any] | tuple[Any, ...] = (), on_improve: Any = None,
            record_paths: bool = False, seed: int | None = None) -> PlanResult:
        p = self.problem
        s = self.settings
        emit = Dispatch(listeners) if listeners else None
        failure: ListenerError | None = None
        prop = Propagator(p, self.nthread)
        tree = self._new_tree()
        ctx = SearchContext(problem=p, propagator=prop, tree=tree, rng=self.rng, emit=emit,
                            record_paths=record_paths)
        ctx.t0 = t0 = time.perf_counter()
        sub = self.feasible_cls(ctx, s)
        best = np.inf
        bound = np.inf
        best_traj: Trajectory | None = None
        best_uids = np.empty(0, dtype=np.int64)
        history: list[tuple[float, int, float]] = []
        incumbent: tuple[float, Trajectory | None, list[tuple[float, int, float]]] = (best, None, history)
        stop = "iterations"
        it = 0
        last_progress = t0
        h_root = float(p.cost.h(p.start_x[None], p.start_sites()[None])[0])
        step = bound_step(s.epsilon, p.cost_quantum if s.quantum else None)
        try:
            while True:
                now = time.perf_counter()
                spent = budget.exhausted(it, now - t0)
                if spent is not None:
                    stop = spent
                    break
                if emit is not None and now - last_progress > 0.2:
                    last_progress = now
                    emit(Progress(it, now - t0, tree.n, best, bound, prop.rollout_time))
                if s.max_nodes is not None and ctx.tree.n > s.max_nodes:
                    self._cap(ctx, sub, best_uids, it, t0)
                    tree = ctx.tree
                ctx.iteration = it
                n_call = sub.iterations_per_call
                if budget.iterations is not None:
                    n_call = min(n_call, budget.iterations - it)
                sub.call_limit = n_call
                rows = sub.iterate(bound if s.bounded else np.inf)
                it += n_call
                ctx.counters.iterations = it
                if len(rows) == 0:
                    continue
                tree = ctx.tree
                goal_rows = rows[p.goal.contains(tree.x[rows], tree.sites[rows])]
                if len(goal_rows) == 0:
                    continue
                total = tree.cost[goal_rows] + p.cost.phi(tree.x[goal_rows])
                j = int(np.argmin(total))
                if total[j] >= best:
                    continue
                new_best = float(total[j])
                path = tree.path_to(int(goal_rows[j]))
                new_traj = self._trajectory(tree, path, new_best, seed)
                best_uids = tree.uid[path].copy()
                tnow = time.perf_counter() - t0
                # one assignment, so a Ctrl-C/SIGTERM (raised between any two bytecodes) cannot
                # leave a result whose cost, trajectory and history disagree
                incumbent = (new_best, new_traj, history + [(tnow, it, new_best)])
                best, best_traj, history = incumbent
                if emit is not None:
                    emit(NewBest(it, tnow, best, best_uids.copy(), tree.x[path].copy(), tree.cost[path].copy()))
                if on_improve is not None:
                    notify_improve(on_improve, tnow, it, best)
                bound = best - step
                if emit is not None:
                    emit(BoundChanged(it, tnow, bound))
                if s.restart:
                    ctx.tree = self._new_tree()
                    if emit is not None:
                        emit(NodesPruned(it, tnow, tree.uid[1: tree.n].copy()))
                    ctx.counters.pruned += tree.n - 1
                    sub.tree_changed()
                    continue
                if p.cost.heuristic is not None and h_root >= bound:
                    stop = "converged"
                    break
                if s.prune:
                    self._prune(ctx, sub, bound, path, it, t0)
        except KeyboardInterrupt:
            stop = "interrupted"
        except ListenerError as e:
            stop, failure = "listener failed", e
        finally:
            prop.close()
        best, best_traj, history = incumbent
        wall = time.perf_counter() - t0
        c = ctx.counters
        result = PlanResult(
            problem=p.name, planner=self.name, seed=seed, solved=best_traj is not None, cost=best,
            trajectory=best_traj, history=history,
            time_to_first=history[0][0] if history else None, iterations=it, nodes=ctx.tree.n,
            pruned=c.pruned, rollout_steps=c.rollout_steps, extensions=c.extensions, feasible=c.feasible,
            collided=c.collided, out_of_bounds=c.out_of_bounds, diverged=c.diverged, truncated=c.truncated,
            wall_time=wall, physics_time=prop.rollout_time, propagate_time=c.physics_time,
            stop_reason=stop,
            settings=dict(vars(s)),
        )
        if failure is not None:
            failure.result = result
            raise failure
        return result

    def _new_tree(self) -> Tree:
        p = self.problem
        return Tree(p.start_state, p.start_x, p.start_sites(), p.model.nu)

    def _prune(self, ctx: SearchContext, sub: FeasiblePlanner, bound: float, best_path: np.ndarray,
               it: int, t0: float) -> None:
        """Drop every node with c + h(x) > bound, except the best path and ancestors of kept nodes."""
        t = ctx.tree
        n = t.n
        keep = t.cost[:n] + ctx.problem.cost.h(t.x[:n], t.sites[:n]) <= bound
        keep[best_path] = True
        self._drop(ctx, sub, keep, it, t0)

    def _cap(self, ctx: SearchContext, sub: FeasiblePlanner, best_uids: np.ndarray, it: int, t0: float) -> None:
        """Bound memory: keep the 3/4 * max_nodes nodes of lowest c + h(x) (the ones that can still
        lead to cheaper paths), their ancestors and the best path."""
        t = ctx.tree
        n = t.n
        score = t.cost[:n] + ctx.problem.cost.h(t.x[:n], t.sites[:n])
        keep = np.zeros(n, dtype=bool)
        keep[np.argsort(score, kind="stable")[: int(0.75 * self.settings.max_nodes)]] = True
        if len(best_uids):
            keep |= np.isin(t.uid[:n], best_uids)
        self._drop(ctx, sub, keep, it, t0)

    def _drop(self, ctx: SearchContext, sub: FeasiblePlanner, keep: np.ndarray, it: int, t0: float) -> None:
        t = ctx.tree
        keep = t.keep_closure(keep)
        if keep[: t.n].all():
            return
        removed, _ = t.compact(keep)
        ctx.counters.pruned += len(removed)
        if ctx.emit is not None:
            ctx.emit(NodesPruned(it, time.perf_counter() - t0, removed))
        sub.tree_changed()

    def _trajectory(self, tree: Tree, path: np.ndarray, cost: float, seed: int | None) -> Trajectory:
        p = self.problem
        r = path[1:]
        return Trajectory(
            problem=p.name, spec=str(p.spec_path), digest=p.digest, start_state=tree.state[0].copy(),
            controls=tree.control[r].copy(), steps=tree.steps[r].copy(), states=tree.state[r].copy(),
            costs=tree.cost[r].copy(), cost=cost, timestep=p.dt,
            meta={"planner": self.name, "seed": seed},
        )
