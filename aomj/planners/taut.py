"""Pull a path taut: string pulling by steered straight legs, a kind of refinement round for
problems with a steering function (:mod:`aomj.planners.refine`, the ``refine_taut`` share of
rounds).

A path whose bends each waste less than one cost quantum cannot lose a quantum by any one local
change. A taut round rebuilds a long stretch at once: from one of the path's nodes (the root
``TAUT_ROOT`` of the time) to the goal, leg by leg, each leg a steered straight line of whole
timesteps within the duration range. From where a partial path ends, its legs aim at points of
the old path ahead of the point it last aimed at (a jittered grid of arc lengths, at least one
shortest leg and at most ``TAUT_REACH`` longest legs ahead; a point further than one leg is
approached as far as a leg goes), and at the path's end and the goal's centre once they are
near. The search is a beam over depths: each depth rolls the legs of every kept partial path
out in one :meth:`aomj.propagate.Propagator.propagate` batch through the refiner, each checked
exactly as an extension (obstacles, bounds, c + h(x) against the bound, the stop at the goal),
and keeps the ``TAUT_BEAM`` feasible partial paths of least estimated total (their cost and the
old path's from where they aimed), with the one that aimed least far (the surest way on). The
farthest feasible leg toward the old path grazes the obstacle's vertex in between; where the
next one along collided, the member goes to the next depth again with legs to ``TAUT_FINE``
points between the two, and with the feasible leg cut where the collision was (a prefix of a
feasible rollout), so the following legs can leave from the vertex itself. A pass ends when no
partial path is left; up to ``TAUT_PASSES`` passes each pull the last pass's path again, kept
while it costs no more and ends deeper in the goal (what a later pass can turn into a whole
quantum). The cheapest rebuilt path, where it costs at most the bound, joins the tree below
the stretch's first node.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from aomj.goal import BallGoal, BoxGoal
from aomj.propagate import Extensions

if TYPE_CHECKING:
    from aomj.planners.refine import Refiner

__all__ = ["TAUT", "TAUT_BEAM", "TAUT_FINE", "TAUT_PASSES", "TAUT_REACH", "TAUT_ROOT", "taut_round"]

#: the kind of round that pulls the path taut
TAUT = "taut"
#: how far ahead along the old path a leg may aim, in longest legs
TAUT_REACH = 2.0
#: partial paths a pass keeps from each depth (besides the one that aimed least far)
TAUT_BEAM = 2
#: points between a feasible leg and the next one along that collided, tried at the next depth
TAUT_FINE = 3
#: passes of a round at most, each pulling the last one's path again
TAUT_PASSES = 3
#: the share of rounds that rebuild the path from the root (the others: from a node drawn uniformly)
TAUT_ROOT = 0.5


class _Member(NamedTuple):
    """A partial rebuilt path: the physics state, cost, planning state and features where it
    ends; ``s``, the arc length along the old path (steering coordinates) of the point its
    last leg aimed at; ``tail``, the old path's cost from there on; ``at``, (depth, column) of
    its last rollout ((-1, 0): the stretch's first node)."""

    state: np.ndarray
    cost: float
    x: np.ndarray
    sites: np.ndarray
    s: float
    tail: float
    at: tuple[int, int]
    hint: tuple["_Leg", ...] = ()

    @property
    def score(self) -> float:
        """The estimated total cost: its own and the old path's from where it aimed."""
        return self.cost + self.tail


class _Leg(NamedTuple):
    member: int
    u: np.ndarray
    steps: int
    s: float
    tail: float
    final: bool
    estimate: float


def goal_columns(refiner: "Refiner") -> np.ndarray | None:
    """Where the goal's centre goes among the steering coordinates (a last leg also aims at
    the path's end with those replaced by the centre): the positions of the goal's columns in
    the steering's, where the goal is a ball or box over steering coordinates alone (no
    angles); None elsewhere."""
    p = refiner.ctx.problem
    st = p.steering
    g = p.goal
    if st is None or not isinstance(g, (BallGoal, BoxGoal)) or (g.wrap is not None and g.wrap.any()):
        return None
    where = {int(c): i for i, c in enumerate(st.columns)}
    if not all(int(c) in where for c in g.columns):
        return None
    return np.array([where[int(c)] for c in g.columns], dtype=np.int64)


def taut_round(refiner: "Refiner", path: np.ndarray, bound: float) -> np.ndarray:
    """One taut round over the path along tree rows ``path`` (root first) under ``bound``: the
    rows of the cheapest rebuilt path's new nodes, or none (see the module docstring)."""
    ctx = refiner.ctx
    p = ctx.problem
    t = ctx.tree
    st = p.steering
    assert st is not None
    rng = ctx.rng
    none = np.empty(0, dtype=np.int64)
    K = len(path) - 1
    if K < 2:
        return none
    a = 0 if rng.uniform() < TAUT_ROOT else int(rng.integers(K - 1))
    nodes = path[a:]
    refiner.drawn[TAUT] += 1
    r0 = int(nodes[0])
    start = _Member(t.state[r0], float(t.cost[r0]), t.x[r0], t.sites[r0], 0.0, 0.0, (-1, 0))
    P = t.x[nodes][:, st.columns]
    C = t.cost[nodes]
    cur = (float(t.cost[nodes[-1]] + p.cost.phi(t.x[nodes[-1:]])[0]), _depth_key(refiner, t.x[nodes[-1]]))
    found: list[_Piece] | None = None
    for _ in range(TAUT_PASSES):
        out = _pull(refiner, start, P, C, cur[0])
        if out is None or out[0] >= cur:
            break
        cur, found = out
        P = np.vstack([start.x[st.columns]] + [c.x[None, st.columns] for c in found])
        C = np.concatenate([[start.cost], [c.cost for c in found]])
    if found is None or cur[0] > bound:
        return none
    refiner.won[TAUT] += 1
    return _adopt(refiner, r0, found)


class _Piece(NamedTuple):
    """One leg of a rebuilt path: its control, steps and outcome at its end."""

    u: np.ndarray
    steps: int
    state: np.ndarray
    x: np.ndarray
    cost: float
    sites: np.ndarray


def _depth_key(refiner: "Refiner", x: np.ndarray) -> float:
    """How far a path's end lies from the goal's centre over steering coordinates (ties
    between rebuilt paths of one cost go to the deeper end: the one a later pass can shorten);
    0 where the goal has no such centre."""
    p = refiner.ctx.problem
    idx = goal_columns(refiner)
    if idx is None:
        return 0.0
    return float(np.linalg.norm(x[p.goal.columns] - p.goal.center))


def _pull(refiner: "Refiner", start: _Member, P: np.ndarray, C: np.ndarray, cap0: float
          ) -> tuple[tuple[float, float], list[_Piece]] | None:
    """One pass of string pulling from ``start`` along the old path through steering points
    ``P`` with costs ``C``: the least (total cost, depth key) of a rebuilt path that reaches the
    goal at a total of at most ``cap0``, and its legs; None where none does."""
    ctx = refiner.ctx
    p = ctx.problem
    st = p.steering
    assert st is not None
    rng = ctx.rng
    cs = p.controls
    lo, hi = max(1, cs.min_steps), cs.max_steps
    step = st.speed * p.dt
    S = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))])
    end_s = float(S[-1])
    reach = TAUT_REACH * hi * step
    grid = max(2, refiner.variants // (TAUT_BEAM + 1))
    jitter = float(rng.uniform())
    aim_idx = goal_columns(refiner)

    members = [start._replace(tail=float(C[-1] - C[0]))]
    links: list[list[tuple[int, int]]] = []  # per depth, per column: the (depth, column) it extends
    depths: list[tuple[np.ndarray, Extensions]] = []  # per depth: controls, outcome
    best: tuple[float, float, int, int] | None = None  # (total, depth key, depth, column)
    slack = 1e-9 * max(1.0, abs(cap0))

    def make_leg(b: int, mb: _Member, tgt: np.ndarray, s_: float, tail: float, final: bool) -> _Leg | None:
        """The straight leg from member ``mb`` toward ``tgt`` (the old path's point at arc
        length ``s_``, ``tail`` its cost from there on), in whole steps within the range; one
        toward a point further than the longest leg goes that far along the line."""
        here = mb.x[st.columns]
        dist = float(np.linalg.norm(tgt - here))
        if dist < 0.5 * step:
            return None
        need = min(hi, max(lo, math.ceil(dist / step))) if final else int(round(dist / step))
        if need > hi:
            short = dist - hi * step
            tail += short
            s_ -= short
            need = hi
        if need < lo:
            return None
        xt = mb.x.copy()
        xt[st.columns] = tgt
        u, _ = st.steer(mb.x[None], xt[None], p.dt, hi)
        return _Leg(b, u[0], need, s_, tail, final, mb.cost + dist + tail)

    def toward(b: int, mb: _Member, arcs: np.ndarray) -> list[_Leg]:
        """The legs from ``mb`` toward the old path's points at arc lengths ``arcs`` (as
        :func:`make_leg` builds them, all at once)."""
        here = mb.x[st.columns]
        i = np.clip(np.searchsorted(S, arcs, side="right") - 1, 0, len(S) - 2)
        span = S[i + 1] - S[i]
        f = np.where(span > 0, (arcs - S[i]) / np.where(span > 0, span, 1.0), 0.0)
        q = P[i] + f[:, None] * (P[i + 1] - P[i])
        tail = float(C[-1]) - (C[i] + f * (C[i + 1] - C[i]))
        dist = np.linalg.norm(q - here, axis=1)
        need = np.rint(dist / step).astype(np.int64)
        short = np.where(need > hi, dist - hi * step, 0.0)
        need = np.minimum(need, hi)
        keep = np.flatnonzero((dist >= 0.5 * step) & (need >= lo))
        if not len(keep):
            return []
        xs = np.repeat(mb.x[None], len(keep), axis=0)
        xt = xs.copy()
        xt[:, st.columns] = q[keep]
        u, _ = st.steer(xs, xt, p.dt, hi)
        return [_Leg(b, u[n], int(need[k]), float(arcs[k] - short[k]), float(tail[k] + short[k]), False,
                     mb.cost + float(dist[k]) + float(tail[k] + short[k]))
                for n, k in enumerate(keep)]

    for _ in range(4 * len(P) + 8):
        if not members or ctx.out_of_time():
            break
        legs: list[_Leg] = []
        for b, mb in enumerate(members):
            if mb.hint:
                legs += [g._replace(member=b) for g in mb.hint]
                continue
            here = mb.x[st.columns]
            first = mb.s + lo * step
            last = min(end_s, mb.s + reach)
            found: list[_Leg | None] = []
            if last > first:
                legs += toward(b, mb, first + (last - first) * (np.arange(grid) + jitter) / grid)
            if float(np.linalg.norm(P[-1] - here)) <= reach:
                found.append(make_leg(b, mb, P[-1], end_s, 0.0, True))
            if aim_idx is not None and float(p.goal.distance_to(mb.x[None], mb.sites[None])[0]) < reach:
                c2 = P[-1].copy()
                c2[aim_idx] = p.goal.center
                found.append(make_leg(b, mb, c2, end_s, 0.0, True))
            legs += [g for g in found if g is not None]
        if not legs:
            break
        # an equal share of the batch per member, its best estimates first
        per: dict[int, list[int]] = {}
        for i, leg in enumerate(legs):
            per.setdefault(leg.member, []).append(i)
        hinted = sum(len(mb.hint) for mb in members)
        share = max(1, (refiner.variants - hinted) // max(1, len(per) - sum(1 for mb in members if mb.hint)))
        chosen = sorted(i for idx in per.values() for i in sorted(idx, key=lambda i: legs[i].estimate)[:share])
        picked = [legs[i] for i in chosen[: max(1, refiner.variants)]]
        cap = (cap0 if best is None else min(cap0, best[0])) + slack
        states = np.stack([members[g.member].state for g in picked])
        costs = np.array([members[g.member].cost for g in picked])
        controls = np.stack([g.u for g in picked])
        steps = np.array([g.steps for g in picked], dtype=np.int64)
        ext = refiner._propagate(states, costs, controls, steps, cap)
        ok = ext.feasible.copy()
        if ok.any():
            ok &= ext.cost + ctx.heuristic(ext.x, ext.sites) <= cap
        totals = ext.cost + p.cost.phi(ext.x)
        goal = ok & ext.in_goal & (totals <= cap)
        depth = len(depths)
        depths.append((controls, ext))
        links.append([members[g.member].at for g in picked])
        for jg in np.flatnonzero(goal).tolist():
            cand = (float(totals[jg]), _depth_key(refiner, ext.x[jg]), depth, int(jg))
            if best is None or cand[:2] < best[:2]:
                best = cand
        grown: list[_Member] = []
        for j, g in enumerate(picked):
            if not ok[j] or goal[j] or g.final:
                continue  # infeasible, finished, or a last leg that ended outside the goal
            grown.append(_Member(ext.state[j], float(ext.cost[j]), ext.x[j], ext.sites[j], g.s, g.tail,
                                 (depth, j)))
        before = members
        members = _keep(grown, TAUT_BEAM, step)
        # where a member's legs were feasible up to some point of the old path and the next
        # one along collided, the obstacle's vertex lies between the two lines: the member
        # goes on to the next depth too, with legs to points between the two, and along the
        # last feasible line about as far as the collision (a prefix of a feasible rollout)
        for b, mb in enumerate(before):
            if mb.hint:
                continue
            mine = sorted((g.s, j) for j, g in enumerate(picked) if g.member == b and not g.final)
            for (s_ok, j_ok), (s_bad, j_bad) in reversed(list(zip(mine, mine[1:]))):
                if not ok[j_ok] or ok[j_bad] or not ext.collided[j_bad]:
                    continue
                hint: list[_Leg] = toward(b, mb, s_ok + (s_bad - s_ok) * np.arange(1, TAUT_FINE + 1) / (TAUT_FINE + 1))
                n = int(ext.first_bad[j_bad]) - 1
                g = picked[j_ok]
                if lo <= n < g.steps:
                    short = (g.steps - n) * step
                    hint.append(g._replace(steps=n, s=s_ok - short, tail=g.tail + short))
                if hint:
                    members.append(mb._replace(hint=tuple(hint)))
                break
    if best is None:
        return None
    chain: list[_Piece] = []
    at = (best[2], best[3])
    while at[0] >= 0:
        controls, ext = depths[at[0]]
        col = at[1]
        chain.append(_Piece(controls[col], int(ext.steps[col]), ext.state[col], ext.x[col], float(ext.cost[col]),
                            ext.sites[col]))
        at = links[at[0]][col]
    return (best[0], best[1]), chain[::-1]


def _keep(grown: list[_Member], beam: int, step: float) -> list[_Member]:
    """The partial paths to go on with: the ``beam`` least estimated totals (one of any that
    end within half a step of each other), and the one aiming least far along the old path
    (the surest way on)."""
    if not grown:
        return []
    order = sorted(range(len(grown)), key=lambda i: grown[i].score)
    kept: list[int] = []
    for i in order:
        if len(kept) >= beam:
            break
        xi = grown[i].x
        if all(float(np.linalg.norm(xi - grown[k].x)) >= 0.5 * step for k in kept):
            kept.append(i)
    safe = min(order, key=lambda i: (grown[i].s, grown[i].score))
    if safe not in kept:
        kept.append(safe)
    return [grown[i] for i in kept]


def _adopt(refiner: "Refiner", start: int, chain: list[_Piece]) -> np.ndarray:
    """A rebuilt path's legs added to the tree below row ``start``; their rows."""
    return refiner.add_chain(start, ((c.state[None], c.x[None], np.array([c.cost]), c.u[None],
                                      np.array([c.steps], dtype=np.int64), c.sites[None]) for c in chain))
