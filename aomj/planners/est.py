"""Kinodynamic EST in state-cost space (the feasible subroutine of AO-EST), as the paper
specifies: density from grids over random 3-D projections of the state-cost space scaled to
[0, 1]^(n+1), C(n+1, 3) grids of cell size h = 0.1 (but at least ``min_grids`` = 8: in the
paper's low-dimensional problems the formula gives a single grid, 4 for n = 3, and several
randomly rotated grids estimate density much better; measured on kink, box, dubins and the
pendulum); each iteration draws sources over occupied cells, one random control each, and
keeps one feasible extension with probability proportional to 1 / (N(x_t) + 1)^2, N counting
the nodes that share x_t's cells (aomj keeps up to ``picks`` = 5, below).

A source's cell is drawn from a random grid with probability proportional to
N(cell)^-``cell_power``. The paper draws uniformly over occupied cells (``cell_power = 0``);
the default 1 is OMPL's EST weighting, which draws sparse cells, where the tree is thin
(a narrow passage, a frontier), more often: on kink it finds the corridor in about half the
time, and it is neutral or better on the other bundled problems.

Once a first path bounds the cost, each candidate's source is the lowest c + h(x) of
``tournament`` = 4 such draws (one of the paper's "other sampling heuristics [that] bias the
search toward low-cost paths"; before that, P_inf is the plain feasible problem and sources are
drawn as above). ``cell_power = 0, tournament = 1, min_grids = 1, batch = 1, picks = 1,
cost_axis = "cost"`` is exactly the paper's EST (and the meta-planner's ``quantum = false`` its
bound).

``cost_levels`` (off by default; box sets it, and kink with ``reuse_control``) draws a share of
those sources by cost instead: a level uniform in [0, the tree's highest cost], and the lowest
c + h(x) of the nodes nearest it in cost. Cells cover the reachable set of state-cost space
evenly, and where the heuristic cannot prune, most of that set is area no cheaper path crosses;
cost levels spread the sources along the path.

``reuse_control`` (off by default; kink sets it with ``cost_levels``) gives a share of the
candidates their source's own control plus noise instead of a uniform draw: in a narrow passage
few directions survive an extension, and the one that reached the source did.
``cell_controls`` (off by default; kink sets it too) copies, once a path bounds the cost, the
control of an edge that left the source's state cell: the directions that survived from there.
``split_edges`` (off by default; kink sets 0.25) starts, once a path bounds the cost, a share of
the candidates inside their source's incoming edge: the edge's control is rolled out again from
its parent to a random step short of its end, and that state joins the tree. A path turns only
at nodes; on kink the paths that stayed at 0.87 had run 0.006 past the corner they had to turn
at, and a node inside that edge lets a path turn there (24 of 24 seeds within 2 % of the
optimum at 30 s, against 16).
``picks`` (5; the paper keeps 1) keeps up to that many feasible candidates of an iteration,
drawn without replacement by the same 1 / (N + 1)^2 weights: the other feasible rollouts are
paid for already. Every bundled problem reaches its costs sooner that way (kink's reference cost
in half the time, the pendulum's 3-s cost 0.2 s lower).

``cost_axis = "f"`` (the default; the paper's is ``"cost"``) changes the grids' cost coordinate
once a path bounds the cost: c + h(x), scaled from the root's c + h (below which no node goes
where h is consistent) to the bound, instead of c / bound. Near the optimum the nodes worth
extending at a state differ from the rest by a few percent of the bound in cost: a tenth of
c / bound puts them all in one cell, so novelty cannot prefer the cheaper ones, while the band
[c + h of the root, bound] is a few times narrower than [0, bound] wherever h is good.
"""

from __future__ import annotations

from array import array
from dataclasses import dataclass, field
from itertools import repeat
from math import comb

import numpy as np

from aomj.planners.base import FeasiblePlanner
from aomj.settings import in_unit, nonnegative, one_of, positive

_PRIMES = np.array([73856093, 19349663, 83492791, 2654435761, 97531], dtype=np.int64)
_KEY_ROWS = 8192  # rows whose cell keys are computed at once (see EST._keys)


