"""Guesses of a problem's numeric settings from its MuJoCo model alone.

When a spec is silent about the state box, the metric, w_c or the extension durations, these
pure functions derive them from the model: its joints and ranges, its actuators (gains,
transmissions, ctrlrange, force limits), its mass matrix, gravity, damping and size. Nothing
here simulates or draws random numbers; the same model gives the same guess.

The rules (each documented where it is computed):

* **position box**: a limited joint's range, widened on each side by ``LIMIT_MARGIN`` of its
  width (MuJoCo's joint limits are soft: a joint pushed into its limit passes it slightly); an
  unlimited hinge wraps on [-pi, pi]; an unlimited slide or a free joint's position spans the
  model's size (``stat.extent``) around its centre; quaternion components [-1, 1].
* **velocity bound** of a degree of freedom: the speed it reaches by accelerating at its full
  rate across half its position box and braking over the other half, ``sqrt(a W)``, where ``a``
  is the largest acceleration the actuators and gravity give it (from the inverse mass matrix
  at the start pose and with each hinge turned a quarter) and ``W`` its position width (2 pi
  for rotations); a damped one at most twice its terminal speed (force / damping); a
  velocity-servoed one 1.5 times its fastest command. Unpowered ones take the fastest bound of
  their kind (translation, rotation).
* **durations**: the longest extension is ``DURATION_SHARE`` of the median time a powered
  degree of freedom takes to cross its position box at its speed bound (among those the goal
  speaks of, where any is powered: see ``focus`` in :func:`guess`; one that only gravity moves,
  a door or a dropped box, counts only where no actuated one does), a velocity-servoed one's
  counting ``SERVO_TIMING`` of it (from rest at full effort, every powered one then covers the
  same share of its box in the longest extension: a servo moves at its command at once, a
  force-driven one accelerates), and at least ``ACTIVATION_SPAN`` times the slowest activation
  time constant of the actuators that drive them (a muscle's, a filter's: see
  :func:`activation_time`); the shortest a tenth of it (whole timesteps, at least one).
* **metric weights**: every position coordinate's box has the same size in the metric,
  ``w_i = (W_ref / W_i)^2`` with ``W_ref`` the narrowest position box (which keeps weight 1),
  except that translations (slides, free joints' positions) all count the narrowest
  translation box, so that the metric is the same in every direction in space;
  a velocity weighs as the position difference it makes over a mean extension ``T``: its
  position's weight times ``T^2``.
* **w_c**: 1, the paper's. :func:`matched_cost_weight` gives the alternative that makes the
  cost of a typical extension weigh as much as its typical motion in the metric.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from aomj.space import coordinate_names

#: a limited joint's box extends past its range by this share of the range on each side
LIMIT_MARGIN = 0.02
#: the longest extension is this share of the median box-crossing time
DURATION_SHARE = 0.75
#: the shortest extension is this share of the longest
MIN_DURATION_SHARE = 0.1
#: a velocity-servoed joint's speed bound is this multiple of its fastest command
SERVO_SPEED_MARGIN = 1.5
#: a velocity-servoed degree of freedom's crossing time counts this share of itself toward the
#: durations: it moves at its commanded speed at once where a force-driven one accelerates from
#: rest, and so in the longest extension both cover the same share of their box from rest at full
#: effort (``DURATION_SHARE^2 / 2``; without it a servo would cover ``DURATION_SHARE /
#: SERVO_SPEED_MARGIN``)
SERVO_TIMING = DURATION_SHARE / 2 * SERVO_SPEED_MARGIN
#: a damped joint's speed bound is at most this multiple of its terminal speed
TERMINAL_SPEED_MARGIN = 2.0
#: the longest extension is at least this multiple of the slowest activation time constant of
#: the actuators that drive the timed degrees of freedom (a muscle's, a filter's): a shorter one
#: ends before its command has changed the actuator's force much, so that its control barely
#: matters and the tree's branches differ little
ACTIVATION_SPAN = 2.0
#: the goal ball's radius around a keyframe, in the metric (a tenth of the narrowest box)
GOAL_RADIUS_SHARE = 0.1

_HINGE = int(mujoco.mjtJoint.mjJNT_HINGE)
_SLIDE = int(mujoco.mjtJoint.mjJNT_SLIDE)
_BALL = int(mujoco.mjtJoint.mjJNT_BALL)
_FREE = int(mujoco.mjtJoint.mjJNT_FREE)


@dataclass(frozen=True)
class Coordinate:
    """One state coordinate's guessed box and metric weight.

    Attributes:
        name: the coordinate's name (see docs/problem-format.md).
        joint: the joint it belongs to.
        kind: "hinge", "slide", "ball" or "free" (the joint's type).
        velocity: a qvel coordinate (else a qpos one).
        lower, upper: the guessed box.
        wrap: an SO(2) angle (an unlimited hinge).
        weight: the guessed metric weight.
        rate: how fast it can change (a position: its speed bound; a velocity: its
            acceleration bound).
        why: one line saying where the box comes from.
    """

    name: str
    joint: str
    kind: str
    velocity: bool
    lower: float
    upper: float
    wrap: bool
    weight: float
    rate: float
    why: str

    @property
    def width(self) -> float:
        return self.upper - self.lower


@dataclass(frozen=True)
class Guess:
    """Everything :func:`guess` derives from a model.

    Attributes:
        coordinates: every qpos and qvel coordinate, in MuJoCo's order (qpos first).
        duration: (shortest, longest) extension in seconds, whole timesteps.
        cost_weight: w_c (1, the paper's; see :func:`matched_cost_weight`).
        crossing_time: per degree of freedom, seconds to cross its position box at its speed bound.
        median_crossing: the median of ``crossing_time`` over the powered degrees of freedom
            (those the goal speaks of, where any is powered; a velocity-servoed one's times
            ``SERVO_TIMING``), which sets the durations.
        activation_time: the slowest activation time constant of the actuators that drive
            those degrees of freedom (0: none lags), whose ``ACTIVATION_SPAN`` multiple is the
            longest duration's floor.
        acceleration: per degree of freedom, the acceleration bound used.
        timestep: the model's timestep.
    """

    coordinates: tuple[Coordinate, ...]
    duration: tuple[float, float]
    cost_weight: float
    crossing_time: np.ndarray
    median_crossing: float
    acceleration: np.ndarray
    timestep: float
    activation_time: float = 0.0

    def coordinate(self, name: str) -> Coordinate:
        for c in self.coordinates:
            if c.name == name:
                return c
        raise KeyError(name)

    @property
    def names(self) -> list[str]:
        return [c.name for c in self.coordinates]


def round_sig(x: float, digits: int = 2) -> float:
    """``x`` rounded to ``digits`` significant digits (0 stays 0)."""
    if x == 0 or not math.isfinite(x):
        return float(x)
    return float(round(x, digits - 1 - int(math.floor(math.log10(abs(x))))))


def start_qpos(model: mujoco.MjModel) -> np.ndarray:
    """The start pose the guesses use: the keyframe ``start`` when the model has it, else qpos0."""
    kid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "start")
    return (model.key_qpos[kid] if kid >= 0 else model.qpos0).copy()


def _joint_name(model: mujoco.MjModel, j: int) -> str:
    return mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or f"joint{j}"


def actuator_force_bounds(model: mujoco.MjModel) -> np.ndarray:
    """(nu,) the largest force each actuator can exert: its gain times its largest command
    (times its command range for a servo, whose force is gain times an error within it),
    capped by its forcerange; an actuator without ctrlrange counts a unit command. A muscle's is
    its peak isometric force (``gainprm[2]``; where the MJCF leaves it out, ``scale / acc0`` as
    MuJoCo computes it): its ``gainprm[0]`` is the lower end of its operating length range."""
    m = model
    out = np.zeros(m.nu)
    for k in range(m.nu):
        lo, hi = m.actuator_ctrlrange[k] if m.actuator_ctrllimited[k] else (-1.0, 1.0)
        if int(m.actuator_gaintype[k]) == int(mujoco.mjtGain.mjGAIN_MUSCLE):
            f = float(m.actuator_gainprm[k, 2])  # at full activation, at its optimal length
            if f < 0:  # MuJoCo's rule (mju_muscleGain): scale / acc0
                f = float(m.actuator_gainprm[k, 3]) / max(float(m.actuator_acc0[k]), mujoco.mjMINVAL)
            if m.actuator_forcelimited[k]:
                f = min(f, float(np.max(np.abs(m.actuator_forcerange[k]))))
            out[k] = f
            continue
        gain = abs(float(m.actuator_gainprm[k, 0]))
        servo = int(m.actuator_biastype[k]) != int(mujoco.mjtBias.mjBIAS_NONE) and \
            (m.actuator_biasprm[k, 1] != 0 or m.actuator_biasprm[k, 2] != 0)
        f = gain * (hi - lo) if servo else gain * max(abs(lo), abs(hi))
        if m.actuator_forcelimited[k]:
            f = min(f, float(np.max(np.abs(m.actuator_forcerange[k]))))
        out[k] = f
    return out


def _velocity_servo_speed(model: mujoco.MjModel, moment: np.ndarray) -> np.ndarray:
    """(nv,) per degree of freedom the fastest speed a velocity servo on it commands (0: none).
    A velocity servo: affine bias ``-kv * velocity`` with gain ``kv``, no position term."""
    m = model
    out = np.zeros(m.nv)
    for k in range(m.nu):
        kv = float(m.actuator_gainprm[k, 0])
        if int(m.actuator_biastype[k]) != int(mujoco.mjtBias.mjBIAS_AFFINE) or m.actuator_biasprm[k, 1] != 0 \
                or kv == 0 or not np.isclose(m.actuator_biasprm[k, 2], -kv):
            continue
        lo, hi = m.actuator_ctrlrange[k] if m.actuator_ctrllimited[k] else (-1.0, 1.0)
        dofs = np.flatnonzero(moment[k] != 0)
        if len(dofs) == 1:  # a joint transmission: the joint's speed follows the command / gear
            out[dofs[0]] = max(out[dofs[0]], max(abs(lo), abs(hi)) / abs(moment[k, dofs[0]]))
    return out


def activation_time(model: mujoco.MjModel) -> np.ndarray:
    """(nu,) each actuator's slowest activation time constant in seconds, 0 where its force follows
    its command at once: a muscle's activation and deactivation constants (``dynprm[0:2]``, the
    slower), a filter's ``dynprm[0]``; an integrator or a user's dynamics has none."""
    m = model
    out = np.zeros(m.nu)
    for k in range(m.nu):
        dyn = int(m.actuator_dyntype[k])
        if dyn == int(mujoco.mjtDyn.mjDYN_MUSCLE):
            out[k] = max(float(m.actuator_dynprm[k, 0]), float(m.actuator_dynprm[k, 1]))
        elif dyn in (int(mujoco.mjtDyn.mjDYN_FILTER), int(mujoco.mjtDyn.mjDYN_FILTEREXACT)):
            out[k] = float(m.actuator_dynprm[k, 0])
    return out


def _moment(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    mom = np.zeros((model.nu, model.nv))
    if model.nu:
        mujoco.mju_sparse2dense(mom, data.actuator_moment, data.moment_rownnz, data.moment_rowadr,
                                data.moment_colind)
    return mom


def accelerations(model: mujoco.MjModel, qpos: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per degree of freedom: (actuator acceleration, gravity acceleration, generalised force).

    The actuators' bound is ``sum_k |(M^-1 J_k^T)_i| F_k`` (every actuator at its largest force,
    each with the sign that helps), gravity's ``|(M^-1 g(q))_i|``; the force is ``sum_k |J_ki| F_k``
    plus gravity's generalised force. Each is the largest over the start pose (``qpos``, default
    :func:`start_qpos`) and the poses with one hinge turned a quarter turn either way (within its
    range), at rest.
    """
    m = model
    q0 = start_qpos(m) if qpos is None else np.asarray(qpos, dtype=float)
    d = mujoco.MjData(m)
    poses = [q0]
    for j in range(m.njnt):
        if int(m.jnt_type[j]) == _HINGE:
            a = int(m.jnt_qposadr[j])
            for s in (0.5 * math.pi, -0.5 * math.pi):
                q = q0.copy()
                q[a] += s
                if m.jnt_limited[j]:
                    q[a] = np.clip(q[a], *m.jnt_range[j])
                poses.append(q)
    F = actuator_force_bounds(m)
    a_act, a_grav, force = np.zeros(m.nv), np.zeros(m.nv), np.zeros(m.nv)
    eye = np.eye(m.nv)
    minv = np.zeros((m.nv, m.nv))
    for q in poses:
        d.qpos[:] = q
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        mujoco.mj_solveM(m, d, minv, eye)
        mom = _moment(m, d)
        grav = d.qfrc_bias.copy()  # at rest: gravity (and nothing else)
        a_grav = np.maximum(a_grav, np.abs(minv @ grav))
        if m.nu:
            a_act = np.maximum(a_act, np.abs(minv @ mom.T) @ F)
            force = np.maximum(force, np.abs(mom.T) @ F + np.abs(grav))
        else:
            force = np.maximum(force, np.abs(grav))
    return a_act, a_grav, force


def _position_boxes(model: mujoco.MjModel) -> list[tuple[float, float, bool, str]]:
    """(lower, upper, wrap, why) per qpos coordinate."""
    m = model
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)  # qpos0: the joints' world anchors and axes
    half = 0.5 * float(m.stat.extent)
    centre = np.asarray(m.stat.center, dtype=float)
    out: list[tuple[float, float, bool, str]] = [(0.0, 0.0, False, "")] * m.nq
    for j in range(m.njnt):
        a = int(m.jnt_qposadr[j])
        t = int(m.jnt_type[j])
        if t in (_HINGE, _SLIDE) and m.jnt_limited[j]:
            lo, hi = (float(v) for v in m.jnt_range[j])
            pad = LIMIT_MARGIN * (hi - lo)
            out[a] = (lo - pad, hi + pad, False,
                      f"joint range [{lo:g}, {hi:g}] plus {LIMIT_MARGIN:.0%} each side (MuJoCo's limits are soft)")
        elif t == _HINGE:
            out[a] = (-math.pi, math.pi, True, "unlimited hinge: an angle, wrapped")
        elif t == _SLIDE:
            # the slide moves its body along the axis from where it sits at qpos0 (its ref)
            off = float(m.qpos0[a]) + float(np.dot(centre - d.xanchor[j], d.xaxis[j]))
            out[a] = (off - half, off + half, False, f"unlimited slide: the model's size ({2 * half:.3g}) "
                      "around its centre")
        elif t == _FREE:
            for k in range(3):
                out[a + k] = (centre[k] - half, centre[k] + half, False,
                              f"free position: the model's size ({2 * half:.3g}) around its centre")
            for k in range(3, 7):
                out[a + k] = (-1.0, 1.0, False, "quaternion component")
        else:  # ball
            for k in range(4):
                out[a + k] = (-1.0, 1.0, False, "quaternion component")
    return out


