"""Kinodynamic EST in state-cost space (the feasible subroutine of AO-EST), the paper's loop.

Density comes from grids over random 3-D projections of the state-cost space scaled to
[0, 1]^(n+1): C(n+1, 3) grids of cell size h = 0.1 (but at least ``min_grids``, 8 by default:
in the paper's low-dimensional problems the formula gives a single grid, and several randomly
rotated grids estimate density much better). Each iteration draws ``candidates`` sources over
occupied cells, one random control each, and keeps a feasible extension with probability
proportional to 1 / (N(x_t) + 1)^2, N counting the nodes that share x_t's cells.

Scalar settings where the defaults depart from the paper, each with the paper's value:

* ``cell_power`` (1; paper 0): a source's cell is drawn with probability proportional to
  N(cell)^-cell_power; 1 is OMPL's EST weighting, which draws sparse cells (a narrow passage,
  a frontier) more often, 0 the paper's uniform draw over occupied cells.
* ``min_grids`` (8; paper 1): the floor on the number of grids.
* ``picks`` (5; paper 1): the feasible candidates an iteration keeps, drawn without
  replacement by the same weights (the other feasible rollouts are paid for already).
* ``cost_axis`` ("f"; paper "cost"): once a path bounds the cost, the grids' cost coordinate
  is c + h(x) scaled from the root's c + h to the bound, instead of c / bound, so that the
  cells tell apart nodes that differ by a few percent of the bound.
* ``batch`` (8; paper 1): iterations whose candidates go to MuJoCo as one batch; densities
  count a batch's new nodes from the next batch on.

Everything else that departs from the paper is a strategy (``strategies``; see
:mod:`aomj.planners.strategies`): the draw of sources (``tournament`` and, until the first
path, ``goal_bias``, both on by default; ``cost_levels``, ``goal_tournament``,
``energy_tournament``), of controls (``reuse_control``, ``cell_controls``;
``lookahead_controls`` sets durations as well) and where an extension starts
(``split_edges``). ``strategies = []`` with ``cell_power = 0, min_grids = 1, picks = 1,
cost_axis = "cost", batch = 1`` is exactly the paper's EST (and the meta-planner's
``quantum = false`` its bound).
"""

from __future__ import annotations

from array import array
from dataclasses import dataclass, field
from functools import partial
from itertools import repeat
from math import comb
from typing import Any

import numpy as np

from aomj.planners.base import MAX_CALL_CANDIDATES, Candidates, FeasiblePlanner, SearchContext
from aomj.planners.strategies import EST_STRATEGIES
from aomj.planners.strategies.base import (ControlProposal, SourceProposal, SourceRanking, StartProposal, Strategy,
                                           build, claims)
from aomj.planners.strategies.goal_bias import GoalBiasSettings
from aomj.planners.strategies.tournament import TournamentSettings
from aomj.settings import nonnegative, one_of, positive

_PRIMES = np.array([73856093, 19349663, 83492791, 2654435761, 97531], dtype=np.int64)
_KEY_ROWS = 8192  # rows whose cell keys are computed at once (see EST._keys)


@dataclass
class ESTSettings:
    """Kinodynamic EST with projected-grid density estimates."""

    STRATEGIES = EST_STRATEGIES

    grid_size: float = field(default=0.1, metadata={"help": "cell size h in the scaled space"})
    projection_dim: int = field(default=3, metadata={"help": "dimension k of each random projection"})
    grids: int | None = field(default=None, metadata={
        "help": "number of grids (default C(n+1, k), at least min_grids, at most max_grids)"})
    min_grids: int = field(default=8, metadata={"help": "floor on the default number of grids (1: the paper's C(n+1, k))"})
    max_grids: int = field(default=64, metadata={"help": "cap on the number of grids in high dimension"})
    candidates: int = field(default=10, metadata={"help": "candidate extensions per iteration"})
    cell_power: float = field(default=1.0, metadata={
        "help": "a source's cell is drawn with probability proportional to N(cell)^-cell_power (0: the paper's uniform draw)"})
    picks: int = field(default=5, metadata={
        "help": "feasible candidates an iteration keeps at most, drawn without replacement by 1 / (N + 1)^2 (1: the paper's)"})
    cost_axis: str = field(default="f", metadata={
        "help": "the grids' cost coordinate once bounded: 'f' = c + h(x) over [f of the root, bound], 'cost' = the paper's c / bound"})
    batch: int = field(default=8, metadata={
        "help": "EST iterations whose candidates go to MuJoCo as one batch (1: textbook sequential EST)"})
    truncate: bool = field(default=False, metadata={
        "help": "a candidate that collides or leaves the bounds ends at its last valid state instead of being discarded"})
    strategies: tuple[Any, ...] = field(default=(TournamentSettings(), GoalBiasSettings(until_first=True)), metadata={
        "help": "the departures from the paper's draws, as strategy tables ([]: the paper's EST)"})

    def validate(self) -> None:
        positive(self, "grid_size", "projection_dim", "grids", "min_grids", "candidates", "max_grids", "batch", "picks")
        nonnegative(self, "cell_power")
        one_of(self, "cost_axis", ("cost", "f"))