@dataclass
class ESTSettings:
    """Kinodynamic EST with projected-grid density estimates."""

    grid_size: float = field(default=0.1, metadata={"help": "cell size h in the scaled space"})
    projection_dim: int = field(default=3, metadata={"help": "dimension k of each random projection"})
    grids: int | None = field(default=None, metadata={
        "help": "number of grids (default C(n+1, k), at least min_grids, at most max_grids)"})
    min_grids: int = field(default=8, metadata={
        "help": "floor on the default number of grids (1: exactly the paper's C(n+1, k), which is 1 for "
                "n = 2 and 4 for n = 3)"})
    candidates: int = field(default=10, metadata={"help": "candidate extensions per iteration"})
    goal_bias: float = field(default=0.0, metadata={
        "help": "probability that a candidate's source is the node nearest the goal"})
    max_grids: int = field(default=64, metadata={"help": "cap on the number of grids in high dimension"})
    tournament: int = field(default=4, metadata={
        "help": "once a first path bounds the cost, sources drawn per candidate (each as above), the one "
                "with the lowest c + h(x) kept; 1 = the paper's draw. 4 against 2 (with cell_power = 1): "
                "kink, dubins and the double integrator converge sooner, the pendulum is unchanged, bugtrap "
                "ends 1-2 % higher"})
    truncate: bool = field(default=False, metadata={
        "help": "a candidate that collides or leaves the bounds ends at its last valid state "
                "instead of being discarded"})
    cell_power: float = field(default=1.0, metadata={
        "help": "a source's cell is drawn with probability proportional to N(cell)^-cell_power: 0 = the "
                "paper's uniform draw over occupied cells, 1 = OMPL's EST (sparse cells first), which "
                "finds narrow passages sooner"})
    cost_levels: float = field(default=0.0, metadata={
        "help": "once a first path bounds the cost, the share of candidates whose source is drawn by cost: "
                "a level uniform in [0, the tree's highest cost], and of the 2 * level_window + 1 nodes "
                "nearest it in cost the lowest c + h(x). Spreads the search along the path instead of over "
                "the reachable set's volume. Box sets 0.25, and kink 0.25 with reuse_control (alone, on kink it "
                "ends lower but reaches the reference's cost later); on the pendulum it is worse"})
    level_window: int = field(default=2, metadata={
        "help": "with cost_levels: nodes on each side of the drawn level, in cost order, that compete"})
    reuse_control: float = field(default=0.0, metadata={
        "help": "share of candidates whose control is their source's own (the control of the edge into "
                "it) plus noise (control_noise), instead of a uniform draw; continuous controls only "
                "(discrete ones are kept as they are). Kink sets 0.5 with cost_levels = 0.25"})
    cell_controls: float = field(default=0.0, metadata={
        "help": "once a first path bounds the cost, the share of candidates whose control is that of a random "
                "edge leaving the source's state cell (a grid of cell size control_cell over the scaled state "
                "alone) plus noise (control_noise), where the cell has one: the directions that survived from "
                "there. Kink sets 0.5"})
    control_cell: float = field(default=0.02, metadata={
        "help": "with cell_controls: cell size of the state grid, in the scaled state space"})
    control_noise: float = field(default=0.1, metadata={
        "help": "with reuse_control and cell_controls: Gaussian noise on each continuous actuator, times its "
                "range"})
    picks: int = field(default=5, metadata={
        "help": "feasible candidates an iteration keeps at most, drawn without replacement with probability "
                "proportional to 1 / (N + 1)^2 (an iteration whose candidates reach the goal keeps its cheapest one "
                "there alone; candidates or more keeps every feasible one); 1 = the paper's EST, which throws away "
                "feasible rollouts already paid for"})
    split_edges: float = field(default=0.0, metadata={
        "help": "once a first path bounds the cost, the share of candidates that start inside their source's "
                "incoming edge instead of at its end: the edge is rolled out again from its parent to a random "
                "step short of its end (the same states: a constant control's rollout is a prefix of any "
                "longer one) and that state joins the tree as a node. A path turns only at nodes, so where "
                "it must turn at a corner that an extension overshot, a node inside the edge lets it. Kink "
                "sets 0.25"})
    cost_axis: str = field(default="f", metadata={
        "help": "the cost coordinate of the density grids: 'cost' = the paper's c scaled by the bound; 'f' = once "
                "a path bounds the cost, c + h(x) scaled over [c + h of the root, the bound], so that the cells "
                "tell a node that could still beat the bound by a wide margin from one that barely can (where "
                "h = 0 the two are the same). 'f' ends lower on every bundled problem (kink: 16 of 24 seeds "
                "within 2 % of the optimum at 30 s against 8)"})
    batch: int = field(default=8, metadata={
        "help": "EST iterations whose candidates go to MuJoCo as one batch (1 = textbook sequential EST); "
                "densities count the batch's new nodes from the next batch on. 8 against 4: kink and box "
                "reach the reference cost sooner, the pendulum's cost after 3-5 s is 1-2 % higher"})

    def validate(self) -> None:
        positive(self, "grid_size", "projection_dim", "grids", "min_grids", "candidates", "max_grids", "batch",
                 "tournament", "picks")
        positive(self, "control_cell")
        in_unit(self, "goal_bias", "cost_levels", "reuse_control", "cell_controls", "split_edges")
        nonnegative(self, "cell_power", "level_window", "control_noise")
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
    """Kinodynamic EST over state-cost space."""

    Settings = ESTSettings
    cscale: float  # the cost scale of the grids' cost axis, set at each recount (iterate)

    @property
    def iterations_per_call(self) -> int:
        return self.settings.batch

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
        self._by_cost_n = -1  # the cost order of the rows, rebuilt on demand
        self._pools: dict[int, array[int]] | None = None  # cell_controls' edges by state cell, on demand
        self._goal_near = (0, -1, np.inf)  # goal_bias: (rows seen, the row nearest the goal, its distance)

    def _nearest_goal(self) -> int:
        """``goal_bias``: the row nearest the goal (the first of equals). Rows are only appended
        between tree changes, so only the new ones are measured: over the whole tree each batch
        this took a quarter of the pendulum's time once its tree held 10^5 nodes."""
        t = self.ctx.tree
        seen, best, dist = self._goal_near
        if seen < t.n:
            d = self.ctx.goal_distance(t.x[seen: t.n], t.sites[seen: t.n])
            j = int(np.argmin(d))
            if d[j] < dist:
                best, dist = seen + j, float(d[j])
            self._goal_near = (t.n, best, dist)
        return best

    def _state_cells(self, x: np.ndarray) -> np.ndarray:
        """Hashed cells of a grid over the scaled state alone (``control_cell``)."""
        cells = np.floor(self.ctx.problem.space.scale(x) / self.settings.control_cell).astype(np.int64)
        mix = np.arange(1, cells.shape[1] + 1, dtype=np.int64) * 2654435761 | 1  # wraps: a hash
        return cells @ mix

    def _build_pools(self) -> dict[int, array[int]]:
        """Every edge of the tree (by its child's row) under the state cell of its parent."""
        t = self.ctx.tree
        rows = np.arange(1, t.n)
        keys = self._state_cells(t.x[t.parent[rows]])
        order = np.argsort(keys, kind="stable")
        cells, starts = np.unique(keys[order], return_index=True)
        self._pools = {k: array("q", m.tobytes()) for k, m in zip(cells.tolist(), np.split(rows[order], starts[1:]))}
        return self._pools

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
            # 3 x 8 G k bytes a row while they are computed (kink, 10^5 nodes: a traced peak of
            # 545 bytes a node for the whole run, against 104 for the tree's own arrays)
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
        there are (kink: 154 a grid at 39k nodes), so drawing a cell works on the whole count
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
            self.members.extend(array("q", m.tobytes()) for m in np.split(order, starts[1:]))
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
        if self._pools is not None:
            pools = self._pools
            for r, key in zip(rows.tolist(), self._state_cells(t.x[t.parent[rows]]).tolist()):
                pool = pools.get(key)
                if pool is None:
                    pools[key] = array("q", (r,))
                else:
                    pool.append(r)

    def _cell_controls(self, src: np.ndarray, controls: np.ndarray) -> None:
        """``cell_controls``: a share of the candidates take the control of a random edge that
        left their source's state cell, plus noise (in place; a cell with no edge keeps the
        uniform draw)."""
        ctx = self.ctx
        rng, t, s = ctx.rng, ctx.tree, self.settings
        pools = self._pools if self._pools is not None else self._build_pools()
        sel = np.flatnonzero(rng.uniform(size=len(src)) < s.cell_controls)
        if not len(sel):
            return
        which, edges = [], []
        for i, key, u in zip(sel.tolist(), self._state_cells(t.x[src[sel]]).tolist(), rng.random(len(sel)).tolist()):
            pool = pools.get(key)
            if pool:
                which.append(i)
                edges.append(pool[int(u * len(pool))])
        if which:
            controls[which] = ctx.problem.controls.perturb(rng, t.control[edges], s.control_noise)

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

    def _level_sources(self, k: int) -> np.ndarray:
        """``k`` sources drawn by cost level (``cost_levels``): a level uniform in [0, the highest
        cost], then the lowest c + h(x) of the 2 * level_window + 1 nodes nearest it in cost.

        The cost order is sorted again once the tree has grown by a twentieth (or changed):
        nodes added since are not drawn this way until then."""
        ctx = self.ctx
        t = ctx.tree
        if self._by_cost_n < 0 or t.n > 1.05 * self._by_cost_n + 16:
            self._order = np.argsort(t.cost[: t.n], kind="stable")
            self._sorted_cost = t.cost[self._order]
            self._by_cost_n = t.n
        order, sc = self._order, self._sorted_cost
        w = self.settings.level_window
        at = np.searchsorted(sc, ctx.rng.uniform(0.0, sc[-1], size=k))
        rows = order[np.clip(at[:, None] + np.arange(-w, w + 1), 0, len(order) - 1)]
        return rows[np.arange(k), np.argmin(ctx.f(rows), axis=1)]

    def _split_edges(self, src: np.ndarray, bound: float) -> np.ndarray:
        """``split_edges``: a share of the sources (those with an incoming edge of two steps or
        more) replaced by a new node inside that edge, at a step drawn uniformly short of its
        end (:meth:`SearchContext.split`: the edge's own control rolled out again from its
        parent, a state the edge passed through, without the feasibility checks it passed
        already); the new nodes join the tree (and the grids) now."""
        ctx = self.ctx
        t, rng = ctx.tree, ctx.rng
        sel = np.flatnonzero((rng.uniform(size=len(src)) < self.settings.split_edges)
                             & (t.parent[src] >= 0) & (t.steps[src] >= 2))
        if not len(sel):
            return src
        edge = src[sel]
        at = (rng.random(len(sel)) * (t.steps[edge] - 1)).astype(np.int64) + 1  # 1 .. steps - 1
        which, rows = ctx.split(edge, at, bound)
        if not len(rows):
            return src
        self.nodes_added(rows)
        src = src.copy()
        src[sel[which]] = rows
        return src

    def iterate(self, bound: float) -> np.ndarray:
        """``batch`` EST iterations; their candidates go to MuJoCo as one batch. Densities are
        those of the tree before the batch (nodes added by the batch count from the next)."""
        ctx = self.ctx
        rng = ctx.rng
        t = ctx.tree
        s = self.settings
        scale = self._cost_scale(bound)
        if self._stale or (not np.isfinite(bound) and scale > 4 * self.cscale) \
                or (np.isfinite(bound) and scale != self.cscale):
            self.cscale = scale
            self._f_axis = s.cost_axis == "f" and bool(np.isfinite(bound))
            self._rebuild()
            self._stale = False
        m, n = min(s.batch, self.call_limit or s.batch), s.candidates
        total = m * n
        # the tournament biases toward low-cost paths, so it starts with the first bound: P_inf
        # is the plain feasible problem
        tk = s.tournament if np.isfinite(bound) else 1
        # which candidates take a cost-level source or the node nearest the goal is drawn
        # first, so that only the others draw cells (and run the tournament)
        by_level = np.zeros(total, dtype=bool)
        near_goal = np.zeros(total, dtype=bool)
        if s.cost_levels > 0 and np.isfinite(bound):
            by_level = rng.uniform(size=total) < s.cost_levels
        if s.goal_bias > 0:
            near_goal = rng.uniform(size=total) < s.goal_bias
            by_level &= ~near_goal
        drawn = ~(by_level | near_goal)
        src = np.empty(total, dtype=np.int64)
        k = int(drawn.sum())
        if k:
            cells = self._draw_sources(k * tk)
            if tk > 1:  # keep the most promising of each candidate's draws
                cells = cells.reshape(k, tk)
                cells = cells[np.arange(k), np.argmin(ctx.f(cells), axis=1)]
            src[drawn] = cells
        if by_level.any():
            src[by_level] = self._level_sources(int(by_level.sum()))
        if near_goal.any():
            src[near_goal] = self._nearest_goal()
        controls = None  # uniform draws inside extend, unless a setting below replaces some
        by_cell = s.cell_controls > 0 and np.isfinite(bound)  # like the tournament: toward cheap paths
        if s.reuse_control > 0 or by_cell:
            cs = ctx.problem.controls
            controls = cs.sample(rng, total)
            if s.reuse_control > 0:
                reuse = np.flatnonzero((rng.uniform(size=total) < s.reuse_control) & (t.parent[src] >= 0))
                if len(reuse):
                    controls[reuse] = cs.perturb(rng, t.control[src[reuse]], s.control_noise)
            if by_cell:
                self._cell_controls(src, controls)
        if s.split_edges > 0 and np.isfinite(bound):
            src = self._split_edges(src, bound)
        cand = ctx.extend(src, bound, controls=controls, truncate=s.truncate)
        if not cand.ok.any():
            return np.empty(0, dtype=np.int64)
        ext = cand.ext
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
