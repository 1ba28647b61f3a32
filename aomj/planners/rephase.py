"""Dropping a phase: a refinement round that changes a finite-control path's switching structure.

A path over a finite control set is a sequence of *phases* (runs of segments with one
control). The retime round (:meth:`aomj.planners.refine.Refiner.retime_round`) moves its
switching times by a few steps and keeps every phase, so a path that coasts (a phase at zero
torque between two pushes) or swings once too often keeps doing so. A drop round
(:func:`drop_round`) takes the path's last ``DROP_PHASES`` phases from the node where the
first of them begins, draws a few edits of them (one phase dropped, never the last, short ones
most often, its steps moved to the phase before it, to the one after it, split between them,
or lost; or two consecutive phases dropped, a pump), and repairs the miss at the goal by
sequential linear programming on the phase lengths: each iteration rolls out one batch per
phase of its trials and their finite differences (one more step of each phase), keeps the
trial of lowest merit (its steps plus a penalty on its end's distance past a depth inside the
goal box), and solves a linear program on that trial's linearization (fewest steps, the end
inside the goal, a penalty for what stays outside) at a few trust regions for the next trials.
The members whose end lies in the goal with fewer steps than the path then roll out checked as
extensions, and the cheapest under the bound joins the tree, as every refinement round's
winner does; it may have fewer phases, or swing once fewer, than any retime could reach.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from aomj.goal import BallGoal, BoxGoal
from aomj.shooting import forward_differences

if TYPE_CHECKING:
    from aomj.planners.refine import Refiner

__all__ = ["DROP", "drop_round", "phase_segments", "phase_starts", "phases"]

#: the kind of round that drops a phase and repairs the miss
DROP = "drop"
#: sequential linear programming iterations of one drop round at most
DROP_ITERATIONS = 6
#: the last this many phases of a path are free (the shooting starts where the first begins)
DROP_PHASES = 8
#: a round whose edits all end further than this from the goal's depth (summed over its
#: coordinates, in units of its half-widths) stops after its first batch
DROP_REACH = 16.0
#: a round with no trial in the goal after this many iterations stops
DROP_HOPELESS = 3
#: the share of edits that drop two consecutive phases (a pump) instead of one
DROP_PUMP = 0.25
#: trust regions (steps a phase may move) of each iteration's trials
DROP_RADII = (4, 16, 64)
#: the linear programs aim the end this far inside the goal (in units of its half-width)
DROP_DEPTH = 0.6
#: a unit of the end's distance past that depth costs as much as this many timesteps
DROP_PENALTY = 200.0


def phase_segments(pu: np.ndarray, lengths: np.ndarray, lo: int, hi: int) -> tuple[np.ndarray, np.ndarray] | None:
    """Phases (their controls ``pu`` (P, nu), steps ``lengths`` (P,)) as segments within the
    duration range [lo, hi]: each phase cut into as few even pieces as fit under ``hi`` (a phase
    of 0 steps left out), the last segment given ``hi`` steps (the rollout runs on to the goal).
    None where a segment before the last would be shorter than ``lo``."""
    cu: list[np.ndarray] = []
    ck: list[int] = []
    for uj, nj in zip(pu, lengths):
        nj = int(nj)
        if nj == 0:
            continue
        pieces = max(1, -(-nj // hi))
        for piece in range(pieces):
            cu.append(uj)
            ck.append(nj // pieces + (1 if piece < nj % pieces else 0))
    if not ck or any(c < lo for c in ck[:-1]):
        return None
    ck[-1] = hi
    return np.array(cu), np.array(ck, dtype=np.int64)


def phase_starts(u: np.ndarray) -> np.ndarray:
    """The segments (controls ``u`` (m, nu)) where a phase begins: the first and each whose
    control differs from the one before."""
    return np.flatnonzero(np.concatenate([[True], (u[1:] != u[:-1]).any(axis=1)]))


def phases(u: np.ndarray, k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The phases of segments (u (m, nu), k (m,)): each run's control (P, nu) and total steps (P,)."""
    start = phase_starts(u)
    return u[start].copy(), np.add.reduceat(np.asarray(k, dtype=np.int64), start)