def _dof_widths(model: mujoco.MjModel, boxes: list[tuple[float, float, bool, str]]) -> tuple[np.ndarray, np.ndarray]:
    """Per degree of freedom: its position width and whether it rotates."""
    m = model
    width = np.zeros(m.nv)
    rot = np.zeros(m.nv, dtype=bool)
    for j in range(m.njnt):
        a, v, t = int(m.jnt_qposadr[j]), int(m.jnt_dofadr[j]), int(m.jnt_type[j])
        if t in (_HINGE, _SLIDE):
            width[v] = boxes[a][1] - boxes[a][0]
            rot[v] = t == _HINGE
        elif t == _FREE:
            for k in range(3):
                width[v + k] = boxes[a + k][1] - boxes[a + k][0]
            width[v + 3 : v + 6] = 2 * math.pi
            rot[v + 3 : v + 6] = True
        else:
            width[v : v + 3] = 2 * math.pi
            rot[v : v + 3] = True
    return width, rot


def guess(model: mujoco.MjModel, qpos: np.ndarray | None = None,
          bounds: Mapping[str, tuple[float, float]] | None = None,
          planning: Sequence[str] | None = None, focus: np.ndarray | None = None) -> Guess:
    """Guess the box, metric weights, durations and w_c of every coordinate of ``model``.

    ``qpos``: the start pose the accelerations are taken at (default :func:`start_qpos`).
    ``bounds``: boxes a spec fixes, by coordinate name: a position's replaces its guessed box
    (and so its speed bound and the weights), a velocity's is its speed bound
    (``max(|lower|, |upper|)``). ``planning``: the planning coordinates; when given, the
    durations come from the powered degrees of freedom among theirs and the metric's reference
    box is the narrowest of their position boxes (each falls back to the whole model's where
    the planning coordinates have none). ``focus``: (nv,) the degrees of freedom the goal speaks
    of (:func:`body_dofs` of its entities, or its coordinates'); when any of them is powered, the
    durations come from the powered ones among them, so that the longest extension moves what
    the goal measures by the same share of its box as it moves a powered joint (a walker's
    torso, carried by its legs, rather than the legs alone). A degree of freedom that only
    gravity moves (no actuator drives it and the spec bounds no speed of it: a door, a dropped
    box) is timed only where no actuated one is: gravity barely turning a door's hinge would
    make every extension minutes long.
    """
    m = model
    qpos_names, qvel_names = coordinate_names(m)
    stated = dict(bounds or {})
    boxes = _position_boxes(m)
    for i, n in enumerate(qpos_names):
        if n in stated:
            lo, hi = (float(v) for v in stated[n])
            boxes[i] = (lo, hi, boxes[i][2] and (lo, hi) == (-math.pi, math.pi),
                        boxes[i][3] if boxes[i][3] == "quaternion component" else f"the spec's bound [{lo:g}, {hi:g}]")
    width, rot = _dof_widths(m, boxes)
    a_act, a_grav, force = accelerations(m, qpos)
    # round-off through a transmission (a tendon's coupling) is no actuation
    for arr in (a_act, a_grav, force):
        arr[arr <= 1e-9 * max(float(arr.max(initial=0.0)), 1.0)] = 0.0
    acc = a_act + a_grav
    mom = _moment(m, _data_at(m, start_qpos(m) if qpos is None else qpos))
    servo = _velocity_servo_speed(m, mom)
    with np.errstate(over="ignore", invalid="ignore"):  # a degenerate model's accelerations overflow
        speed = np.sqrt(acc * width)
    speed[~np.isfinite(speed)] = 0.0  # no usable bound: filled in below as an unpowered one's
    why = [f"sqrt(a W): a = {a:.3g} (actuators {aa:.3g} + gravity {ag:.3g}), W = {w:.3g}"
           for a, aa, ag, w in zip(acc, a_act, a_grav, width)]
    damp = m.dof_damping
    for i in range(m.nv):
        if damp[i] > 0 and force[i] > 0:
            term = TERMINAL_SPEED_MARGIN * force[i] / damp[i]
            if term < speed[i]:
                speed[i] = term
                why[i] = f"{TERMINAL_SPEED_MARGIN:g} x terminal speed force / damping = {force[i]:.3g} / {damp[i]:.3g}"
        if servo[i] > 0:
            speed[i] = SERVO_SPEED_MARGIN * servo[i]
            why[i] = f"{SERVO_SPEED_MARGIN:g} x the velocity servo's fastest command {servo[i]:.3g}"
    unpowered = speed <= 0
    for kind in (False, True):  # unpowered ones: the fastest of their kind
        mask = rot == kind
        powered = mask & ~unpowered
        fill = float(speed[powered].max()) if powered.any() else (2 * math.pi if kind else float(m.stat.extent))
        for u in np.flatnonzero(mask & (speed <= 0)):
            speed[u] = fill
            why[u] = ("unpowered: the fastest " + ("rotation" if kind else "translation") + " bound"
                      if powered.any() else "unpowered: one box width a second")
    speed = np.array([round_sig(v) for v in speed])
    vel_box = [(-float(v), float(v)) for v in speed]
    for i, n in enumerate(qvel_names):  # a velocity bound the spec states is the speed bound
        if n in stated:
            lo, hi = (float(v) for v in stated[n])
            vel_box[i] = (lo, hi)
            speed[i] = max(abs(lo), abs(hi))
            unpowered[i] = speed[i] <= 0
            why[i] = f"the spec's bound [{lo:g}, {hi:g}]"
    crossing = width / np.where(speed > 0, speed, np.inf)
    dt = float(m.opt.timestep)
    timed_mask = ~unpowered
    if planning is not None:  # the degrees of freedom the planning coordinates speak of
        planned = coordinate_dofs(m, planning)
        if (planned & ~unpowered).any():
            timed_mask = planned & ~unpowered
    # a degree of freedom that only gravity moves (no actuator drives it, directly or through
    # the mass matrix as legs push a torso, and the spec bounds no speed of it: a door, a dropped
    # box) sets no extension's length where an actuated one can: its free fall across its box
    # can take minutes, and the actuators that reach it are timed by their own crossings
    stated_speed = np.array([n in stated for n in qvel_names], dtype=bool)
    falls = (a_act <= 0) & (servo <= 0) & ~stated_speed
    if (timed_mask & ~falls).any():
        timed_mask = timed_mask & ~falls
    # the goal's degrees of freedom, where one of them is timed
    if focus is not None and (np.asarray(focus, dtype=bool) & timed_mask).any():
        timed_mask = np.asarray(focus, dtype=bool) & timed_mask
    # the median over the powered degrees of freedom (an unpowered one's bound is borrowed), a
    # velocity servo's crossing scaled by SERVO_TIMING
    timing = np.where(servo > 0, SERVO_TIMING * crossing, crossing)
    timed = timing[timed_mask] if timed_mask.any() else timing
    median = float(np.median(timed)) if m.nv else dt / DURATION_SHARE
    dmax = DURATION_SHARE * median
    # an actuator whose force lags its command (a muscle's activation) sets a floor
    lag_mask = timed_mask if timed_mask.any() else np.ones(m.nv, dtype=bool)
    drives = (np.abs(mom[:, lag_mask]) > 0).any(axis=1) if m.nu else np.zeros(0, dtype=bool)
    tau = float(activation_time(m)[drives].max(initial=0.0))
    dmax = max(dmax, ACTIVATION_SPAN * tau)
    dmax = max(dt, round(round_sig(dmax) / dt) * dt)
    dmin = max(dt, round(round_sig(MIN_DURATION_SHARE * dmax) / dt) * dt)
    if dmin > dmax:
        dmin = dmax

    # metric: every box the same size; the narrowest position box keeps weight 1. A quaternion
    # component changes by half the rotation angle, so its [-1, 1] weighs as a box of width pi
    # (the same metric for a turn as a hinge's [-pi, pi] gets)
    quat = np.array([b[3] == "quaternion component" for b in boxes], dtype=bool)
    metric_w = np.array([math.pi if q else hi - lo for (lo, hi, _, _), q in zip(boxes, quat)])
    ref_mask = ~quat
    if planning is not None:
        in_plan = np.array([n in set(planning) for n in qpos_names], dtype=bool)
        if (in_plan & ~quat).any():
            ref_mask = in_plan & ~quat
    # translations (slides, free joints' positions) are metres along any axis: they share the
    # narrowest translation box, so that the metric is the same in every direction in space
    trans = np.zeros(m.nq, dtype=bool)
    for j in range(m.njnt):
        t, a = int(m.jnt_type[j]), int(m.jnt_qposadr[j])
        if t == _SLIDE:
            trans[a] = True
        elif t == _FREE:
            trans[a : a + 3] = True
    if trans.any():
        pick = trans & ref_mask if (trans & ref_mask).any() else trans
        metric_w[trans] = float(metric_w[pick].min())
    ref = float(metric_w[ref_mask].min()) if ref_mask.any() else math.pi
    jtype = {_HINGE: "hinge", _SLIDE: "slide", _BALL: "ball", _FREE: "free"}
    q_jnt = np.zeros(m.nq, dtype=int)
    v_jnt = np.zeros(m.nv, dtype=int)
    rate_q = np.zeros(m.nq)
    for j in range(m.njnt):
        t, a, v = int(m.jnt_type[j]), int(m.jnt_qposadr[j]), int(m.jnt_dofadr[j])
        nq, nv = {_FREE: (7, 6), _BALL: (4, 3)}.get(t, (1, 1))
        q_jnt[a : a + nq] = j
        v_jnt[v : v + nv] = j
        if t in (_HINGE, _SLIDE):
            rate_q[a] = speed[v]
        elif t == _FREE:
            rate_q[a : a + 3] = speed[v : v + 3]
            rate_q[a + 3 : a + 7] = 0.5 * speed[v + 3 : v + 6].max()
        else:
            rate_q[a : a + 4] = 0.5 * speed[v : v + 3].max()
    coords: list[Coordinate] = []
    for i, (lo, hi, wrap, w) in enumerate(boxes):
        j = int(q_jnt[i])
        coords.append(Coordinate(qpos_names[i], _joint_name(m, j), jtype[int(m.jnt_type[j])], False,
                                 round_sig(lo, 4), round_sig(hi, 4), wrap, round_sig((ref / metric_w[i]) ** 2),
                                 float(rate_q[i]), w))
    # a velocity difference weighs as the position difference it makes over a mean extension T:
    # its position's weight times T^2 (a turn of a ball or free joint: a quaternion component's
    # weight times (T / 2)^2, as a component moves by half the angle)
    T = 0.5 * (dmin + dmax)
    w_pos = np.zeros(m.nv)
    for j in range(m.njnt):
        t, a, v = int(m.jnt_type[j]), int(m.jnt_qposadr[j]), int(m.jnt_dofadr[j])
        if t in (_HINGE, _SLIDE):
            w_pos[v] = coords[a].weight
        elif t == _FREE:
            w_pos[v : v + 3] = [coords[a + k].weight for k in range(3)]
            w_pos[v + 3 : v + 6] = coords[a + 3].weight / 4
        else:
            w_pos[v : v + 3] = coords[a].weight / 4
    for i in range(m.nv):
        j = int(v_jnt[i])
        lo, hi = vel_box[i]
        coords.append(Coordinate(qvel_names[i], _joint_name(m, j), jtype[int(m.jnt_type[j])], True, lo, hi, False,
                                 round_sig(w_pos[i] * T * T), float(acc[i]), why[i]))
    return Guess(coordinates=tuple(coords), duration=(round_sig(dmin, 3), round_sig(dmax, 3)), cost_weight=1.0,
                 crossing_time=crossing, median_crossing=median, acceleration=acc, timestep=dt,
                 activation_time=tau)


