"""The paper's comparison planners, on the same rollouts, metric and nearest-neighbour code as AO-x.

Registered at import (``aomj.planners.registry`` imports this module):

* ``m-rrt``, ``m-est``: M-x, rerun the feasible planner from scratch after each solution and
  keep the best path (RRT in plain state space). ``m-rrt-prune``, ``m-est-prune``: the same
  with every extension costlier than the best path so far rejected (M-x-Prune).
* ``rrt*``: RRT* (Karaman & Frazzoli 2010) with the problem's straight-line steering, for the
  kinematic problems only. Edges are collision-checked (and costed) by rolling them out.
* ``anytime-rrt``: Anytime RRT (Ferguson & Stentz 2006): repeated RRT runs, each under a cost
  bound (1 - epsilon_f) times the previous solution, nodes chosen by a weighted sum of
  distance and cost.
* ``sst``, ``sst*``: Stable Sparse RRT and SST* (Li, Littlefield & Bekris 2016): best-near
  selection, random-control propagation, witness-based sparsification with leaf pruning.

All of them return :class:`aomj.result.PlanResult` like :class:`aomj.planners.ao.MetaPlanner`,
honour the :class:`aomj.planners.ao.Budget`, return the best so far on KeyboardInterrupt and emit
events when someone listens.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from aomj.errors import PlannerError, SettingsError
from aomj.events import ExtensionsAdded, NodesPruned
from aomj.nn import NearestNeighbors
from aomj.planners.anytime import AnytimeSearch
from aomj.planners.base import Candidates
from aomj.planners.est import EST
from aomj.planners.registry import register, register_feasible
from aomj.planners.rrt import RRT
from aomj.problem import Problem
from aomj.settings import in_unit, positive
from aomj.trajectory import Trajectory


# ----------------------------------------------------------------------------------------------
# shared machinery


def problems_with_steering() -> list[str]:
    """Bundled problems whose spec has a [steering] table (read from the TOML, nothing compiled)."""
    import importlib.resources

    from aomj.problem import bundled_problems, tomllib

    root = importlib.resources.files("aomj.models")
    out = []
    for n in bundled_problems():
        try:
            if "steering" in tomllib.loads((root / f"{n}.toml").read_text("utf-8")):
                out.append(n)
        except (OSError, ValueError):  # pragma: no cover - a broken spec is reported by its loader
            pass
    return out


def _period(problem: Problem) -> np.ndarray:
    sp = problem.space
    return np.where(sp.wrap, 2 * np.pi * np.sqrt(sp.weights), 0.0)


class BaselinePlanner(AnytimeSearch):
    """A non-meta baseline in the shared anytime loop (:class:`aomj.planners.anytime.AnytimeSearch`):
    subclasses implement :meth:`setup` and :meth:`step`."""

    def reset_tree(self) -> None:
        """Start a fresh tree (restarting planners); the old nodes count as pruned."""
        ctx = self.ctx
        old = ctx.tree
        ctx.tree = self.new_tree()
        ctx.counters.pruned += old.n - 1
        if ctx.emit is not None and old.n > 1:
            ctx.emit(NodesPruned(ctx.iteration, time.perf_counter() - ctx.t0, old.uid[1: old.n].copy()))


def _factory(cls: type[BaselinePlanner], name: str) -> Any:
    def factory(problem: Problem, s: Any, rng: np.random.Generator, nthread: int | None) -> BaselinePlanner:
        return cls(problem, name, s, rng, nthread)

    return factory


# ----------------------------------------------------------------------------------------------
# RRT*


@dataclass
class RRTStarSettings:
    """RRT* with the problem's straight-line steering."""

    goal_bias: float = field(default=0.1, metadata={"help": "probability of sampling the target in the goal"})
    rewire_factor: float = field(default=1.1, metadata={
        "help": "gamma = rewire_factor * Karaman-Frazzoli's lower bound 2 (1 + 1/d)^(1/d) (mu(X)/zeta_d)^(1/d)"})
    rebuild_ratio: float = field(default=0.5, metadata={"help": "KD-tree rebuild when buffer > ratio * size"})

    def validate(self) -> None:
        in_unit(self, "goal_bias")
        positive(self, "rewire_factor", "rebuild_ratio")