def _edits(refiner: "Refiner", pn: np.ndarray, count: int) -> list[np.ndarray]:
    """Up to ``count`` distinct edits of the phase lengths ``pn``, each with one phase at zero
    steps (never the last; short phases most often; its steps moved to the phase before it,
    to the one after it, split between them, or lost) or two consecutive ones (a pump, their
    steps lost)."""
    rng = refiner.ctx.rng
    P = len(pn)
    out: list[np.ndarray] = []
    seen: set[bytes] = set()
    weight = 1.0 / pn[:-1].astype(np.float64)
    for _ in range(4 * count):
        if len(out) >= count:
            break
        n = pn.copy()
        if P >= 4 and rng.uniform() < DROP_PUMP:
            i = int(rng.integers(P - 2))
            n[i: i + 2] = 0
        else:
            i = int(rng.choice(P - 1, p=weight / weight.sum()))
            mode = int(rng.integers(4))
            gone = int(n[i])
            n[i] = 0
            if mode == 0 and i > 0:
                n[i - 1] += gone
            elif mode == 1:
                n[i + 1] += gone
            elif mode == 2:
                if i > 0:
                    n[i - 1] += gone // 2
                n[i + 1] += gone - gone // 2
        if n.tobytes() not in seen:
            seen.add(n.tobytes())
            out.append(n)
    return out


