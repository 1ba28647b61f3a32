"""``[start]``: the start state, from a keyframe (``keyframe``, default the model's ``start``
keyframe, else qpos0 and zero velocity) with joints or coordinates set by name, or whole
qpos / qvel vectors; and the checks that it is in bounds and touches no obstacle.
"""

from __future__ import annotations

import mujoco
import numpy as np

from aomj.space import STATE_SPEC, StateSpace
from aomj.spec.fields import Field
from aomj.spec.model import ModelNames

_WIDTH = {int(mujoco.mjtJoint.mjJNT_FREE): (7, 6), int(mujoco.mjtJoint.mjJNT_BALL): (4, 3),
          int(mujoco.mjtJoint.mjJNT_HINGE): (1, 1), int(mujoco.mjtJoint.mjJNT_SLIDE): (1, 1)}


def read_start(start: Field, model: mujoco.MjModel, names: ModelNames) -> np.ndarray:
    """The FULLPHYSICS start state (time 0) of ``model`` (the model with aomj's sensors)."""
    start.table().keys({"keyframe", "qpos", "qvel"})
    d = mujoco.MjData(model)
    if start.has("keyframe"):
        key = start["keyframe"].name([k for k in names.keyframes if k], "keyframe")
        mujoco.mj_resetDataKeyframe(model, d, names.keyframes.index(key))
    else:
        kid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "start")
        if kid >= 0:
            mujoco.mj_resetDataKeyframe(model, d, kid)
        else:
            mujoco.mj_resetData(model, d)
    _set(start["qpos"], d.qpos, names, velocity=False)
    _set(start["qvel"], d.qvel, names, velocity=True)
    d.time = 0.0
    s = np.zeros(mujoco.mj_stateSize(model, STATE_SPEC))
    mujoco.mj_getState(model, d, s, STATE_SPEC)
    return s


def _set(f: Field, out: np.ndarray, names: ModelNames, velocity: bool) -> None:
    """Write ``qpos`` / ``qvel`` from a whole vector or a table of joints and coordinates."""
    if not f.present:
        return
    if isinstance(f.value, list):
        out[:] = f.numbers(len(out))
        return
    m = names.model
    coords = names.qvel_names if velocity else names.qpos_names
    adr = m.jnt_dofadr if velocity else m.jnt_qposadr
    valid = names.joints + coords
    for key, v in f.table().entries():
        if key in coords:
            out[coords.index(key)] = v.number()
            continue
        if key not in names.joints:
            raise f.unknown("joint or " + ("qvel" if velocity else "qpos") + " coordinate", key, valid)
        j = names.joints.index(key)
        width = _WIDTH[names.joint_type(j)][1 if velocity else 0]
        a = int(adr[j])
        if width == 1:
            out[a] = v.number()
            continue
        vals = v.numbers(width)
        if not velocity:  # ball: a quaternion; free: a position and a quaternion
            q = vals[-4:]
            norm = float(np.linalg.norm(q))
            if norm < 1e-9:
                raise v.err("the quaternion (w, x, y, z) of a ball or free joint cannot be zero")
            vals[-4:] = q / norm
        out[a : a + width] = vals


def check_start(start: np.ndarray, space: StateSpace, model: mujoco.MjModel, forbidden: np.ndarray,
                names: ModelNames, where: Field) -> None:
    """The start state must satisfy the feasibility bounds and touch no obstacle."""
    if not space.in_bounds(start):
        v = start[space.check_columns]
        coord = {c: n for n, c in names.col_of.items()}
        out = [f"{coord[c]}={x:g} not in [{lo:g}, {hi:g}]" for c, x, lo, hi in
               zip(space.check_columns, v, space.check_lower, space.check_upper) if not lo <= x <= hi]
        raise where.err("start state out of bounds: " + "; ".join(out))
    if not forbidden.any():
        return
    d = mujoco.MjData(model)
    mujoco.mj_setState(model, d, start, STATE_SPEC)
    mujoco.mj_forward(model, d)
    for i in range(d.ncon):
        g1, g2 = int(d.contact.geom1[i]), int(d.contact.geom2[i])
        if g1 >= 0 and g2 >= 0 and forbidden[g1, g2]:
            n1, n2 = names.geoms[g1], names.geoms[g2]
            raise where.err(f"start state in collision: geom {n1!r} touches geom {n2!r}, a contact "
                            "[obstacles] makes infeasible")
