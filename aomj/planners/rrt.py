"""Kinodynamic RRT in state-cost space (the feasible subroutine of AO-RRT), the paper's loop.

Each iteration samples a target z = (x, c), finds the nearest node under
d = sqrt(d_state^2 + w_c (c1 - c2)^2) (or, with ``nn_eps``, a node within (1 + nn_eps) times
the nearest one's distance: much cheaper on large trees, whose targets mostly lie far from every
node), rolls out k sampled controls/durations from it in one batch (the steered control among
them where the problem has a steering function), and keeps the feasible extension whose end
lands nearest the target. A share ``goal_bias`` of the targets lies in the goal (the paper's
"goal biasing"). A goal over features (a site or entity position, a callable) has no states to
draw: until the first path, its biased iterations instead extend the node nearest the goal
(:meth:`aomj.goal.Goal.distance_to`) and keep the candidate that ends nearest it.

``batch`` (64; the paper's 1) targets go to MuJoCo as one batch. The departures from the
paper's draw of targets are strategies (``strategies``; see :mod:`aomj.planners.strategies`),
both needing the problem's lower bound g(x) on the cost from the start
(:meth:`aomj.cost.Cost.from_start`): ``low_cost_targets`` (on by default) and ``informed``
target states.
``strategies = []`` with ``batch = 1`` is the paper's RRT (and the meta-planner's
``quantum = false`` its bound).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from aomj.nn import NearestNeighbors
from aomj.planners.base import MAX_CALL_CANDIDATES, FeasiblePlanner, NearestToGoal, SearchContext
from aomj.planners.strategies import RRT_STRATEGIES
from aomj.planners.strategies.base import Strategy, TargetCosts, TargetStates, build
from aomj.planners.strategies.low_cost_targets import LowCostTargetsSettings
from aomj.settings import in_unit, nonnegative, positive


@dataclass
class RRTSettings:
    """Kinodynamic RRT in state-cost space."""

    STRATEGIES = RRT_STRATEGIES

    goal_bias: float = field(default=0.1, metadata={"help": "probability of sampling the target in the goal"})
    control_samples: int | None = field(default=None, metadata={
        "help": "controls tried per extension, best kept (default: the problem's controls.samples)"})
    cost_weight: float | None = field(default=None, metadata={
        "help": "w_c of the state-cost metric (default: the problem's metric.cost_weight)"})
    nn_eps: float = field(default=0.0, metadata={
        "help": "approximate nearest neighbours: a node within (1 + nn_eps) times the nearest distance (0: exact)"})
    rebuild_ratio: float = field(default=0.5, metadata={"help": "KD-tree rebuild when buffer > ratio * size"})
    steer: bool = field(default=True, metadata={
        "help": "when the problem has a steering function, make it one of the k candidates"})
    truncate: bool = field(default=False, metadata={
        "help": "an extension that collides or leaves the bounds ends at its last valid state instead of being discarded"})
    batch: int = field(default=64, metadata={
        "help": "targets extended per MuJoCo batch (each one RRT iteration; 1: textbook sequential RRT)"})
    strategies: tuple[Any, ...] = field(default=(LowCostTargetsSettings(),), metadata={
        "help": "the departures from the paper's draw of targets, as strategy tables ([]: the paper's RRT)"})

    def validate(self) -> None:
        in_unit(self, "goal_bias")
        positive(self, "control_samples", "rebuild_ratio", "batch")
        nonnegative(self, "cost_weight", "nn_eps")


class RRT(FeasiblePlanner):
    """Kinodynamic RRT over state-cost space, best of k controls per extension."""

    Settings = RRTSettings
    bounded = False

    def __init__(self, ctx: SearchContext, settings: Any):
        self.ctx = ctx
        self.strategies: list[Strategy] = build(self, RRT_STRATEGIES, settings.strategies)
        self._states = [s for s in self.strategies if isinstance(s, TargetStates)]
        self._costs = [s for s in self.strategies if isinstance(s, TargetCosts)]
        super().__init__(ctx, settings)

    @property
    def iterations_per_call(self) -> int:
        return min(self.settings.batch, max(1, self.ctx.tree.n // 4), max(1, MAX_CALL_CANDIDATES // self.k))

    def tree_changed(self) -> None:
        p = self.ctx.problem
        sp = p.space
        s = self.settings
        self.wc = p.cost_weight if s.cost_weight is None else s.cost_weight
        self.k = p.controls.samples if s.control_samples is None else s.control_samples
        period = np.concatenate([np.where(sp.wrap, 2 * np.pi * np.sqrt(sp.weights), 0.0), [0.0]])
        self.sqw = np.sqrt(sp.weights)
        # Before the first solution (cbar = inf) the cost plays no part: the paper's P_inf is
        # the plain feasible problem, solved in state space. The state-cost metric applies
        # from the first bound on (the meta-planner calls tree_changed when the bound drops).
        self.sqwc = np.sqrt(self.wc) if self.bounded else 0.0
        # g(x): a lower bound on the cost of reaching x from the start (None: the problem has none)
        self.g = p.cost.from_start(self.ctx.tree.x[0])
        if not hasattr(self, "nn"):
            self.nn = NearestNeighbors(sp.dim + 1, period, rebuild_ratio=s.rebuild_ratio, eps=s.nn_eps)
        t = self.ctx.tree
        self.nn.reset(self._embed(t.x[: t.n], t.cost[: t.n]))
        self._near = NearestToGoal(self.ctx)  # goal bias over features
        for st in self.strategies:
            st.tree_changed()

    def _embed(self, x: np.ndarray, c: np.ndarray) -> np.ndarray:
        return np.concatenate([x * self.sqw, (self.sqwc * c)[:, None]], axis=1)

    def nodes_added(self, rows: np.ndarray) -> None:
        t = self.ctx.tree
        self.nn.add(self._embed(t.x[rows], t.cost[rows]))
        for st in self.strategies:
            st.nodes_added(rows)

    def _targets(self, m: int, bound: float) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """``m`` targets (states and costs): states uniform in the box (the paper's, unless a
        target-state strategy is active), a share ``goal_bias`` in the goal; costs uniform in
        [0, cbar] (before a first path: [0, the tree's highest cost]) except those a target-cost
        strategy claims. Third: for a goal over features before the first path, which targets
        are goal-biased (they go toward the goal, not to their drawn state); None otherwise."""
        ctx = self.ctx
        p, rng, t = ctx.problem, ctx.rng, ctx.tree
        sp = p.space
        states = [s for s in self._states if s.active(self.bounded)]
        targets = states[-1].sample(m, bound) if states else sp.sample(rng, m)
        biased = rng.uniform(size=m) < self.settings.goal_bias
        toward: np.ndarray | None = None
        if biased.any():
            if len(p.goal.state_columns) or self.bounded:
                targets[biased] = p.goal.sample(rng, int(biased.sum()), sp.lower, sp.upper)
            else:
                toward = biased
        cmax = bound if np.isfinite(bound) else float(t.cost[: t.n].max())
        tc = rng.uniform(0.0, cmax, size=m) if cmax > 0 else np.zeros(m)
        for s in self._costs:
            if s.active(self.bounded):
                s.propose(targets, np.flatnonzero(rng.uniform(size=m) < s.settings.share), tc)
        return targets, tc, toward

    def iterate(self, bound: float) -> np.ndarray:
        """``batch`` RRT iterations whose k candidate extensions each go to MuJoCo as one batch."""
        ctx = self.ctx
        p = ctx.problem
        sp = p.space
        t = ctx.tree
        rng = ctx.rng
        # a batch's new nodes cannot be parents within it: while the tree is small, batch less
        m = min(self.iterations_per_call, self.call_limit or self.settings.batch)
        k = self.k
        if np.isfinite(bound) != self.bounded:
            self.bounded = bool(np.isfinite(bound))
            self.tree_changed()
        targets, tc, toward = self._targets(m, bound)
        near, _ = self.nn.nearest(self._embed(targets, tc))
        if toward is not None:
            near[toward] = self._near.row()
        parents = np.repeat(near, k)
        controls = p.controls.sample(rng, m * k)
        steps = p.controls.sample_steps(rng, m * k)
        if self.settings.steer and p.steering is not None:
            u0, k0 = p.steering.steer(t.x[near], targets, p.dt, p.controls.max_steps)
            controls[::k], steps[::k] = u0, k0
        cand = ctx.extend(parents, bound, controls, steps, truncate=self.settings.truncate)
        if cand.rolled < m * k:  # the deadline passed: the targets it reached
            self.iterations_done = -(-cand.rolled // k)
        if not cand.ok.any():
            return np.empty(0, dtype=np.int64)
        ext = cand.ext
        tt = np.repeat(targets, k, axis=0)
        diff = sp.difference(ext.x, tt)
        d2 = np.einsum("bi,i,bi->b", diff, sp.weights, diff) + self.sqwc**2 * (ext.cost - np.repeat(tc, k)) ** 2
        if toward is not None:
            sel = np.repeat(toward, k) & cand.ok
            d2[sel] = self.ctx.goal_distance(ext.x[sel], ext.sites[sel])
        # an extension that reached the goal within the bound wins outright (cheapest first)
        goal_hit = cand.ok & ext.in_goal
        score = np.where(goal_hit, ext.cost - 1e300, d2)
        score[~cand.ok] = np.inf
        score = score.reshape(m, k)
        best = np.argmin(score, axis=1)
        has = np.isfinite(score[np.arange(m), best])
        which = (np.arange(m) * k + best)[has]
        rows = ctx.insert(cand, which)
        self.nodes_added(rows)
        return rows