def _shoot(refiner: "Refiner", row: int, controls: np.ndarray, lengths: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Members (V) of phases ``controls`` (P, nu) held for ``lengths`` (V, P) steps each (0: the
    phase left out) from tree row ``row``, one batch per phase (plain MuJoCo): their end
    states, features and costs. Members whose lengths agree so far share their states, so
    each batch rolls out only the distinct ones; each is charged as a full one of the round's
    variants."""
    ctx = refiner.ctx
    t = ctx.tree
    prop = ctx.propagator
    V, P = lengths.shape
    state = np.repeat(t.state[row][None], V, axis=0)
    x = np.repeat(t.x[row][None], V, axis=0)
    sites = np.repeat(t.sites[row][None], V, axis=0)
    cost = np.full(V, float(t.cost[row]))
    for j in range(P):
        if not (lengths[:, j] > 0).any():
            continue
        # one member per distinct history of lengths up to this phase
        _, first, back = np.unique(lengths[:, : j + 1], axis=0, return_index=True, return_inverse=True)
        back = back.reshape(-1)
        roll = first[lengths[first, j] > 0]
        before = prop.rollout_steps
        s_, x_, c_, f_ = prop.prefix(state[roll], cost[roll], np.repeat(controls[j][None], len(roll), axis=0),
                                     lengths[roll, j])
        refiner._charge(before, max(refiner.variants, len(roll)))
        state[roll], x[roll], cost[roll], sites[roll] = s_, x_, c_, f_
        state, x, cost, sites = state[first[back]], x[first[back]], cost[first[back]], sites[first[back]]
    return x, sites, cost, state


def _residual_box(refiner: "Refiner", x: np.ndarray, sites: np.ndarray) -> np.ndarray:
    """The end's offset from the goal's centre, per coordinate in units of its half-width (a
    ball: its inscribed box), or the goal's distance (1 row) for any other goal."""
    goal = refiner.ctx.problem.goal
    r = goal.residual(x, sites)
    if isinstance(goal, BallGoal):
        r = r * np.sqrt(r.shape[-1])
    return r


def drop_round(refiner: "Refiner", path: np.ndarray, bound: float) -> np.ndarray:
    """One drop round over the path along tree rows ``path`` under ``bound`` (see the module
    docstring): the rows of the cheaper path's new nodes, or none."""
    from scipy.optimize import linprog

    ctx = refiner.ctx
    p = ctx.problem
    t = ctx.tree
    cs = p.controls
    none = np.empty(0, dtype=np.int64)
    seg = path[1:]
    u, k = t.control[seg], t.steps[seg]
    first = phase_starts(u)
    # the free phases: the last DROP_PHASES of the path, from the node where the first begins
    q = max(0, len(first) - DROP_PHASES)
    a = int(first[q])
    pu, pn = phases(u[a:], k[a:])
    if len(pn) < 3:
        return none
    refiner.drawn[DROP] += 1
    box = isinstance(p.goal, (BoxGoal, BallGoal))
    P = len(pn)
    per = max(1, max(refiner.variants, 8) // (P + 1))
    root = int(path[a])
    trials = _edits(refiner, pn, per)
    if not trials:
        return none
    found: dict[bytes, tuple[np.ndarray, int]] = {}
    fd = np.eye(P, dtype=np.int64)
    best: tuple[float, np.ndarray, np.ndarray, np.ndarray] | None = None
    limit = float(t.cost[int(path[-1])] - t.cost[root]) / p.dt  # the steps to beat
    scale = 1.0  # the trust regions' factor: a quarter after an iteration that gained nothing
    misses = 0
    for iteration in range(DROP_ITERATIONS):
        if ctx.out_of_time() or not trials:
            break
        # each trial and its finite differences (one more step of each phase it keeps)
        rows: list[np.ndarray] = []
        for n in trials:
            rows.append(n)
            rows.extend(n + fd[n > 0])
        L = np.array(rows, dtype=np.int64)
        x, sites, _, _ = _shoot(refiner, root, pu, L)
        r = _residual_box(refiner, x, sites)
        inside = (np.abs(r) <= 1.0).all(axis=1) if box else r[:, 0] <= 0.0
        for v in np.flatnonzero(inside):
            found.setdefault(L[v].tobytes(), (L[v].copy(), int(L[v].sum())))
        at = 0
        gained = False
        for n in trials:
            keep = np.flatnonzero(n > 0)
            r0, jk = forward_differences(r[at: at + 1 + len(keep)])
            at += 1 + len(keep)
            jac = np.zeros((r.shape[1], P))
            jac[:, keep] = jk
            excess = float(np.maximum(np.abs(r0) - DROP_DEPTH, 0.0).sum()) if box else float(r0.sum())
            merit = float(n.sum()) + DROP_PENALTY * excess
            if best is None or merit < best[0] - 0.5:
                best = (merit, n, r0, jac)
                gained = True
        assert best is not None
        misses = 0 if gained else misses + 1
        # stop at the first cheaper member in the goal (later rounds go on from it), after two
        # iterations that gained nothing, where every edit ended beyond reach, or after
        # DROP_HOPELESS iterations with no member in the goal
        far = iteration == 0 and best[0] - float(best[1].sum()) > DROP_PENALTY * DROP_REACH
        cheaper = any(f[1] < limit - 0.5 for f in found.values())
        if far or cheaper or misses >= 2 or (not found and iteration + 1 >= DROP_HOPELESS):
            break
        if not gained:
            scale /= 4.0
        _, n0, r0, jac = best
        free = n0 > 0
        if box:
            # min sum(d) + W sum(s)  s.t.  |r0 + J d| - depth <= s, s >= 0, within the trust region
            R = len(r0)
            c = np.concatenate([np.ones(P), np.full(R, DROP_PENALTY)])
            eye = np.eye(R)
            a_ub = np.block([[jac, -eye], [-jac, -eye]])
            b_ub = np.concatenate([DROP_DEPTH - r0, DROP_DEPTH + r0])
        else:
            R = 1
            c = np.concatenate([np.ones(P), [DROP_PENALTY]])
            a_ub = np.concatenate([jac, -np.ones((1, 1))], axis=1)
            b_ub = -r0
        trials = []
        seen: set[bytes] = set()
        for radius in sorted({max(1, int(round(rd * scale))) for rd in DROP_RADII}):
            lo = np.where(free, -np.minimum(radius, n0 - 1), 0)
            hi = np.where(free, radius, 0)
            bounds = [(float(a), float(b)) for a, b in zip(lo, hi)] + [(0.0, None)] * R
            sol = linprog(c, A_ub=a_ub, b_ub=b_ub, bounds=bounds, method="highs")
            if sol.status != 0:
                continue
            n = np.where(free, np.maximum(n0 + np.rint(sol.x[:P]).astype(np.int64), 1), 0)
            if n.tobytes() not in seen and n.tobytes() not in found and not (n == n0).all():
                seen.add(n.tobytes())
                trials.append(n)
    if not found:
        return none
    ordered = sorted(found.values(), key=lambda f: f[1])
    suffixes: list[tuple[np.ndarray, np.ndarray]] = []
    lo_s = max(1, cs.min_steps)
    for n, total in ordered:
        if total >= limit - 0.5 or len(suffixes) >= refiner.variants:
            break
        segments = phase_segments(pu, n, lo_s, cs.max_steps)
        if segments is not None:
            suffixes.append(segments)
    if not suffixes:
        return none
    rolls = refiner._roll(path, np.full(len(suffixes), a), suffixes, bound)
    if rolls is None:
        return none
    return refiner._winner(rolls, [DROP] * len(suffixes))

