"""The AO-x meta-planner (Hauser & Zhou, Algorithm 2) over any feasible planner, and the
bounded-suboptimal variant (Algorithm 1) as the ``epsilon`` setting.

First solve the feasible problem P_inf, then repeatedly P_cbar with cbar = the best cost so far
(minus epsilon; where path costs come in whole multiples of the problem's cost quantum, minus
0.99 of it, which loses no cheaper path: :func:`bound_step`). The tree is kept across bound
changes, and whenever the bound drops every node with c + h(x) > cbar is pruned (h: the
problem's admissible heuristic, 0 if none), except the ancestors of kept nodes and the best
path. With a heuristic, a root whose h exceeds the bound certifies that no cheaper path exists:
the run stops as converged.

With ``refine`` (beyond the paper; :mod:`aomj.planners.refine`), each new best path is polished
by batched rollouts of local changes (and, with ``refine_repair``, of shortened paths whose
miss is repaired by shooting), while the refinement budget allows
(:class:`aomj.planners.refine.RefineBudget`: by default while refinement's recent cost gain per
extension is at least the search's, within a share of the run's rollouts); a cheaper variant
joins the tree and becomes the best path through the same loop as any other.

The same loop with ``restart = true`` is the paper's M-x baseline (rerun the feasible planner
from scratch, keep the best path), and with ``prune`` it is M-x-Prune.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from aomj.events import BoundChanged, NodesPruned
from aomj.planners.anytime import AnytimeSearch, Budget
from aomj.planners.base import FeasiblePlanner
from aomj.planners.refine import RefineBudget, Refiner
from aomj.problem import Problem
from aomj.settings import in_unit, nonnegative, one_of, positive

__all__ = ["Budget", "MetaPlanner", "MetaSettings", "bound_step"]


@dataclass
class MetaSettings:
    """Settings of the AO-x meta-planner."""

    epsilon: float = field(default=0.0, metadata={
        "help": "bounded-suboptimal step: the next bound is best - epsilon (Algorithm 1); 0 = AO-x"})
    quantum: bool = field(default=True, metadata={
        "help": "where path costs are whole multiples of the problem's cost quantum q, the next bound is "
                "best - 0.99 q (False: the paper's best)"})
    prune: bool = field(default=True, metadata={"help": "prune nodes with c + h(x) > bound when it drops"})
    restart: bool = field(default=False, metadata={
        "help": "rerun the feasible planner from scratch after each solution (the M-x baseline)"})
    bounded: bool = field(default=True, metadata={
        "help": "plan in state-cost space under the bound (False: plain feasible runs, as M-x)"})
    max_nodes: int | None = field(default=200_000, metadata={
        "help": "memory cap: past it, the nodes of highest c + h(x) are dropped to 3/4 of it (None: unbounded)"})
    refine: bool = field(default=False, metadata={
        "help": "polish each new best path by batched rollouts of local changes (not with restart)"})
    refine_budget: str = field(default="adaptive", metadata={
        "help": "when a refinement round runs: 'adaptive' (while its recent cost drop per extension is at least "
                "the search's, within refine_share) or 'share' (while within refine_share)"})
    refine_share: float = field(default=0.25, metadata={
        "help": "refinement rolls out at most this share of the run's extensions (counted, so a seed keeps its tree)"})
    refine_floor: float = field(default=0.05, metadata={
        "help": "with refine_budget 'adaptive', the share of the extensions refinement may use whatever its rate"})
    refine_wait: float = field(default=0.0, metadata={
        "help": "no refinement round until the search has spent this many times the extensions of its first path"})
    refine_variants: int = field(default=32, metadata={"help": "changes of the best path rolled out per refinement round"})
    refine_patience: int = field(default=4, metadata={
        "help": "refinement rounds without a cheaper path before waiting for the next new best"})
    refine_repair: float = field(default=0.0, metadata={
        "help": "share of refinement rounds that shorten the path and repair the miss by shooting "
                "(its continuous controls, or its switching times where none is continuous)"})
    refine_drop: float = field(default=0.0, metadata={
        "help": "share of refinement rounds that drop a phase of the path and repair the miss by its "
                "switching times (only where no actuator is continuous)"})
    refine_taut: float = field(default=0.0, metadata={
        "help": "share of refinement rounds that pull a stretch of the path taut by steered straight legs "
                "(problems with a steering function)"})
    refine_noise: float = field(default=0.1, metadata={
        "help": "largest perturbation of a continuous control, as a share of each actuator's range"})

    def validate(self) -> None:
        from aomj.errors import SettingsError

        nonnegative(self, "epsilon", "refine_noise", "refine_wait")
        in_unit(self, "refine_share", "refine_floor", "refine_repair", "refine_drop", "refine_taut")
        one_of(self, "refine_budget", ("adaptive", "share"))
        positive(self, "refine_variants", "refine_patience")
        if self.max_nodes is not None and self.max_nodes < 16:
            raise SettingsError(f"setting 'max_nodes' must be >= 16 or None, got {self.max_nodes!r}")


def bound_step(epsilon: float, quantum: float | None) -> float:
    """How far below the best cost the next bound goes: epsilon (Algorithm 1), or, where every
    path's cost is a whole multiple of ``quantum``, 0.99 of it if that is more. The next cheaper
    path costs at most best - quantum, so that bound loses none, and it prunes every node that
    could only lead to a path as expensive as the best; the 1 % margin covers rounding."""
    return max(epsilon, 0.99 * quantum) if quantum is not None else epsilon


class MetaPlanner(AnytimeSearch):
    """AO-x (or M-x) around a feasible planner class."""

    def __init__(self, problem: Problem, name: str, feasible: type[FeasiblePlanner], settings: Any,
                 rng: np.random.Generator, nthread: int | None = None):
        super().__init__(problem, name, settings, rng, nthread)
        self.feasible_cls = feasible
        if settings.refine and not settings.restart and (settings.refine_repair > 0 or settings.refine_drop > 0):
            # repair, retime and drop rounds solve with scipy.optimize: import it now, before the
            # plan's clock starts, not inside the first such round
            import scipy.optimize  # noqa: F401

    def setup(self) -> None:
        p = self.problem
        s = self.settings
        self.sub = self.feasible_cls(self.ctx, s)
        self.bound = np.inf
        self.h_root = float(p.cost.h(p.start_x[None], p.start_sites()[None])[0])
        self.step_below = bound_step(s.epsilon, p.cost_quantum if s.quantum else None)
        self.refiner = Refiner(self.ctx, s.refine_variants, s.refine_noise, s.refine_repair, s.refine_drop,
                               s.refine_taut) if s.refine and not s.restart else None
        self.refine_budget = RefineBudget(s.refine_share, s.refine_floor, s.refine_budget == "adaptive",
                                          wait=s.refine_wait)
        self.refine_due = 0  # refinement rounds left for the current best path
        self.refined = False  # the rows the last step returned are a refinement round's
        self.previous_best = np.inf

    def current_bound(self) -> float:
        return self.bound

    def step(self, limit: int | None) -> tuple[int, np.ndarray]:
        s = self.settings
        ctx, sub = self.ctx, self.sub
        if s.max_nodes is not None and ctx.tree.n > s.max_nodes:
            self._cap()
        self.refined = False
        if self.refine_due and self._refine_affordable():
            rows = self._refine()
            if len(rows):
                self.refined = True
                return 0, rows
        n_call = sub.iterations_per_call
        if limit is not None:
            n_call = min(n_call, limit)
        sub.call_limit = n_call
        sub.iterations_done = None
        rows = sub.iterate(self.bound if s.bounded else np.inf)
        return (n_call if sub.iterations_done is None else sub.iterations_done), rows

    def _search_extensions(self) -> int:
        """The extensions the search itself rolled out (the run's, less refinement's)."""
        rolled = self.refiner.rolled if self.refiner is not None else 0
        return self.ctx.counters.extensions - rolled

    def _refine_affordable(self) -> bool:
        """Whether the refinement budget (:class:`aomj.planners.refine.RefineBudget`) allows a
        round now (a count, not a time, so that a seed grows the same tree however fast the
        machine is)."""
        assert self.refiner is not None
        return self.refine_budget.allows(self._search_extensions(), self.refiner.extensions)

    def _refine(self) -> np.ndarray:
        """One refinement round of the best path: the rows of a cheaper one's new nodes, or none."""
        assert self.refiner is not None
        p, t = self.problem, self.ctx.tree
        # rows move when the tree is compacted; uids never do, and rows keep their uids' order
        path = np.searchsorted(t.uid[: t.n], self.best_uids)
        before = self.refiner.extensions
        rows = self.refiner.round(path, self.bound)
        gain = 0.0
        if len(rows):
            gain = self.best - float(t.cost[rows[-1]] + p.cost.phi(t.x[rows[-1:]])[0])
            self.nodes_added(rows)
        else:
            self.refine_due -= 1
        self.refine_budget.round_done(gain, self.refiner.extensions - before)
        return rows

    def improved(self, time_s: float) -> str | None:
        s = self.settings
        ctx = self.ctx
        if self.refiner is not None:
            self.refine_due = s.refine_patience
            if not self.refined:
                self.refine_budget.search_improved(self.previous_best - self.best, self._search_extensions())
            self.refined = False
        self.previous_best = self.best
        self.bound = self.best - self.step_below
        if ctx.emit is not None:
            ctx.emit(BoundChanged(self.it, time_s, self.bound))
        if s.restart:
            tree = ctx.tree
            ctx.tree = self.new_tree()
            if ctx.emit is not None:
                ctx.emit(NodesPruned(self.it, time_s, tree.uid[1: tree.n].copy()))
            ctx.counters.pruned += tree.n - 1
            self.sub.tree_changed()
            return None
        return self._bounded(self.best_path)

    def _bounded(self, best_path: np.ndarray | None) -> str | None:
        """After the bound dropped: "converged" where the root's heuristic certifies that no
        cheaper path exists, else prune to the bound (keeping ``best_path``, if given)."""
        if self.problem.cost.heuristic is not None and self.h_root >= self.bound:
            return "converged"
        if self.settings.prune:
            self._prune(self.bound, best_path)
        return None

    def _prune(self, bound: float, best_path: np.ndarray | None) -> None:
        """Drop every node with c + h(x) > bound, except the best path (if given) and ancestors
        of kept nodes."""
        t = self.ctx.tree
        n = t.n
        keep = self.ctx.f(np.arange(n)) <= bound
        if best_path is not None:
            keep[best_path] = True
        self._drop(keep)

    def _cap(self) -> None:
        """Bound memory: keep the 3/4 * max_nodes nodes of lowest c + h(x) (the ones that can still
        lead to cheaper paths), their ancestors and the best path."""
        t = self.ctx.tree
        n = t.n
        score = self.ctx.f(np.arange(n))
        keep = np.zeros(n, dtype=bool)
        keep[np.argsort(score, kind="stable")[: int(0.75 * self.settings.max_nodes)]] = True
        if len(self.best_uids):
            keep |= np.isin(t.uid[:n], self.best_uids)
        self._drop(keep)

    def _drop(self, keep: np.ndarray) -> None:
        ctx = self.ctx
        t = ctx.tree
        keep = t.keep_closure(keep)
        if keep[: t.n].all():
            return
        removed, _ = t.compact(keep)
        ctx.counters.pruned += len(removed)
        if ctx.emit is not None:
            ctx.emit(NodesPruned(self.it, time.perf_counter() - ctx.t0, removed))
        self.sub.tree_changed()

    def external_bound(self, cost: float) -> str | None:
        """Another search reached a path of ``cost`` (below this one's best): lower the bound as
        :meth:`improved` does, without a path of its own, and prune every node with
        c + h(x) above it (this search's own best path too: it can no longer win)."""
        s = self.settings
        ctx = self.ctx
        bound = cost - self.step_below
        if not bound < self.bound:
            return None
        self.bound = bound
        if ctx.emit is not None:
            ctx.emit(BoundChanged(self.it, time.perf_counter() - ctx.t0, bound))
        if s.restart:
            return None
        return self._bounded(None)

    def adopts(self) -> bool:
        """Another search's best path joins the tree unless the tree restarts (M-x) or is unbounded."""
        return bool(self.settings.bounded and not self.settings.restart)

    def nodes_added(self, rows: np.ndarray) -> None:
        self.sub.nodes_added(rows)
