"""``[model_edits]``: changes aomj makes to the MJCF with MjSpec before it compiles it, so that
planning, replay, export and the recording all see the same edited model (the edits are part of
the spec, and so of the digest a trajectory pins).

``mocap_stages = [{ body = "NAME", speed = V }]`` turns each named mocap body into an x-y-z
stage: the body stops being a mocap body and slides along the world's x, y and z axes on three
slide joints ``NAME_x``, ``NAME_y``, ``NAME_z`` (at 0 where the MJCF places it), each driven by a
velocity servo ``NAME_vx``, ``NAME_vy``, ``NAME_vz`` commanding [-V, V] m/s. This is what a
suite's Python does when it moves a mocap body by a commanded velocity each step (metaworld's
hand). The stage:

* weighs what its welds hold: the mass of the bodies the joints holding each welded body move
  (at least :data:`MIN_STAGE_MASS`), so the weld neither drags a light stage around nor lets a
  heavy one run ahead;
* is gravity-compensated (``gravcomp = 1``): it keeps its height at zero command;
* servos its velocity with the time constant :data:`SERVO_STEPS` timesteps (gain = mass /
  (SERVO_STEPS x timestep)), which the explicit Euler integrator keeps stable (what it holds
  and nothing else carries sinks it at that weight / gain);
* does not rotate: a weld keeps the held body's orientation where the start puts it.

Every active weld or connect constraint between the stage and another body is re-anchored at
the start: the constraint holds the other body where the start places it relative to the stage
(:func:`anchor_holds`; a weld between two sites keeps the MJCF's pose), so a plan starts at
rest instead of with the jerk of a weld whose reference pose (the MJCF's, or qpos0's) the start
does not satisfy.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from aomj.caveats import MocapHold, mocap_holds
from aomj.spec.fields import Field

#: the stage's velocity servo time constant, in model timesteps
SERVO_STEPS = 2

#: the lightest stage, kg (a stage that holds nothing, or only a massless body)
MIN_STAGE_MASS = 1.0

#: the stage's axes: the world's
AXES = ("x", "y", "z")


@dataclass(frozen=True)
class MocapStage:
    """A mocap body made a velocity-servoed x-y-z stage.

    Attributes:
        body: the body's name.
        speed: the fastest commanded speed along each axis, m/s.
        joints: its slide joints along world x, y, z.
        actuators: their velocity servos.
        mass: the stage's mass, kg.
        gain: the servos' velocity gain, N s/m.
        holds: the weld and connect constraints it re-anchors at the start (model indices).
    """

    body: str
    speed: float
    joints: tuple[str, ...]
    actuators: tuple[str, ...]
    mass: float
    gain: float
    holds: tuple[int, ...]


def _mat(quat: np.ndarray) -> np.ndarray:
    """The 3x3 rotation matrix of a unit quaternion (w x y z)."""
    flat = np.zeros(9)
    mujoco.mju_quat2Mat(flat, np.asarray(quat, dtype=float))
    return flat.reshape(3, 3)


def _held_mass(model: mujoco.MjModel, hold: MocapHold) -> float:
    """The mass the joints that hold ``hold.body`` move: the subtree of its outermost ancestor
    with a joint (0 where no joint moves it)."""
    b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, hold.body)
    top = -1
    while b > 0:
        if model.body_jntnum[b] > 0:
            top = b
        b = int(model.body_parentid[b])
    return float(model.body_subtreemass[top]) if top > 0 else 0.0


def read_model_edits(f: Field, mspec: mujoco.MjSpec, model: mujoco.MjModel) -> list[MocapStage]:
    """Read ``[model_edits]`` and apply it to ``mspec`` (in place); ``model`` is ``mspec``
    compiled as the MJCF has it (for names, masses and the timestep)."""
    if not f.present:
        return []
    f.table().keys({"mocap_stages"})
    items = f["mocap_stages"].items(what="a list of { body = NAME, speed = m/s } tables")
    mocaps = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or f"body{b}"
              for b in range(model.nbody) if model.body_mocapid[b] >= 0]
    joints = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(model.njnt)}
    actuators = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in range(model.nu)}
    holds = mocap_holds(model)
    stages: list[MocapStage] = []
    for item in items:
        item.table().keys({"body", "speed"})
        bf = item["body"]
        if bf.present and isinstance(bf.value, str) and bf.value not in mocaps and \
                mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, bf.value) >= 0:
            raise bf.err(f"body {bf.value!r} is not a mocap body (mocap=\"true\"); "
                         f"the model's mocap bodies: {', '.join(mocaps) or '(none)'}")
        name = bf.name(mocaps, "mocap body")
        if any(s.body == name for s in stages):
            raise bf.err(f"mocap body {name!r} is staged twice")
        speed = item["speed"].number(positive=True)
        jnames = tuple(f"{name}_{a}" for a in AXES)
        anames = tuple(f"{name}_v{a}" for a in AXES)
        for n in jnames:
            if n in joints:
                raise bf.err(f"the model already has a joint {n!r}, the name of the stage's {n[-1]} joint")
        for n in anames:
            if n in actuators:
                raise bf.err(f"the model already has an actuator {n!r}, the name of a stage servo")
        mine = [h for h in holds if h.mocap == name]
        mass = max(MIN_STAGE_MASS, sum(_held_mass(model, h) for h in mine))
        gain = mass / (SERVO_STEPS * float(model.opt.timestep))
        bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
        rot = _mat(model.body_quat[bid])  # body frame -> world (a mocap body's parent is the world)
        body = mspec.body(name)
        body.mocap = False
        body.gravcomp = 1.0
        body.explicitinertial = True
        body.mass = mass
        body.ipos = [0.0, 0.0, 0.0]
        body.iquat = [1.0, 0.0, 0.0, 0.0]
        body.inertia = [0.4 * mass * 0.05 ** 2] * 3  # a 5-cm ball's: only slide joints move it
        for k, (jn, an) in enumerate(zip(jnames, anames)):
            j = body.add_joint(name=jn, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=rot[k])  # world axis k in the body frame
            j.limited = mujoco.mjtLimited.mjLIMITED_FALSE
            j.damping = np.zeros_like(np.asarray(j.damping))
            j.stiffness = np.zeros_like(np.asarray(j.stiffness))
            j.armature = 0.0
            j.frictionloss = 0.0
            act = mspec.add_actuator(name=an, target=jn, trntype=mujoco.mjtTrn.mjTRN_JOINT)
            act.set_to_velocity(kv=gain)
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
            act.ctrlrange = [-speed, speed]
            act.forcelimited = mujoco.mjtLimited.mjLIMITED_FALSE
        stages.append(MocapStage(name, speed, jnames, anames, mass, gain,
                                 tuple(h.index for h in mine if not h.between_sites)))
    return stages


def anchor_holds(model: mujoco.MjModel, stages: list[MocapStage], qpos: np.ndarray) -> dict[int, np.ndarray]:
    """The data of each staged constraint (``model.eq_data`` rows, by index) that holds at
    ``qpos``: a weld's relative pose, a connect's second anchor, as ``model`` (compiled with the
    stages) has them there. Written into ``model``; :func:`set_anchors` writes them into another
    compile of the same spec (MuJoCo's compiler computes a connect's second anchor itself)."""
    out: dict[int, np.ndarray] = {}
    d = mujoco.MjData(model)
    d.qpos[:] = qpos
    mujoco.mj_kinematics(model, d)
    for s in stages:
        for e in s.holds:
            b1, b2 = int(model.eq_obj1id[e]), int(model.eq_obj2id[e])
            p1, q1, p2, q2 = d.xpos[b1], d.xquat[b1], d.xpos[b2], d.xquat[b2]
            r1, r2 = _mat(q1), _mat(q2)
            data = np.array(model.eq_data[e], dtype=float)
            if int(model.eq_type[e]) == int(mujoco.mjtEq.mjEQ_WELD):
                # the weld's point (data[0:3], in obj2's frame) at obj1's frame + R1 relpos, and
                # obj2 turned by obj1's orientation times relquat
                data[3:6] = r1.T @ (p2 + r2 @ data[0:3] - p1)
                neg = np.zeros(4)
                mujoco.mju_negQuat(neg, q1)
                rel = np.zeros(4)
                mujoco.mju_mulQuat(rel, neg, q2)
                data[6:10] = rel
            else:  # connect: obj1's anchor (data[0:3]) and obj2's (data[3:6]) at one point
                data[3:6] = r2.T @ (p1 + r1 @ data[0:3] - p2)
            out[e] = data
    set_anchors(model, out)
    return out


def set_anchors(model: mujoco.MjModel, anchors: dict[int, np.ndarray]) -> None:
    """Write :func:`anchor_holds`' constraint data into ``model``."""
    for e, data in anchors.items():
        model.eq_data[e] = data