def race_picks(rng: np.random.Generator, ok: np.ndarray, w: np.ndarray, goal_hit: np.ndarray, cost: np.ndarray,
               k: int) -> np.ndarray:
    """Per iteration (a row of the (m, n) candidate arrays), up to ``k`` of its ``ok`` candidates
    drawn without replacement with probability proportional to ``w``; a row with a ``goal_hit``
    keeps its cheapest one alone. Returns flat candidate indices.

    The draw is an exponential race (Efraimidis and Spirakis): each candidate's Exp(1) variate
    divided by its weight, the k smallest win, which is the same as drawing k times in a row
    proportionally to the weights of those not yet drawn."""
    m, n = ok.shape
    race = np.full((m, n), np.inf)
    e = rng.exponential(size=(m, n))
    race[ok] = e[ok] / w[ok]
    at_goal = goal_hit.any(axis=1)
    if at_goal.any():
        race[at_goal] = np.inf
        g = np.flatnonzero(at_goal)
        race[g, np.argmin(np.where(goal_hit[g], cost[g], np.inf), axis=1)] = 0.0
    order = np.argsort(race, axis=1, kind="stable")[:, :k]
    won = np.isfinite(np.take_along_axis(race, order, axis=1))
    return (np.arange(m)[:, None] * n + order)[won]