class RRTStar(BaselinePlanner):
    """RRT*: nearest + steer, choose the cheapest feasible parent within the rewiring radius,
    rewire neighbours through the new node (cost changes flow down the subtree)."""

    build_on_improve = False
    land_tol = 1e-6

    def __init__(self, problem: Problem, name: str, settings: Any, rng: np.random.Generator,
                 nthread: int | None = None):
        if problem.steering is None:
            raise PlannerError(f"{name} needs a steering function, and problem {problem.name!r} has none "
                               f"(no [steering] table in its spec); bundled problems with one: "
                               f"{', '.join(problems_with_steering()) or 'none'}")
        super().__init__(problem, name, settings, rng, nthread)

    def setup(self) -> None:
        p = self.problem
        sp = p.space
        st = p.steering
        assert st is not None
        self.sqw = np.sqrt(sp.weights)
        self.nn = NearestNeighbors(sp.dim, _period(p), rebuild_ratio=self.settings.rebuild_ratio)
        self.nn.reset(self._embed(self.ctx.tree.x[:1]))
        self.children: list[list[int]] = [[]]
        self.max_steps = p.controls.max_steps
        self.eta = self.max_steps * p.dt * st.speed  # the extension length
        d = sp.dim
        mu = float(np.prod((sp.upper - sp.lower) * self.sqw))
        zeta = math.pi ** (d / 2) / math.gamma(d / 2 + 1)
        self.gamma = self.settings.rewire_factor * 2 * (1 + 1 / d) ** (1 / d) * (mu / zeta) ** (1 / d)
        self.goal_rows: list[int] = []
        self.rewires = 0

    def _embed(self, x: np.ndarray) -> np.ndarray:
        return x * self.sqw

    def radius(self, n: int) -> float:
        d = self.problem.space.dim
        if n < 2:
            return self.eta
        return min(self.gamma * (math.log(n) / n) ** (1 / d), self.eta)

    def steer(self, x_from: np.ndarray, x_to: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The problem's straight-line steering, with the speed lowered (never raised) so that
        a target within reach is hit exactly despite whole-step durations."""
        p = self.problem
        st = p.steering
        assert st is not None
        u, _ = st.steer(x_from, x_to, p.dt, self.max_steps)
        dist = np.linalg.norm(x_to[..., st.columns] - x_from[..., st.columns], axis=-1)
        reach = st.speed * p.dt
        k = np.clip(np.ceil(dist / reach - 1e-9), 1, self.max_steps).astype(np.int64)
        scale = np.where(k * reach >= dist, dist / np.maximum(k * reach, 1e-300), 1.0)
        return u * scale[:, None], k

    def step(self, limit: int | None) -> tuple[int, np.ndarray]:
        ctx = self.ctx
        p = self.problem
        sp = p.space
        t = ctx.tree
        rng = ctx.rng
        if rng.uniform() < self.settings.goal_bias:
            target = p.goal.sample(rng, 1, sp.lower, sp.upper)
        else:
            target = sp.sample(rng, 1)
        near_i, _ = self.nn.nearest(self._embed(target))
        nearest = int(near_i[0])
        u, k = self.steer(t.x[nearest][None], target)
        first = ctx.roll(np.array([nearest]), u, k)
        if not first.ok[0]:
            return 1, np.empty(0, dtype=np.int64)
        x_new = first.ext.x[0]
        if sp.distance(x_new, t.x[nearest]) < 1e-12:
            return 1, np.empty(0, dtype=np.int64)
        # choose the cheapest feasible parent within the radius
        n = t.n
        r = self.radius(n)
        dist = sp.distance(t.x[:n], x_new[None])
        near = np.flatnonzero(dist <= r)
        near = near[near != nearest]
        best_cand, best_j = first, 0
        if len(near):
            u2, k2 = self.steer(t.x[near], np.repeat(x_new[None], len(near), axis=0))
            cand = ctx.roll(near, u2, k2)
            landed = sp.distance(cand.ext.x, x_new[None]) <= self.land_tol
            good = np.flatnonzero(cand.ok & landed)
            if len(good):
                j = int(good[np.argmin(cand.ext.cost[good])])
                if cand.ext.cost[j] < first.ext.cost[0]:
                    best_cand, best_j = cand, j
        row = int(ctx.insert(best_cand, np.array([best_j]))[0])
        self.nn.add(self._embed(t.x[row][None]))
        self.children.append([])
        parent = int(t.parent[row])
        self.children[parent].append(row)
        changed = [np.array([row])]
        # rewire neighbours through the new node
        others = np.flatnonzero(dist <= r)
        others = others[others != parent]
        if len(others):
            anc = set(t.path_to(row).tolist())
            others = np.array([o for o in others.tolist() if o not in anc and dist[o] > 1e-12], dtype=np.int64)
        if len(others):
            src = np.full(len(others), row)
            u3, k3 = self.steer(np.repeat(t.x[row][None], len(others), axis=0), t.x[others])
            cand = ctx.roll(src, u3, k3)
            ext = cand.ext
            landed = sp.distance(ext.x, t.x[others]) <= self.land_tol
            done = []
            for j in np.flatnonzero(cand.ok & landed).tolist():
                o = int(others[j])
                if not ext.cost[j] < t.cost[o] - 1e-12:
                    continue
                changed.append(self._rewire(o, row, cand, j))
                done.append(j)
            if done and ctx.emit is not None:
                self._emit_rewired(row, others, cand, np.array(done))
        return 1, np.concatenate(changed)

    def _rewire(self, o: int, new_parent: int, cand: Candidates, j: int) -> np.ndarray:
        """Make ``new_parent`` the parent of ``o`` via candidate ``j``; returns the subtree rows."""
        ctx = self.ctx
        t = ctx.tree
        ext = cand.ext
        old_parent = int(t.parent[o])
        self.children[old_parent].remove(o)
        self.children[new_parent].append(o)
        delta = float(ext.cost[j] - t.cost[o])
        t.parent[o] = new_parent
        t.state[o] = ext.state[j]
        t.x[o] = ext.x[j]
        t.sites[o] = ext.sites[j]
        t.control[o] = cand.controls[j]
        t.steps[o] = ext.steps[j]
        sub = [o]
        stack = list(self.children[o])
        while stack:
            q = stack.pop()
            sub.append(q)
            stack.extend(self.children[q])
        rows = np.array(sub, dtype=np.int64)
        t.cost[rows] += delta
        t.cost[o] = ext.cost[j]
        self.rewires += 1
        return rows

    def _emit_rewired(self, parent: int, others: np.ndarray, cand: Candidates, js: np.ndarray) -> None:
        """The edges into the rewired nodes changed: retract the old edges (NodesPruned) and
        announce the new ones (ExtensionsAdded, same uids, new parent). Descendants' costs
        changed as well, which no event carries."""
        ctx = self.ctx
        assert ctx.emit is not None
        t = ctx.tree
        ext = cand.ext
        uids = t.uid[others[js]].copy()
        now = time.perf_counter() - ctx.t0
        ctx.emit(NodesPruned(ctx.iteration, now, uids))
        if ext.path is not None and ext.path_cost is not None:
            paths, pcost, lengths = ext.path[js], ext.path_cost[js], ext.steps[js].copy()
        else:
            paths = np.stack([np.repeat(t.x[[parent]], len(js), axis=0), ext.x[js]], axis=1)
            pcost = np.stack([np.repeat(t.cost[[parent]], len(js)), ext.cost[js]], axis=1)
            lengths = np.ones(len(js), dtype=np.int64)
        ctx.emit(ExtensionsAdded(ctx.iteration, now, uids, np.full(len(js), t.uid[parent]), ext.x[js].copy(),
                                 ext.cost[js].copy(), paths, pcost, lengths))

    def final_trajectory(self) -> tuple[Trajectory | None, float]:
        """Re-propagate the best path's edges in order from the start, so the returned states
        and cost are exactly what a replay gives (rewiring leaves descendants' stored states a
        round-off away from their new ancestors' rollouts)."""
        if self.best_row < 0:
            return None, math.inf
        p = self.problem
        t = self.ctx.tree
        goal = np.flatnonzero(p.goal.contains(t.x[: t.n], t.sites[: t.n]))
        total = t.cost[goal] + p.cost.phi(t.x[goal])
        for row in goal[np.argsort(total, kind="stable")][:5].tolist():
            traj = self._rebuild(t.path_to(int(row)))
            if traj is not None:
                return traj, traj.cost
        return None, math.inf  # pragma: no cover - no re-propagated path stayed feasible

    def _rebuild(self, path: np.ndarray) -> Trajectory | None:
        p = self.problem
        t = self.ctx.tree
        prop = self.ctx.propagator
        r = path[1:]
        state, cost = t.state[0].copy(), 0.0
        states = np.empty((len(r), p.nstate))
        costs = np.empty(len(r))
        x, sites = t.x[0], t.sites[0]
        for i, row in enumerate(r.tolist()):
            ext = prop.propagate(state[None], np.array([cost]), t.control[[row]], t.steps[[row]])
            if not ext.feasible[0]:
                return None
            state, cost, x, sites = ext.state[0], float(ext.cost[0]), ext.x[0], ext.sites[0]
            states[i], costs[i] = state, cost
        if not p.goal.contains(x, sites):
            return None
        total = cost + float(p.cost.phi(x[None])[0])
        return Trajectory(
            problem=p.name, spec=str(p.spec_path), digest=p.digest, start_state=t.state[0].copy(),
            controls=t.control[r].copy(), steps=t.steps[r].copy(), states=states, costs=costs, cost=total,
            timestep=p.dt, meta={"planner": self.name, "seed": self.seed},
        )


# ----------------------------------------------------------------------------------------------
# Anytime RRT


@dataclass
class AnytimeRRTSettings:
    """Anytime RRT (Ferguson & Stentz 2006) with random-control extensions."""

    epsilon_f: float = field(default=0.01, metadata={
        "help": "each run's cost bound is (1 - epsilon_f) times the previous solution's cost"})
    delta_d: float = field(default=0.1, metadata={"help": "decrease of the distance weight d_b per run"})
    delta_c: float = field(default=0.1, metadata={"help": "increase of the cost weight c_b per run"})
    k_nearest: int = field(default=5, metadata={
        "help": "best-scoring nodes tried in order until one extends under the bound"})
    goal_bias: float = field(default=0.1, metadata={"help": "probability of sampling the target in the goal"})
    control_samples: int | None = field(default=None, metadata={
        "help": "controls tried per extension, the one ending nearest the target kept "
                "(default: the problem's controls.samples)"})
    target_tries: int = field(default=100, metadata={
        "help": "samples drawn per target to find one whose heuristic fits under the bound"})

    def validate(self) -> None:
        in_unit(self, "epsilon_f", "delta_d", "delta_c", "goal_bias")
        positive(self, "k_nearest", "control_samples", "target_tries")


class AnytimeRRT(BaselinePlanner):
    """Repeated RRT runs under a shrinking cost bound; node selection by
    d_b * d(q, target) + c_b * (g(q) + d(q, target)) over all nodes (brute force)."""

    def setup(self) -> None:
        s = self.settings
        p = self.problem
        self.k = p.controls.samples if s.control_samples is None else s.control_samples
        self.bound = math.inf
        self.d_b, self.c_b = 1.0, 0.0
        self.runs = 1
        h = p.cost.heuristic
        self.reject = h is not None and not getattr(h, "use_sites", False)

    def current_bound(self) -> float:
        return self.bound

    def improved(self, time_s: float) -> str | None:
        s = self.settings
        self.bound = (1.0 - s.epsilon_f) * self.best
        self.d_b = max(self.d_b - s.delta_d, 0.0)
        self.c_b = min(self.c_b + s.delta_c, 1.0)
        self.runs += 1
        self.reset_tree()
        return None

    def _target(self) -> np.ndarray:
        ctx = self.ctx
        p = self.problem
        sp = p.space
        rng = ctx.rng
        if rng.uniform() < self.settings.goal_bias:
            return p.goal.sample(rng, 1, sp.lower, sp.upper)[0]
        x = sp.sample(rng, 1)
        if self.reject and math.isfinite(self.bound):
            nos = np.zeros((1, p.nfeatures))
            for _ in range(self.settings.target_tries - 1):
                if p.cost.h(x, nos)[0] <= self.bound:
                    break
                x = sp.sample(rng, 1)
        return x[0]

    def step(self, limit: int | None) -> tuple[int, np.ndarray]:
        ctx = self.ctx
        p = self.problem
        sp = p.space
        t = ctx.tree
        n = t.n
        target = self._target()
        dist = sp.distance(t.x[:n], target[None])
        score = (self.d_b + self.c_b) * dist + self.c_b * t.cost[:n]
        kk = min(self.settings.k_nearest, n)
        order = np.argpartition(score, kk - 1)[:kk] if kk < n else np.arange(n)
        order = order[np.argsort(score[order], kind="stable")]
        for q in order.tolist():
            cand = ctx.extend(np.full(self.k, q), self.bound)
            if not cand.ok.any():
                if ctx.out_of_time():
                    break
                continue
            ext = cand.ext
            d = sp.distance(ext.x, target[None])
            sc = np.where(cand.ok & ext.in_goal, ext.cost - 1e300, d)
            sc[~cand.ok] = np.inf
            rows = ctx.insert(cand, np.array([int(np.argmin(sc))]))
            return 1, rows
        return 1, np.empty(0, dtype=np.int64)


# ----------------------------------------------------------------------------------------------
# SST / SST*


@dataclass
class SSTSettings:
    """Stable Sparse RRT (Li, Littlefield & Bekris 2016)."""

    selection_radius: float | None = field(default=None, metadata={
        "help": "delta_BN of best-near selection (default: the problem's sst.selection_radius, else 0.1)"})
    witness_radius: float | None = field(default=None, metadata={
        "help": "delta_s of the witness set (default: the problem's sst.witness_radius, else 0.03)"})
    goal_bias: float = field(default=0.1, metadata={"help": "probability of sampling the selection target in the goal"})
    batch: int = field(default=4, metadata={
        "help": "selections propagated per MuJoCo batch (each one SST iteration; 1 = textbook sequential)"})
    rebuild_ratio: float = field(default=0.5, metadata={"help": "witness KD-tree rebuild when buffer > ratio * size"})

    def validate(self) -> None:
        positive(self, "selection_radius", "witness_radius", "batch", "rebuild_ratio")
        in_unit(self, "goal_bias")


@dataclass
class SSTStarSettings(SSTSettings):
    """SST*: SST in epochs with radii shrinking by xi and epochs growing (Li et al. 2016)."""

    xi: float = field(default=0.5, metadata={"help": "radius shrink factor per epoch, in (0, 1)"})
    initial_iterations: int = field(default=1000, metadata={
        "help": "K: iterations of the first epoch; epoch j lasts (1 + log j) xi^-(d+l+1)j K"})

    def validate(self) -> None:
        super().validate()
        positive(self, "initial_iterations")
        if not 0.0 < self.xi < 1.0:
            raise SettingsError(f"setting 'xi' of {type(self).__name__} must be in (0, 1), got {self.xi!r}")


_SELECT_PAIRS = 1 << 20  # (target, node) distances SST's best-near selection computes at once
_SST_CALL = 256  # selections a call makes at most (each new node is checked against its witness in Python)


class SST(BaselinePlanner):
    """SST: best-near selection among active nodes, one random control and duration, and a
    witness set that keeps the cheapest node per witness ball; dominated leaves are pruned."""

    def setup(self) -> None:
        s = self.settings
        p = self.problem
        spec = p.spec.get("sst", {}) if isinstance(p.spec.get("sst", {}), dict) else {}
        self.delta_bn = float(s.selection_radius if s.selection_radius is not None
                              else spec.get("selection_radius", 0.1))
        self.delta_s = float(s.witness_radius if s.witness_radius is not None
                             else spec.get("witness_radius", 0.03))
        sp = p.space
        self.sqw = np.sqrt(sp.weights)
        self.wit = NearestNeighbors(sp.dim, _period(p), rebuild_ratio=s.rebuild_ratio)
        t = self.ctx.tree
        self.wit.reset(self._embed(t.x[:1]))
        self.wit_x = t.x[:1].copy()
        self.wit_rep = np.zeros(1, dtype=np.int64)
        self.active = np.zeros(1024, dtype=bool)
        self.alive = np.zeros(1024, dtype=bool)
        self.nchild = np.zeros(1024, dtype=np.int64)
        self.active[0] = self.alive[0] = True
        self.live = 1

    def _embed(self, x: np.ndarray) -> np.ndarray:
        return x * self.sqw

    def node_count(self) -> int:
        return self.live

    def _ensure(self, n: int) -> None:
        if n > len(self.active):
            cap = max(n, 2 * len(self.active))
            for name in ("active", "alive", "nchild"):
                old = getattr(self, name)
                new = np.zeros(cap, dtype=old.dtype)
                new[: len(old)] = old
                setattr(self, name, new)

    def _select(self, targets: np.ndarray) -> np.ndarray:
        t = self.ctx.tree
        sp = self.problem.space
        act = np.flatnonzero(self.active[: t.n])
        out = np.empty(len(targets), dtype=np.int64)
        rows = max(1, _SELECT_PAIRS // len(act))  # targets a slice: its (m, A) distances stay small
        for a in range(0, len(targets), rows):
            tg = targets[a: a + rows]
            d = sp.distance(t.x[act][None, :, :], tg[:, None, :])  # (m, A)
            within = d <= self.delta_bn
            cost = np.where(within, t.cost[act][None, :], np.inf)
            best = np.argmin(cost, axis=1)
            nearest = np.argmin(d, axis=1)
            has = within.any(axis=1)
            out[a: a + rows] = act[np.where(has, best, nearest)]
        return out

    def step(self, limit: int | None) -> tuple[int, np.ndarray]:
        ctx = self.ctx
        p = self.problem
        sp = p.space
        rng = ctx.rng
        m = min(self.settings.batch, _SST_CALL)
        if limit is not None:
            m = min(m, limit)
        targets = sp.sample(rng, m)
        biased = rng.uniform(size=m) < self.settings.goal_bias
        if biased.any():
            targets[biased] = p.goal.sample(rng, int(biased.sum()), sp.lower, sp.upper)
        sel = self._select(targets)
        cand = ctx.extend(sel, np.inf)
        added: list[int] = []
        for j in np.flatnonzero(cand.ok).tolist():
            r = self._add_if_locally_best(cand, j)
            if r >= 0:
                added.append(r)
        return cand.rolled, np.array(added, dtype=np.int64)

    def _add_if_locally_best(self, cand: Candidates, j: int) -> int:
        ctx = self.ctx
        t = ctx.tree
        ext = cand.ext
        x_new = ext.x[j]
        wi, wd = self.wit.nearest(self._embed(x_new[None]))
        w = int(wi[0])
        if wd[0] > self.delta_s:
            self.wit.add(self._embed(x_new[None]))
            self.wit_x = np.concatenate([self.wit_x, x_new[None]])
            self.wit_rep = np.concatenate([self.wit_rep, [-1]])
            w = len(self.wit_rep) - 1
        peer = int(self.wit_rep[w])
        if peer >= 0 and not ext.cost[j] < t.cost[peer]:
            return -1
        parent = int(cand.parents[j])
        if not self.alive[parent]:  # pruned earlier in this batch
            return -1
        row = int(ctx.insert(cand, np.array([j]))[0])
        self._ensure(t.n)
        self.active[row] = self.alive[row] = True
        self.nchild[parent] += 1
        self.live += 1
        self.wit_rep[w] = row
        if peer >= 0:
            self.active[peer] = False
            removed = []
            while peer > 0 and self.nchild[peer] == 0 and not self.active[peer] and self.alive[peer]:
                self.alive[peer] = False
                removed.append(peer)
                par = int(t.parent[peer])
                self.nchild[par] -= 1
                peer = par
            if removed:
                self.live -= len(removed)
                ctx.counters.pruned += len(removed)
                if ctx.emit is not None:
                    ctx.emit(NodesPruned(ctx.iteration, time.perf_counter() - ctx.t0, t.uid[removed].copy()))
        return row


class SSTStar(SST):
    """SST* (Li et al. 2016): SST epochs; after epoch j the radii shrink by xi and epoch j+1
    lasts (1 + log j) xi^-(d+l+1)j K iterations."""

    def setup(self) -> None:
        super().setup()
        self.epoch = 0
        self.epoch_left = self.settings.initial_iterations

    def step(self, limit: int | None) -> tuple[int, np.ndarray]:
        done, rows = super().step(limit)
        self.epoch_left -= done
        if self.epoch_left <= 0:
            s = self.settings
            p = self.problem
            self.epoch += 1
            j = self.epoch
            self.delta_s *= s.xi
            self.delta_bn *= s.xi
            dim = p.space.dim + p.controls.dim + 1
            self.epoch_left = int(math.ceil((1 + math.log(j)) * s.xi ** (-dim * j) * s.initial_iterations))
        return done, rows


# ----------------------------------------------------------------------------------------------
# registration

# M-x: the paper's feasible planners (no strategies, the paper's sampling), in the same batches as AO-x
_PAPER_RRT = {"strategies": ()}
_PAPER_EST = {"strategies": (), "cell_power": 0.0, "min_grids": 1, "picks": 1, "cost_axis": "cost"}
register_feasible("m-rrt", RRT, "M-RRT: rerun kinodynamic RRT (state-space metric) from scratch after each "
                  "solution, keep the best path", restart=True, bounded=False, prune=False, cost_weight=0.0,
                  **_PAPER_RRT)
register_feasible("m-rrt-prune", RRT, "M-RRT-Prune: M-RRT that rejects extensions costlier than the best path",
                  restart=True, bounded=True, prune=True, cost_weight=0.0, **_PAPER_RRT)
register_feasible("m-est", EST, "M-EST: rerun kinodynamic EST from scratch after each solution, keep the best path",
                  restart=True, bounded=False, prune=False, **_PAPER_EST)
register_feasible("m-est-prune", EST, "M-EST-Prune: M-EST that rejects extensions costlier than the best path",
                  restart=True, bounded=True, prune=True, **_PAPER_EST)
register("rrt*", "RRT* with straight-line steering and rewiring (kinematic problems: kink, bugtrap, box)",
         RRTStarSettings, _factory(RRTStar, "rrt*"))
register("anytime-rrt", "Anytime RRT (Ferguson & Stentz): RRT reruns under a shrinking cost bound",
         AnytimeRRTSettings, _factory(AnytimeRRT, "anytime-rrt"))
register("sst", "Stable Sparse RRT: best-near selection, random controls, witness-set sparsification",
         SSTSettings, _factory(SST, "sst"))
register("sst*", "SST*: SST with selection and witness radii shrinking over epochs",
         SSTStarSettings, _factory(SSTStar, "sst*"))