def body_dofs(model: mujoco.MjModel, body: int) -> np.ndarray:
    """(nv,) mask of the degrees of freedom that move ``body``: its own joints' and its
    ancestors'."""
    m = model
    chain = set()
    b = int(body)
    while b > 0:
        chain.add(b)
        b = int(m.body_parentid[b])
    out = np.zeros(m.nv, dtype=bool)
    sizes = {_FREE: 6, _BALL: 3}
    for j in range(m.njnt):
        if int(m.jnt_bodyid[j]) in chain:
            v = int(m.jnt_dofadr[j])
            out[v : v + sizes.get(int(m.jnt_type[j]), 1)] = True
    return out


def coordinate_dofs(model: mujoco.MjModel, names: Sequence[str]) -> np.ndarray:
    """(nv,) mask of the degrees of freedom the named qpos / qvel coordinates move along
    (a quaternion component: its ball or free joint's rotations); unknown names are skipped."""
    m = model
    qpos_names, qvel_names = coordinate_names(m)
    q_dof = _qpos_dof(m)
    out = np.zeros(m.nv, dtype=bool)
    qi = {n: i for i, n in enumerate(qpos_names)}
    vi = {n: i for i, n in enumerate(qvel_names)}
    for n in names:
        if n in vi:
            out[vi[n]] = True
        elif n in qi:
            d = int(q_dof[qi[n]])
            if d >= 0:
                out[d] = True
            else:  # a quaternion component
                for j in range(m.njnt):
                    t, a, v = int(m.jnt_type[j]), int(m.jnt_qposadr[j]), int(m.jnt_dofadr[j])
                    lo = a + (3 if t == _FREE else 0)
                    if t in (_FREE, _BALL) and lo <= qi[n] < lo + 4:
                        out[v + (3 if t == _FREE else 0) : v + (6 if t == _FREE else 3)] = True
    return out


