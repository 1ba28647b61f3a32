"""``aomj check``: probe a problem with random extensions before planning on it.

:func:`check` rolls random extensions (random controls and durations, drawn as the planners
draw them, through the same :class:`~aomj.propagate.Propagator` rollouts) out of the start
state and out of random states in the state box, and reports what a planner would meet: the
share of extensions that are infeasible and why (collided, out of bounds, diverged), which
coordinate left its bound (read from a plain ``mujoco.rollout`` replay of the offending
extensions), which pair of geoms touched (MuJoCo's contact list at the first bad state of the
replay), how far one extension moves in the metric against the goal's size, and advice lines
that name the field to change.
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np
from mujoco import rollout

from aomj import caveats, draws as draws_mod
from aomj.draws import Draws
from aomj.goal import BoxGoal, Goal, CompoundGoal
from aomj.mjwarnings import collect
from aomj.problem import STATE_SPEC, Problem, load_problem
from aomj.propagate import Extensions, Propagator
from aomj.scaffold import toml_key
from aomj.settle import DRIFT_SECONDS, Drift, drift

#: a reason, coordinate or pair this common among the extensions from the start gets an advice line
ADVICE_SHARE = 0.05
#: the suffixes of velocity coordinates
_SPEEDS = (".vel", ".vx", ".vy", ".vz", ".wx", ".wy", ".wz")


@dataclass
class Population:
    """What the extensions out of one kind of start state met.

    Attributes:
        label: "start" or "random".
        n: extensions rolled out.
        feasible, collided, out_of_bounds, diverged: how many were each (an infeasible one counts
            under every reason its first bad state has).
        coordinates: per coordinate that left its bound, how many extensions it did so in.
        excursion: per such coordinate, the lowest and highest value it reached there.
        pairs: per geom pair "a - b" (the obstacle second), how many extensions touched it.
        motion: (feasible,) metric distance from start to end of each feasible extension.
        goal_motion: (feasible,) the same over the goal's coordinates only (a site goal: how
            far its site moved, in metres): what compares with the goal's size.
        step_motion: (feasible,) ``goal_motion`` per timestep of the extension.
        step_share: (feasible,) one timestep's motion as a share of the goal's size: a box's
            largest share over its coordinates (each against its half-width), else the metric
            (or the site's) motion against the radius. Above 1, a rollout can pass the goal
            between two states.
        step_worst: for a box goal, per coordinate, in how many extensions it had that largest share.
        skipped: random states dropped before rolling out (they began out of bounds or
            touching an obstacle).
    """

    label: str
    n: int
    feasible: int
    collided: int
    out_of_bounds: int
    diverged: int
    coordinates: dict[str, int]
    excursion: dict[str, tuple[float, float]]
    pairs: dict[str, int]
    motion: np.ndarray
    goal_motion: np.ndarray
    step_motion: np.ndarray
    step_share: np.ndarray
    step_worst: dict[str, int]
    skipped: int = 0

    def share(self, count: int) -> float:
        return count / self.n if self.n else 0.0

    def to_json(self) -> dict[str, Any]:
        def med(a: np.ndarray | None) -> float | None:
            return float(np.median(a)) if a is not None and len(a) else None

        def p90(a: np.ndarray | None) -> float | None:
            return float(np.percentile(a, 90)) if a is not None and len(a) else None

        return {
            "extensions": self.n, "skipped": self.skipped,
            "feasible": self.share(self.feasible), "collided": self.share(self.collided),
            "out_of_bounds": self.share(self.out_of_bounds), "diverged": self.share(self.diverged),
            "out_of_bounds_by_coordinate": {k: self.share(v) for k, v in self.coordinates.items()},
            "excursion": {k: list(v) for k, v in self.excursion.items()},
            "collided_by_pair": {k: self.share(v) for k, v in self.pairs.items()},
            "motion_median": med(self.motion), "motion_p90": p90(self.motion),
            "goal_motion_median": med(self.goal_motion), "goal_motion_p90": p90(self.goal_motion),
            "step_motion_p90": p90(self.step_motion), "step_share_p90": p90(self.step_share),
            "step_worst": dict(self.step_worst),
        }


@dataclass
class ProbeReport:
    """The result of :func:`check`: the two populations, the goal's size, the probe tree's
    draws (None when not grown) and advice lines."""

    problem: str
    spec: str
    start: Population
    random: Population
    goal_size: float
    goal_size_what: str
    goal_motion_what: str
    start_in_goal: bool
    advice: list[str] = field(default_factory=list)
    drift: Drift | None = None
    draws: Draws | None = None

    def to_json(self) -> dict[str, Any]:
        """The object ``aomj check --json`` prints."""
        return {"problem": self.problem, "spec": self.spec, "from_start": self.start.to_json(),
                "from_random": self.random.to_json(),
                "goal_size": None if math.isnan(self.goal_size) else self.goal_size,
                "goal_size_what": self.goal_size_what, "goal_motion_what": self.goal_motion_what,
                "start_in_goal": self.start_in_goal,
                "start_drift": {} if self.drift is None else {k: list(v) for k, v in self.drift.moved.items()},
                "start_settled": None if self.drift is None or not self.drift.moved else self.drift.settled,
                "draws": None if self.draws is None else self.draws.to_json(),
                "advice": list(self.advice)}

    def text(self) -> str:
        """The report ``aomj check`` prints."""
        s, r = self.start, self.random
        out = [f"{self.problem} ({self.spec}): {s.n} random extensions from the start, {r.n} from random "
               f"states in the box" + (f" ({r.skipped} drawn in collision or out of bounds, skipped)"
                                       if r.skipped else "")]
        out.append(f"  {'':28s}{'from start':>12s}{'from random':>13s}")
        for label, a, b in (("feasible", s.feasible, r.feasible), ("collided", s.collided, r.collided),
                            ("out of bounds", s.out_of_bounds, r.out_of_bounds),
                            ("diverged", s.diverged, r.diverged)):
            out.append(f"  {label:28s}{_pct(s.share(a)):>12s}{_pct(r.share(b)):>13s}")
        names = sorted(set(s.coordinates) | set(r.coordinates),
                       key=lambda k: -(s.coordinates.get(k, 0) + r.coordinates.get(k, 0)))
        if names:
            out.append("  out of bounds, by coordinate:")
            for k in names:
                lo, hi = _merge(s.excursion.get(k), r.excursion.get(k))
                out.append(f"    {k:26s}{_pct(s.share(s.coordinates.get(k, 0))):>12s}"
                           f"{_pct(r.share(r.coordinates.get(k, 0))):>13s}   reached {lo:.4g} .. {hi:.4g}")
        pairs = sorted(set(s.pairs) | set(r.pairs), key=lambda k: -(s.pairs.get(k, 0) + r.pairs.get(k, 0)))
        if pairs:
            out.append("  collided, by geom pair (obstacle second):")
            for k in pairs:
                out.append(f"    {k:26s}{_pct(s.share(s.pairs.get(k, 0))):>12s}{_pct(r.share(r.pairs.get(k, 0))):>13s}")
        if len(s.goal_motion):
            m = s.goal_motion
            what = self.goal_motion_what
            out.append(f"  one feasible extension from the start moves {what} by {np.median(m):.3g} (median), "
                       f"{np.percentile(m, 90):.3g} (90 %), one timestep by {np.percentile(s.step_motion, 90):.3g} "
                       f"(90 %); the goal's {self.goal_size_what} is {self.goal_size:.3g}")
        if self.drift is not None and self.drift.moved:
            out.append(f"  with the actuators idle for {self.drift.seconds:.3g} s the start drifts: {self.drift.describe()}"
                       + ("" if self.drift.settled else " (still moving)"))
        dw = self.draws
        if dw is not None:
            out.append(f"  an AO-RRT tree of {dw.iterations} iterations ({dw.nodes} nodes"
                       + (", reached the goal" if dw.solved else "") + f"): its most-drawn 1 % of nodes are nearest "
                       f"to {_pct(dw.top_share)} of uniform targets; velocities carry {_pct(dw.velocity_share)} "
                       "of the target-to-nearest distance")
        if self.advice:
            out.append("advice:")
            out += [f"  - {a}" for a in self.advice]
        else:
            out.append("no advice: nothing stands out")
        return "\n".join(out)


def _pct(x: float) -> str:
    return f"{100 * x:.1f} %"


def _merge(a: tuple[float, float] | None, b: tuple[float, float] | None) -> tuple[float, float]:
    vals = [v for v in (a, b) if v is not None]
    return min(v[0] for v in vals), max(v[1] for v in vals)


def _names(problem: Problem) -> dict[int, str]:
    """Physics-state column -> coordinate name, for every coordinate with a feasibility bound."""
    from aomj.space import state_column_names

    return state_column_names(problem.model)


def _geom_name(m: mujoco.MjModel, g: int) -> str:
    n = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g)
    if n:
        return n
    b = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[g])) or f"body{int(m.geom_bodyid[g])}"
    return f"{b}/geom{g}"


def random_states(problem: Problem, rng: np.random.Generator, n: int) -> tuple[np.ndarray, int]:
    """``n`` physics states whose planning coordinates are uniform in the state box (the rest
    as at the start; quaternions normalised), keeping those inside the bounds and touching no
    obstacle. Returns them and how many were drawn and dropped."""
    p, m = problem, problem.model
    s = np.repeat(p.start_state[None], n, axis=0)
    s[:, p.space.columns] = p.space.sample(rng, n)
    for j in range(m.njnt):
        t = int(m.jnt_type[j])
        if t in (int(mujoco.mjtJoint.mjJNT_FREE), int(mujoco.mjtJoint.mjJNT_BALL)):
            a = 1 + int(m.jnt_qposadr[j]) + (3 if t == int(mujoco.mjtJoint.mjJNT_FREE) else 0)
            q = s[:, a : a + 4]
            norm = np.linalg.norm(q, axis=1, keepdims=True)
            s[:, a : a + 4] = np.where(norm > 1e-9, q / np.maximum(norm, 1e-9), np.array([1.0, 0, 0, 0]))
    keep = p.space.in_bounds(s)
    if len(p.obstacle_geoms):
        obs = set(p.obstacle_geoms.tolist())
        d = mujoco.MjData(m)
        for i in np.flatnonzero(keep):
            mujoco.mj_setState(m, d, s[i], STATE_SPEC)
            mujoco.mj_forward(m, d)
            if any(int(d.contact.geom1[c]) in obs or int(d.contact.geom2[c]) in obs for c in range(d.ncon)):
                keep[i] = False
    return s[keep], int(n - keep.sum())


def _replay_bad(problem: Problem, states: np.ndarray, controls: np.ndarray, first_bad: np.ndarray) -> np.ndarray:
    """The physics state at each extension's first bad state, from a plain ``mujoco.rollout``
    of its control (state index s is the state after s steps)."""
    m = problem.model
    T = int(first_bad.max())
    ctrl = np.repeat(controls[:, None, :], T, axis=1)
    out, _ = rollout.rollout(m, mujoco.MjData(m), np.ascontiguousarray(states), ctrl)
    return out[np.arange(len(states)), first_bad - 1]


def _contacts(problem: Problem, state: np.ndarray, d: mujoco.MjData) -> set[str]:
    """Geom pairs "a - obstacle" in contact at a physics state."""
    m = problem.model
    obs = set(problem.obstacle_geoms.tolist())
    mujoco.mj_setState(m, d, state, STATE_SPEC)
    mujoco.mj_forward(m, d)
    out = set()
    for c in range(d.ncon):
        g1, g2 = int(d.contact.geom1[c]), int(d.contact.geom2[c])
        if g1 in obs or g2 in obs:
            a, b = (g1, g2) if g2 in obs else (g2, g1)
            out.add(f"{_geom_name(m, a)} - {_geom_name(m, b)}")
    return out


def _population(problem: Problem, prop: Propagator, label: str, states: np.ndarray,
                rng: np.random.Generator, skipped: int = 0) -> Population:
    p = problem
    n = len(states)
    if n == 0:
        return Population(label, 0, 0, 0, 0, 0, {}, {}, {}, np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0), {}, skipped)
    controls = p.controls.sample(rng, n)
    steps = p.controls.sample_steps(rng, n)
    ext: Extensions = prop.propagate(states, np.zeros(n), controls, steps)
    coords: dict[str, int] = {}
    excursion: dict[str, tuple[float, float]] = {}
    pairs: dict[str, int] = {}
    bad = np.flatnonzero(~ext.feasible & (ext.out_of_bounds | ext.collided) & (ext.first_bad > 0))
    if len(bad):
        at = _replay_bad(p, states[bad], controls[bad], ext.first_bad[bad])
        names = _names(p)
        sp = p.space
        d = mujoco.MjData(p.model)
        for row, i in zip(at, bad):
            if ext.out_of_bounds[i]:
                v = row[sp.check_columns]
                for c, x, lo, hi in zip(sp.check_columns, v, sp.check_lower, sp.check_upper):
                    if not lo <= x <= hi:
                        k = names[int(c)]
                        coords[k] = coords.get(k, 0) + 1
                        e = excursion.get(k, (x, x))
                        excursion[k] = (float(min(e[0], x)), float(max(e[1], x)))
            if ext.collided[i]:
                for pair in _contacts(p, row, d):
                    pairs[pair] = pairs.get(pair, 0) + 1
    ok = ext.feasible
    x0 = p.space.project(states[ok])
    motion = p.space.distance(ext.x[ok], x0)
    g, _ = measured_goal(p)
    if g.kind in ("site", "position"):  # how far the goal's entity moves, in metres
        s0 = p.site_features(states[ok])
        goal_motion = np.linalg.norm(ext.sites[ok][:, g.columns] - s0[:, g.columns], axis=1)
    elif g.kind in ("box", "ball"):  # the metric over the goal's coordinates only
        dx = p.space.difference(ext.x[ok], x0)[:, g.columns]
        goal_motion = np.sqrt(np.einsum("ni,i,ni->n", dx, p.space.weights[g.columns], dx))
    else:  # another kind of goal: the whole metric
        goal_motion = motion
    nsteps = np.maximum(ext.steps[ok], 1)
    step_worst: dict[str, int] = {}
    if isinstance(g, BoxGoal):
        dx = np.abs(p.space.difference(ext.x[ok], x0)[:, g.columns]) / nsteps[:, None]
        shares = dx / np.where(g.half > 0, g.half, np.inf)
        step_share = shares.max(axis=1) if len(shares) else np.zeros(0)
        for i in (np.argmax(shares, axis=1) if len(shares) else []):
            k = p.space.names[g.columns[int(i)]]
            step_worst[k] = step_worst.get(k, 0) + 1
    elif g.kind in ("site", "position", "ball") and g.radius > 0:
        step_share = goal_motion / nsteps / g.radius
    else:  # no size to compare with
        step_share = np.zeros(len(goal_motion))
    return Population(label, n, int(ok.sum()), int(ext.collided.sum()), int(ext.out_of_bounds.sum()),
                      int(ext.diverged.sum()), dict(sorted(coords.items())), excursion, dict(sorted(pairs.items())),
                      motion, goal_motion, goal_motion / nsteps, step_share, step_worst, skipped)


def _part_size(problem: Problem, g: Goal) -> float:
    if g.kind in ("site", "position", "ball"):
        return float(g.radius)
    if isinstance(g, BoxGoal):
        return float(np.min(g.half * np.sqrt(problem.space.weights[g.columns])))
    return math.nan


def measured_goal(problem: Problem) -> tuple[Goal, str]:
    """The goal region whose size the probe compares motion with, and how to name it: the goal
    itself, or of an ``any`` / ``all`` goal the part (searched through nested ones) of smallest
    size, the one an extension most easily steps over."""
    g = problem.goal
    if not isinstance(g, CompoundGoal):
        return g, ""
    best: tuple[float, Goal, str] | None = None
    stack: list[tuple[Goal, str]] = [(g, "")]
    while stack:
        goal, label = stack.pop()
        if isinstance(goal, CompoundGoal):
            stack += [(part, f"{label}{goal.kind}[{i}].") for i, part in enumerate(goal.parts)]
            continue
        size = _part_size(problem, goal)
        if not math.isnan(size) and (best is None or size < best[0]):
            best = (size, goal, label.rstrip("."))
    if best is None:
        return g, ""
    return best[1], f" (part {best[2]}, the smallest)"


def goal_size(problem: Problem) -> tuple[float, str]:
    """The goal region's size where one extension's motion is measured: a position goal's
    radius (metres), a ball's radius (metric), a box's smallest half-width (metric); of an
    any / all goal, its smallest part's (:func:`measured_goal`)."""
    g, part = measured_goal(problem)
    size = _part_size(problem, g)
    if g.kind in ("site", "position", "ball"):
        return size, "radius" + part
    if isinstance(g, BoxGoal):
        return size, "smallest half-width in the metric" + part
    return math.nan, f"size (not measured for a {g.kind} goal)"


def check(problem: Problem, samples: int = 256, rng: np.random.Generator | None = None,
          seed: int | None = 0, nthread: int | None = 1, draws: int = draws_mod.ITERATIONS) -> ProbeReport:
    """Probe ``problem`` with ``samples`` random extensions from the start and as many from
    random states in the box, and grow an AO-RRT tree of ``draws`` iterations (0: none) to see
    where its draws go; see the module docstring. Randomness comes from ``rng`` (or a
    generator seeded with ``seed``)."""
    if rng is None:
        rng = np.random.default_rng(seed)
    p = problem
    # MuJoCo's warnings of unstable steps are the diverged share, not lines on stderr
    with collect(), Propagator(p, nthread=nthread) as prop:
        start = _population(p, prop, "start", np.repeat(p.start_state[None], samples, axis=0), rng)
        rs, skipped = random_states(p, rng, samples)
        rand = _population(p, prop, "random", rs, rng, skipped)
    size, what = goal_size(p)
    in_goal = bool(p.goal.contains(p.start_x, p.start_sites()))
    g, _ = measured_goal(p)
    if g.kind in ("site", "position"):
        moved = f"the goal's entity {getattr(g, 'entity', '')}"
    elif g.kind in ("box", "ball"):
        moved = "the goal's coordinates (" + ", ".join(p.space.names[i] for i in g.columns) + ", in the metric)"
    else:
        moved = "the state (in the metric)"
    dw = None if draws < 1 or in_goal else draws_mod.measure(p, rng, draws, nthread=nthread)
    report = ProbeReport(p.name, str(p.spec_path), start, rand, size, what, moved, in_goal,
                         drift=start_drift(p), draws=dw)
    report.advice = advise(p, report)
    return report


def start_drift(problem: Problem) -> Drift:
    """How the start's loose position coordinates (those no actuator moves) drift with the
    actuators idle (:func:`aomj.settle.drift`), over at least two of the longest extensions."""
    p = problem
    sp = p.space
    velocity = {n for n in sp.names if n.endswith(_SPEEDS)}
    widths = {n: float(hi - lo) for n, lo, hi in zip(sp.names, sp.lower, sp.upper) if n not in velocity}
    seconds = max(DRIFT_SECONDS, 2 * p.controls.max_steps * p.dt)
    return drift(p.model, p.start_state, widths, seconds, wrap=[n for n, w in zip(sp.names, sp.wrap) if w])


def _bound_of(problem: Problem, name: str) -> tuple[float, float] | None:
    names = _names(problem)
    sp = problem.space
    for c, lo, hi in zip(sp.check_columns, sp.check_lower, sp.check_upper):
        if names[int(c)] == name:
            return float(lo), float(hi)
    return None


def _joint_range(problem: Problem, name: str) -> tuple[float, float] | None:
    m = problem.model
    j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
    if j >= 0 and m.jnt_limited[j]:
        return float(m.jnt_range[j, 0]), float(m.jnt_range[j, 1])
    return None


def _box_diagonal(problem: Problem) -> float:
    sp = problem.space
    return float(np.sqrt(np.sum(sp.weights * (sp.upper - sp.lower) ** 2)))


def advise(problem: Problem, r: ProbeReport) -> list[str]:
    """Advice lines from a report: each names what stands out and the field to change."""
    p, s, rnd = problem, r.start, r.random
    out: list[str] = []
    if r.start_in_goal:
        out.append("the start state already lies in the goal: planning ends at once; move [goal] away from it")
    dr = r.drift
    if dr is not None and dr.moved:
        table = ", ".join(f"{toml_key(k)} = {v:g}" for k, v in dr.start_values().items())
        rest = ("where they come to rest" if dr.settled else
                f"where they are after {dr.seconds:.3g} s, still moving: check that they settle")
        out.append(f"the start is not at rest: with the actuators idle, {dr.describe()} within {dr.seconds:.3g} s "
                   "(no actuator moves these), so a plan starts from that motion; if the task means them at rest "
                   f"(a goal written against the start's numbers), set [start] qpos = {{ {table} }} ({rest})")
    held = caveats.mocap_advice(caveats.mocap_holds(p.model))
    if held:
        out.append(held)
    d = mujoco.MjData(p.model)
    mujoco.mj_setState(p.model, d, np.asarray(p.start_state, dtype=float), STATE_SPEC)
    outside = caveats.range_advice(caveats.outside_ranges(p.model, d.qpos), "the start")
    if outside:
        out.append(outside)
    if s.n and s.feasible == 0:
        out.append("no extension from the start is feasible: a planner cannot leave it (see the reasons above)")
    for k, cnt in sorted(s.coordinates.items(), key=lambda kv: -kv[1]):
        sh = s.share(cnt)
        if sh < ADVICE_SHARE:
            continue
        lo, hi = _bound_of(p, k) or (math.nan, math.nan)
        elo, ehi = s.excursion[k]
        msg = (f"{k} leaves its bound [{lo:.4g}, {hi:.4g}] in {100 * sh:.0f} % of extensions from the start "
               f"(reaching {elo:.4g} .. {ehi:.4g}): widen state.bounds.{toml_key(k)}")
        jr = _joint_range(p, k)
        if jr is not None and math.isclose(lo, jr[0]) and math.isclose(hi, jr[1]):
            msg += (f" past the joint range [{jr[0]:.4g}, {jr[1]:.4g}] (MuJoCo's joint limits are soft: a joint "
                    f"pushed into its limit passes it a little)")
        elif k.endswith(_SPEEDS):
            top = max(abs(elo), abs(ehi), abs(lo), abs(hi))
            msg += f" to about +-{1.5 * top:.3g}"
        msg += ", or shorten controls.duration"
        out.append(msg)
    for k, cnt in sorted(s.pairs.items(), key=lambda kv: -kv[1]):
        sh = s.share(cnt)
        if sh < ADVICE_SHARE:
            continue
        a, b = k.split(" - ")
        out.append(f"geom {a} touches obstacle {b} in {100 * sh:.0f} % of extensions from the start: if that contact "
                   f"is allowed, take {b} out of [obstacles]; else the start lies close to it")
    for pop in (s, rnd):
        if pop is rnd and pop.n and pop.share(pop.diverged) >= 0.01 and s.n and s.share(s.diverged) < 0.01:
            # a random state takes every velocity uniformly in its box; a plan reaches states by
            # rollouts from the start, which do not diverge here
            out.append(f"{100 * pop.share(pop.diverged):.0f} % of extensions from the random states diverge (MuJoCo's "
                       "instability warning or non-finite numbers), under 1 % from the start: random states take "
                       "every velocity uniformly in its box, and the guessed boxes can be faster than the model "
                       "moves (a muscle's force fades with its speed); a plan reaches states only by rollouts from "
                       "the start, so this matters where its tree gets that fast: bound the fastest joints' "
                       "speeds in [state.bounds], or take a smaller timestep")
            continue
        if pop.n and pop.share(pop.diverged) >= 0.01:
            out.append(f"{100 * pop.share(pop.diverged):.0f} % of extensions from the {pop.label} "
                       f"{'state' if pop.label == 'start' else 'states'} diverge (MuJoCo's instability warning or "
                       "non-finite numbers): a smaller timestep, the implicitfast integrator, or weaker controls")
    if rnd.n and rnd.share(rnd.collided) >= 0.5 and s.share(s.collided) < ADVICE_SHARE:
        most = max(rnd.pairs.items(), key=lambda kv: kv[1])[0] if rnd.pairs else "an obstacle"
        out.append(f"{100 * rnd.share(rnd.collided):.0f} % of extensions from random states collide (most: {most}): "
                   "the box reaches into obstacles; narrowing [state.bounds] there makes sampling cheaper")
    if rnd.n and s.share(s.out_of_bounds) < ADVICE_SHARE and rnd.share(rnd.out_of_bounds) >= 0.5:
        worst = max(rnd.coordinates.items(), key=lambda kv: kv[1])[0] if rnd.coordinates else "?"
        out.append(f"{100 * rnd.share(rnd.out_of_bounds):.0f} % of extensions from random states leave the box "
                   f"(most: {worst}): states near its edge are hard to extend; widen state.bounds there or shorten "
                   "controls.duration")
    speeds: dict[str, float] = {}
    # from random states only where they mostly leave the box (a state drawn at a bound's edge
    # often leaves it, whatever the bound)
    for pop in (s, rnd) if rnd.n and rnd.share(rnd.out_of_bounds) >= 0.5 else (s,):
        for k, cnt in pop.coordinates.items():
            if k.endswith(_SPEEDS) and pop.n:  # a guessed speed box bounds sampling only: never left
                speeds[k] = max(speeds.get(k, 0.0), pop.share(cnt))
    left = sorted((kv for kv in speeds.items() if kv[1] >= ADVICE_SHARE), key=lambda kv: -kv[1])
    if left:
        names = ", ".join(f"{k} {100 * sh:.0f} %" for k, sh in left)
        out.append(f"speed bounds stated in [state.bounds] end extensions ({names}): a stated bound is a feasibility "
                   "bound; where the task limits no such speed, leave the entry out (the loader then guesses a box "
                   "that bounds sampling only)")
    dw = r.draws
    if dw is not None and dw.concentrated():
        spans = ", ".join(f"{k} {dw.reached[k][0]:.3g} .. {dw.reached[k][1]:.3g} (box [{dw.box[k][0]:.4g}, "
                          f"{dw.box[k][1]:.4g}])" for k in dw.unreached())
        bounds = ", ".join(f"{toml_key(k)} = [{-v:g}, {v:g}]" for k, v in dw.suggested_bounds().items())
        out.append(f"AO-RRT's nearest-node draws concentrate: in a {dw.iterations}-iteration tree the most-drawn 1 % of "
                   f"nodes are nearest to {100 * dw.top_share:.0f} % of uniform targets, and velocities carry "
                   f"{100 * dw.velocity_share:.0f} % of the target-to-nearest distance, while the tree spans "
                   f"{spans}: AO-RRT keeps extending the few nodes at the tree's velocity edge; "
                   "plan with --planner ao-est (it draws by density). Bounding those speeds near what "
                   f"the tree reached, [state.bounds] {bounds}, spreads AO-RRT's draws, but a stated bound is also a "
                   "feasibility bound and sets the guessed durations")
    m = s.goal_motion
    if len(m):
        med = float(np.median(m))
        share = float(np.percentile(s.step_share, 90))
        if share > 1:
            if s.step_worst:
                k = max(s.step_worst.items(), key=lambda kv: kv[1])[0]
                what = f"{k} by up to {share:.3g} times its half-width in the goal box"
            else:
                what = f"{r.goal_motion_what} by up to {share:.3g} times the goal's radius"
            out.append(f"one timestep moves {what} (90 % of extensions from the start): a rollout can pass the goal "
                       "between two states; widen the goal there or take a smaller timestep")
        elif med < 0.1 * r.goal_size and float(np.median(s.motion)) < 0.005 * _box_diagonal(p):
            out.append(f"one extension moves {float(np.median(s.motion)):.3g} (median), under 0.5 % of the state box's diagonal "
                       f"({_box_diagonal(p):.3g} in the metric): lengthen controls.duration so that the tree spreads")
    return out


def cmd_check(args: argparse.Namespace) -> int:
    """``aomj check SPEC [--json] [--samples N] [--seed S]``."""
    report = check(load_problem(args.problem), samples=args.samples, seed=args.seed, draws=args.draws)
    print(json.dumps(report.to_json()) if args.json else report.text())
    return 0


def add_parser(sub: Any, parents: Sequence[argparse.ArgumentParser]) -> None:
    """Register ``aomj check`` on the CLI's subparsers."""
    p = sub.add_parser("check", parents=list(parents),
                       help="probe a problem with random extensions and say what would stop a planner")
    p.add_argument("problem", help="bundled problem name, path to a .toml spec, or an MJCF with keyframes start and goal")
    p.add_argument("--samples", type=_positive, default=256, help="extensions from the start, and from random states")
    p.add_argument("--seed", type=int, default=0, help="random seed (same seed, same report)")
    p.add_argument("--draws", type=_nonnegative, default=draws_mod.ITERATIONS,
                   help="AO-RRT iterations of the tree whose nearest-node draws are measured (0: none)")
    p.set_defaults(func=cmd_check)


def _at_least(lowest: int, what: str) -> Callable[[str], int]:
    """An argparse type: an integer of at least ``lowest`` (``what`` names such a number)."""

    def parse(s: str) -> int:
        try:
            v = int(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {s!r}") from None
        if v < lowest:
            raise argparse.ArgumentTypeError(f"expected {what}, got {s!r}")
        return v

    return parse


_positive = _at_least(1, "a positive integer")
_nonnegative = _at_least(0, "a non-negative integer")
