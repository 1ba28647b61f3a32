"""Kinodynamic RRT in state-cost space (the feasible subroutine of AO-RRT).

Each iteration samples a target z = (x, c), finds the nearest node under
d = sqrt(d_state^2 + w_c (c1 - c2)^2) (or, with ``nn_eps``, a node within (1 + nn_eps) times
the nearest one's distance: much cheaper on large trees, whose targets mostly lie far from every
node), rolls out k sampled controls/durations from it in one batch, and keeps the feasible
extension whose end lands nearest the target.

Once a first path bounds the cost by cbar, two sampling heuristics bias the search toward
low-cost paths (the paper's "other sampling heuristics"), where the problem gives a lower
bound g(x) on the cost of reaching x from the start (:meth:`aomj.cost.Cost.from_start`):
target states are drawn from the informed set g(x) + h(x) < cbar (``informed``), and a share
of targets (``low_cost_targets``) get a cost in [0, g(x)], so that their nearest node is the
cheapest way to get near x rather than one at a random cost level.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from aomj.nn import NearestNeighbors
from aomj.planners.base import FeasiblePlanner
from aomj.settings import in_unit, nonnegative, positive


@dataclass
class RRTSettings:
    """Kinodynamic RRT in state-cost space."""

    goal_bias: float = field(default=0.1, metadata={"help": "probability of sampling the target in the goal"})
    control_samples: int | None = field(default=None, metadata={
        "help": "controls tried per extension, best kept (default: the problem's controls.samples)"})
    cost_weight: float | None = field(default=None, metadata={
        "help": "w_c of the state-cost metric (default: the problem's metric.cost_weight)"})
    nn_eps: float = field(default=0.0, metadata={
        "help": "approximate nearest neighbours: the node chosen is within (1 + nn_eps) times the nearest "
                "node's distance (0 = exact). 0.3 cut the Python time per iteration of a 30-s run by a "
                "fifth to a third on dubins, the double integrator and the pendulum, which set it; kink ended higher"})
    rebuild_ratio: float = field(default=0.5, metadata={"help": "KD-tree rebuild when buffer > ratio * size"})
    steer: bool = field(default=True, metadata={
        "help": "when the problem has a steering function, make it one of the k candidates (as the paper "
                "does on its 2-D problems)"})
    truncate: bool = field(default=False, metadata={
        "help": "an extension that collides or leaves the bounds ends at its last valid state "
                "instead of being discarded"})
    batch: int = field(default=64, metadata={
        "help": "targets extended per MuJoCo batch (each one RRT iteration; 1 = textbook sequential RRT)"})
    informed: bool = field(default=True, metadata={
        "help": "once a path bounds the cost, draw target states only where g(x) + h(x) < cbar, g being "
                "the problem's lower bound on the cost from the start (from a straight-line heuristic; "
                "without one this does nothing)"})
    low_cost_targets: float = field(default=0.5, metadata={
        "help": "once a path bounds the cost, the probability that a target's cost is drawn from "
                "[0, g(x)], below every cost that reaches x, instead of [0, cbar]: its nearest node is "
                "then a cheap way to get near x (0 = the paper's draw; needs g as above)"})

    def validate(self) -> None:
        in_unit(self, "goal_bias", "low_cost_targets")
        positive(self, "control_samples", "rebuild_ratio", "batch")
        nonnegative(self, "cost_weight", "nn_eps")


class RRT(FeasiblePlanner):
    """Kinodynamic RRT over state-cost space, best of k controls per extension."""

    Settings = RRTSettings
    bounded = False

    @property
    def iterations_per_call(self) -> int:
        return min(self.settings.batch, max(1, self.ctx.tree.n // 4))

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

    def _informed(self, m: int, bound: float) -> np.ndarray:
        """``m`` target states drawn uniformly from the informed set {x : g(x) + h(x) < bound}
        (where a path through x could beat the bound), by rejection from the sampling box: each
        target takes the first of up to 8 draws that lands in the set, or its 8th draw (a tiny
        informed set costs no more than 8 draws a target). The draws after a target's first
        are made at once for every rejected target, so it is two vectorised rounds, not eight."""
        sp, h, rng = self.ctx.problem.space, self.ctx.problem.cost.h, self.ctx.rng

        g = self.g
        assert g is not None  # _informed runs only where the problem gives g

        def inside(x: np.ndarray) -> np.ndarray:
            return g(x) + h(x, np.zeros((len(x), 0))) < bound

        x = sp.sample(rng, m)
        redo = np.flatnonzero(~inside(x))
        if len(redo):
            more = sp.sample(rng, 7 * len(redo)).reshape(7, len(redo), sp.dim)
            ok = inside(more.reshape(-1, sp.dim)).reshape(7, len(redo))
            # the first accepted of the 7 further draws, else the last one
            pick = np.where(ok.any(axis=0), np.argmax(ok, axis=0), 6)
            x[redo] = more[pick, np.arange(len(redo))]
        return x

    def _embed(self, x: np.ndarray, c: np.ndarray) -> np.ndarray:
        return np.concatenate([x * self.sqw, (self.sqwc * c)[:, None]], axis=1)

    def nodes_added(self, rows: np.ndarray) -> None:
        t = self.ctx.tree
        self.nn.add(self._embed(t.x[rows], t.cost[rows]))

    def iterate(self, bound: float) -> np.ndarray:
        """``batch`` RRT iterations whose k candidate extensions each go to MuJoCo as one batch."""
        ctx = self.ctx
        p = ctx.problem
        sp = p.space
        rng = ctx.rng
        t = ctx.tree
        # a batch's new nodes cannot be parents within it: while the tree is small, batch less
        m = min(self.settings.batch, self.call_limit or self.settings.batch, max(1, t.n // 4))
        k = self.k
        if np.isfinite(bound) != self.bounded:
            self.bounded = bool(np.isfinite(bound))
            self.tree_changed()
        shaped = self.g is not None and self.bounded
        targets = self._informed(m, bound) if shaped and self.settings.informed else sp.sample(rng, m)
        biased = rng.uniform(size=m) < self.settings.goal_bias
        if biased.any():
            targets[biased] = p.goal.sample(rng, int(biased.sum()), sp.lower, sp.upper)
        cmax = bound if np.isfinite(bound) else float(t.cost[: t.n].max())
        tc = rng.uniform(0.0, cmax, size=m) if cmax > 0 else np.zeros(m)
        if shaped and self.settings.low_cost_targets > 0:
            assert self.g is not None
            low = rng.uniform(size=m) < self.settings.low_cost_targets
            tc[low] = rng.uniform(size=int(low.sum())) * self.g(targets[low])
        near, _ = self.nn.nearest(self._embed(targets, tc))
        parents = np.repeat(near, k)
        controls = p.controls.sample(rng, m * k)
        steps = p.controls.sample_steps(rng, m * k)
        if self.settings.steer and p.steering is not None:
            u0, k0 = p.steering.steer(t.x[near], targets, p.dt, p.controls.max_steps)
            controls[::k], steps[::k] = u0, k0
        cand = ctx.extend(parents, bound, controls, steps, truncate=self.settings.truncate)
        if not cand.ok.any():
            return np.empty(0, dtype=np.int64)
        ext = cand.ext
        tt = np.repeat(targets, k, axis=0)
        diff = sp.difference(ext.x, tt)
        d2 = np.einsum("bi,i,bi->b", diff, sp.weights, diff) + self.sqwc**2 * (ext.cost - np.repeat(tc, k)) ** 2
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