class EST(FeasiblePlanner):
    """Kinodynamic EST over state-cost space: the paper's loop over its strategies."""

    Settings = ESTSettings
    cscale: float  # the cost scale of the grids' cost axis, set at each recount (iterate)

    def __init__(self, ctx: SearchContext, settings: Any):
        self.ctx = ctx
        self.strategies: list[Strategy] = build(self, EST_STRATEGIES, settings.strategies)
        self._rankers = [s for s in self.strategies if isinstance(s, SourceRanking)]
        self._sourcers = [s for s in self.strategies if isinstance(s, SourceProposal)]
        self._controllers = [s for s in self.strategies if isinstance(s, ControlProposal)]
        self._starters = [s for s in self.strategies if isinstance(s, StartProposal)]
        super().__init__(ctx, settings)

    @property
    def iterations_per_call(self) -> int:
        s = self.settings
        return max(1, min(s.batch, MAX_CALL_CANDIDATES // s.candidates))

    def tree_changed(self) -> None:
        ctx = self.ctx
        s = self.settings
        sp = ctx.problem.space
        d = sp.dim + 1
        k = min(s.projection_dim, d)
        if not hasattr(self, "proj"):
            g = s.grids if s.grids is not None else min(max(comb(d, k), s.min_grids), s.max_grids)
            # random orthonormal k-dim projections (rows of a random rotation)
            mats = []
            for _ in range(g):
                q, _ = np.linalg.qr(ctx.rng.standard_normal((d, d)))
                mats.append(q[:k])
            self.proj = np.stack(mats)  # (G, k, d)
            self.k = k
            # all grids' cell coordinates of z in one product: z @ _flat -> (N, G * k)
            self._flat = np.ascontiguousarray(self.proj.reshape(g * k, d).T / s.grid_size)
            self._f_axis = False  # cost_axis = "f" and a finite bound: set at each recount
            # the root's c + h: the lowest of any node where h is consistent (the root never changes)
            self._f_root = float(ctx.f(np.zeros(1, dtype=np.int64))[0])
        # recounted at the next iterate, at that call's cost scale: after a new best path the
        # tree is pruned and the bound drops together, so one recount serves both
        self._stale = True
        for st in self.strategies:
            st.tree_changed()

    def _cost_scale(self, bound: float) -> float:
        t = self.ctx.tree
        if np.isfinite(bound):
            return max(bound, 1e-12)
        return max(float(t.cost[: t.n].max()) * 2.0, 1e-9) if t.n else 1.0

    def _keys(self, x: np.ndarray, c: np.ndarray, sites: np.ndarray, f: np.ndarray | None = None) -> np.ndarray:
        """Cell keys (N, G) of state-cost points: per grid, the hashed cell coordinates times G
        plus the grid's index, so keys of different grids never coincide.

        The cost axis is c / the cost scale, or with ``cost_axis = "f"`` under a bound,
        (c + h(x) - f_root) / (bound - f_root); ``f``: c + h(x) where the caller has it."""
        G = len(self.proj)
        if len(x) > _KEY_ROWS:
            # a recount of a large tree, in slices: the cell coordinates of all grids take
            # 3 x 8 G k bytes a row while they are computed
            out = np.empty((len(x), G), dtype=np.int64)
            for a in range(0, len(x), _KEY_ROWS):
                b = a + _KEY_ROWS
                out[a:b] = self._keys(x[a:b], c[a:b], sites[a:b], None if f is None else f[a:b])
            return out
        sp = self.ctx.problem.space
        z = np.empty((len(x), sp.dim + 1))
        z[:, :-1] = sp.scale(x)
        if self._f_axis:
            if f is None:
                f = c + self.ctx.heuristic(x, sites)
            np.divide(f - self._f_root, max(self.cscale - self._f_root, 1e-12), out=z[:, -1])
        else:
            np.divide(c, self.cscale, out=z[:, -1])
        cells = np.floor(z @ self._flat).astype(np.int64).reshape(len(x), G, self.k)
        return (cells @ _PRIMES[: self.k]) * G + np.arange(G)

    def _rebuild(self) -> None:
        """Recount every grid from the tree (after pruning or a cost rescale), vectorised per
        grid: Python work is per occupied cell, not per node.

        All grids' cells share one numbering, from 1 (id 0 is the empty cell, count 0):
        ``cell`` maps a key to its id, ``cnt[id]`` is the cell's node count, ``grid_of[id]`` its
        grid and ``members[id]`` its node rows in insertion order. A grid of cell size 0.1 over
        a 3-D projection of [0, 1]^(n+1) has at most a few thousand cells however many nodes
        there are, so drawing a cell works on the whole count
        array (:meth:`_draw_sources`) and an insertion only counts."""
        t = self.ctx.tree
        keys = self._keys(t.x[: t.n], t.cost[: t.n], t.sites[: t.n])
        ng = keys.shape[1]
        self.cell: dict[int, int] = {}
        # node rows per cell as int64 arrays: 8 bytes a member, where a list holds a pointer to
        # an int object of its own (36 bytes) for every row it got from numpy
        self.members: list[array[int]] = [array("q")]
        cnts, grids = [np.zeros(1, dtype=np.int64)], [np.full(1, -1, dtype=np.int64)]
        for g in range(ng):
            order = np.argsort(keys[:, g], kind="stable")
            cells, starts, counts = np.unique(keys[order, g], return_index=True, return_counts=True)
            first = len(self.members)
            self.cell.update(zip(cells.tolist(), range(first, first + len(cells))))
            # each cell's rows, sliced from the sorted rows' bytes (np.split makes a view a cell)
            raw, at = order.astype(np.int64).tobytes(), (np.append(starts, len(order)) * 8).tolist()
            self.members.extend(array("q", raw[a:b]) for a, b in zip(at[:-1], at[1:]))
            cnts.append(counts.astype(np.int64))
            grids.append(np.full(len(cells), g, dtype=np.int64))
        self._ncell = len(self.members)
        self.cnt = np.concatenate(cnts)  # grown by _insert, doubling, when new cells come
        self.grid_of = np.concatenate(grids)

    def _cell_ids(self, keys: np.ndarray, default: int) -> np.ndarray:
        """The ids of cell keys (any shape, flattened), ``default`` for keys with no cell."""
        flat = keys.ravel().tolist()
        return np.fromiter(map(self.cell.get, flat, repeat(default, len(flat))), dtype=np.int64, count=len(flat))

    def _insert(self, rows: np.ndarray, keys: np.ndarray) -> None:
        """Count ``rows`` (their keys ``(len(rows), G)``) into their cells, creating the cells
        that are new (numbered in the order the rows and grids first reach them)."""
        G = keys.shape[1]
        flat = keys.ravel()
        ids = self._cell_ids(flat, -1)
        new = ids < 0
        if new.any():
            nk = flat[new]
            uk, first, inv = np.unique(nk, return_index=True, return_inverse=True)
            by_first = np.argsort(first, kind="stable")  # first reached, first numbered
            rank = np.empty(len(uk), dtype=np.int64)
            rank[by_first] = np.arange(len(uk))
            start = self._ncell
            ids[new] = start + rank[inv.reshape(-1)]
            n_new = len(uk)
            end = start + n_new
            if end > len(self.cnt):
                cap = max(2 * len(self.cnt), end)
                self.cnt = np.concatenate([self.cnt, np.zeros(cap - len(self.cnt), dtype=np.int64)])
                self.grid_of = np.concatenate([self.grid_of, np.full(cap - len(self.grid_of), -1, dtype=np.int64)])
            self.cell.update(zip(uk[by_first].tolist(), range(start, end)))
            self.grid_of[start:end] = np.flatnonzero(new)[first[by_first]] % G  # a key's column is its grid
            self.members.extend(array("q") for _ in range(n_new))
            self._ncell = end
        np.add.at(self.cnt, ids, 1)
        members = self.members
        for cid, r in zip(ids.tolist(), np.repeat(rows, G).tolist()):
            members[cid].append(r)

    def density(self, keys: np.ndarray) -> np.ndarray:
        """N(x): nodes sharing a cell with each point, summed over grids."""
        return self.cnt[self._cell_ids(keys, 0)].reshape(keys.shape).sum(axis=1).astype(float)

    def nodes_added(self, rows: np.ndarray) -> None:
        t = self.ctx.tree
        self._insert(rows, self._keys(t.x[rows], t.cost[rows], t.sites[rows]))
        for st in self.strategies:
            st.nodes_added(rows)

    def _draw_sources(self, k: int) -> np.ndarray:
        """``k`` source rows: each from a random grid's occupied cell, drawn with probability
        proportional to N(cell)^-cell_power (uniformly for 0), and a node drawn uniformly within
        that cell.

        A grid uniform, then a cell in proportion to its weight within the grid, is a cell in
        proportion to its weight over the grid's total weight, drawn from all grids' cells at
        once: one cumulative sum over the count array (a few thousand cells) and a bisection."""
        rng = self.ctx.rng
        G = len(self.proj)
        n = self._ncell
        cnt = self.cnt[1:n]
        p = self.settings.cell_power
        gof = self.grid_of[1:n]
        if p == 0:
            w = np.ones(len(cnt))
        elif p == 1:
            w = 1.0 / cnt
        else:  # relative to the grid's sparsest cell, so that a large power cannot underflow to all zeros
            least = np.full(G, np.iinfo(np.int64).max)
            np.minimum.at(least, gof, cnt)
            w = (cnt / least[gof]) ** -p
        w /= np.bincount(gof, weights=w, minlength=G)[gof]
        cum = np.cumsum(w)
        # each grid's weights sum to 1, so the total is G (up to rounding: clip the last index)
        cells = np.minimum(np.searchsorted(cum, rng.random(k) * cum[-1], side="right"), n - 2) + 1
        node_pick = (rng.random(k) * self.cnt[cells]).astype(np.int64)
        members = self.members
        return np.fromiter(map(lambda c, i: members[c][i], cells.tolist(), node_pick.tolist()),
                           dtype=np.int64, count=k)

    # -- the stages of an iteration ----------------------------------------------------------
    def _sources(self, k: int, bounded: bool) -> np.ndarray:
        """``k`` sources: the grid draw (the paper's; ranked by a source ranking where one is
        active), except for those a source proposal claims."""
        props = [p for p in self._sourcers if p.active(bounded)]
        owner = claims(self.ctx.rng, [p.settings.share for p in props], k)
        drawn = np.ones(k, dtype=bool) if owner is None else owner < 0
        src = np.empty(k, dtype=np.int64)
        nd = int(drawn.sum())
        if nd:
            draw = self._draw_sources
            for r in self._rankers:
                if r.active(bounded):
                    draw = partial(r.rank, draw)
            src[drawn] = draw(nd)
        if owner is not None:
            for i, p in enumerate(props):
                mine = owner == i
                if mine.any():
                    src[mine] = p.propose(int(mine.sum()))
        return src

    def _controls(self, src: np.ndarray, bounded: bool) -> tuple[np.ndarray | None, np.ndarray | None]:
        """The candidates' controls and durations: uniform (the paper's; drawn by extend when
        no control proposal is active, the durations unless one sets them), with each active
        proposal's claims overwritten in order."""
        props = [p for p in self._controllers if p.active(bounded)]
        if not props:
            return None, None
        rng = self.ctx.rng
        cs = self.ctx.problem.controls
        controls = cs.sample(rng, len(src))
        steps = cs.sample_steps(rng, len(src)) if any(p.sets_steps for p in props) else None
        for p in props:
            claimed = np.flatnonzero(rng.uniform(size=len(src)) < p.settings.share)
            if p.sets_steps:
                p.propose_steps(src, claimed, controls, steps)
            else:
                p.propose(src, claimed, controls)
        return controls, steps

    def _starts(self, src: np.ndarray, bound: float) -> np.ndarray:
        """Where the candidates start: at their sources (the paper's), unless a start proposal
        moves the ones it claims."""
        rng = self.ctx.rng
        for p in self._starters:
            if p.active(bool(np.isfinite(bound))):
                src = p.propose(src, np.flatnonzero(rng.uniform(size=len(src)) < p.settings.share), bound)
        return src

    def iterate(self, bound: float) -> np.ndarray:
        """``batch`` EST iterations; their candidates go to MuJoCo as one batch. Densities are
        those of the tree before the batch (nodes added by the batch count from the next). A
        batch of more than ``MAX_CALL_CANDIDATES`` candidates (one huge iteration) is drawn and
        rolled out in parts, and one that passes the deadline ends the call with what it has."""
        ctx = self.ctx
        rng = ctx.rng
        s = self.settings
        bounded = bool(np.isfinite(bound))
        scale = self._cost_scale(bound)
        if self._stale or (not bounded and scale > 4 * self.cscale) or (bounded and scale != self.cscale):
            self.cscale = scale
            self._f_axis = s.cost_axis == "f" and bounded
            self._rebuild()
            self._stale = False
        n = s.candidates
        m = min(self.iterations_per_call, self.call_limit or s.batch)
        total = m * n
        parts = []
        for lo in range(0, total, MAX_CALL_CANDIDATES):
            k = min(MAX_CALL_CANDIDATES, total - lo)
            src = self._sources(k, bounded)
            controls, steps = self._controls(src, bounded)
            src = self._starts(src, bound)
            parts.append(ctx.extend(src, bound, controls=controls, steps=steps, truncate=s.truncate))
            if ctx.out_of_time() and lo + k < total:
                break
        cand = Candidates.concat(parts)
        if cand.rolled < total:  # the deadline passed: the iterations it reached, the rest not rolled out
            m = -(-cand.rolled // n)
            self.iterations_done = m
            if m == 1:  # one iteration: its candidates that were rolled out
                n = cand.rolled
            cand = cand.resized(m * n)
        if not cand.ok.any():
            return np.empty(0, dtype=np.int64)
        ext = cand.ext
        total = m * n
        ok = cand.ok.reshape(m, n)
        w = np.zeros(total)
        idx = np.flatnonzero(cand.ok)
        dens = self.density(self._keys(ext.x[idx], ext.cost[idx], ext.sites[idx],
                                       None if cand.f is None else cand.f[idx]))
        w[idx] = 1.0 / (dens + 1.0) ** 2
        w = w.reshape(m, n)
        goal_hit = (cand.ok & ext.in_goal).reshape(m, n)
        rows = ctx.insert(cand, race_picks(rng, ok, w, goal_hit, ext.cost.reshape(m, n), s.picks))
        self.nodes_added(rows)
        return rows