def _qpos_dof(model: mujoco.MjModel) -> np.ndarray:
    """(nq,) the degree of freedom each qpos coordinate moves along (a hinge's or slide's, a
    free joint's translations); -1 for quaternion components."""
    m = model
    out = np.full(m.nq, -1, dtype=int)
    for j in range(m.njnt):
        t, a, v = int(m.jnt_type[j]), int(m.jnt_qposadr[j]), int(m.jnt_dofadr[j])
        if t in (_HINGE, _SLIDE):
            out[a] = v
        elif t == _FREE:
            out[a : a + 3] = np.arange(v, v + 3)
    return out


def _data_at(model: mujoco.MjModel, qpos: np.ndarray) -> mujoco.MjData:
    d = mujoco.MjData(model)
    d.qpos[:] = qpos
    mujoco.mj_forward(model, d)
    return d


def matched_cost_weight(g: Guess, cost_rate: float = 1.0) -> float:
    """w_c so that the cost of a typical extension weighs as much in the state-cost metric as
    the motion of a typical extension in the state metric.

    A typical extension lasts the mean duration T and moves each position coordinate by a
    quarter of what its speed bound allows (random controls rarely push one way all along):
    ``d = sqrt(sum_i w_i (rate_i T / 4)^2)`` over the position coordinates. It costs
    ``cost_rate * T`` (a time cost: 1 a second). Then ``w_c = (d / (cost_rate T))^2``.
    """
    T = 0.5 * (g.duration[0] + g.duration[1])
    d = math.sqrt(sum(c.weight * (c.rate * T / 4) ** 2 for c in g.coordinates if not c.velocity))
    if cost_rate <= 0 or T <= 0 or d == 0:
        return 1.0
    return round_sig((d / (cost_rate * T)) ** 2)


def contain(g: Guess, qpos: np.ndarray, qvel: np.ndarray, what: str, share: float = 0.05) -> Guess:
    """``g`` with every (unwrapped) box widened, where needed, to hold the state ``(qpos, qvel)``
    with ``share`` of the box to spare (a keyframe the problem starts or ends in must lie inside
    its bounds); ``what`` names the state in the widened boxes' ``why``."""
    values = np.concatenate([np.asarray(qpos, dtype=float), np.asarray(qvel, dtype=float)])
    out = []
    for c, v in zip(g.coordinates, values):
        if c.wrap or c.lower <= v <= c.upper:
            out.append(c)
            continue
        pad = share * c.width
        lo, hi = min(c.lower, v - pad), max(c.upper, v + pad)
        if c.velocity:  # velocity boxes stay symmetric
            hi = max(abs(lo), abs(hi))
            lo = -hi
        out.append(Coordinate(c.name, c.joint, c.kind, c.velocity, round_sig(lo, 4), round_sig(hi, 4), False,
                              c.weight, c.rate, f"{c.why}; widened to hold {what} ({v:.4g})"))
    return Guess(tuple(out), g.duration, g.cost_weight, g.crossing_time, g.median_crossing, g.acceleration, g.timestep,
                 g.activation_time)
