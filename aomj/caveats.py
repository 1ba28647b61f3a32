"""What in a model keeps a plan from doing what the model's joints and actuators suggest: pure
functions of the compiled model and a start pose, which `aomj init` writes as comments and
`aomj check` as advice.

* :func:`mocap_holds`: bodies welded (or connected) by an active equality constraint to a mocap
  body. A mocap body moves only where code sets ``data.mocap_pos`` / ``mocap_quat`` (metaworld
  moves its Sawyer's hand so); aomj's controls are the actuators' and the mocap pose stays
  where the start puts it, so the joints that move a held body stay where the constraint holds
  them.
* :func:`outside_ranges`: limited joints the start places outside their range (robosuite's arms
  at qpos0): MuJoCo's limit pushes them back at once, so the plan starts with that jerk.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

_OBJ = mujoco.mjtObj
_HOLDS = (int(mujoco.mjtEq.mjEQ_WELD), int(mujoco.mjtEq.mjEQ_CONNECT))


def _name(m: mujoco.MjModel, obj: mujoco.mjtObj, i: int, kind: str) -> str:
    return mujoco.mj_id2name(m, obj, i) or f"{kind}{i}"


@dataclass(frozen=True)
class MocapHold:
    """A body held by an equality constraint to a mocap body.

    Attributes:
        equality: the constraint's name (``equality N`` where it has none).
        mocap: the mocap body's name.
        body: the held body's name.
        joints: the joints that move the held body (its own and its ancestors').
        index: the constraint's index in the model.
        between_sites: whether the constraint names two sites (of these bodies), not the bodies.
    """

    equality: str
    mocap: str
    body: str
    joints: tuple[str, ...]
    index: int = -1
    between_sites: bool = False

    def describe(self) -> str:
        """One phrase: what holds what, and which joints it holds."""
        held = ", ".join(self.joints) if self.joints else "no joint"
        return (f"body {self.body} is held by {self.equality} to mocap body {self.mocap}, and so are the joints "
                f"that move it ({held})")


def mocap_holds(model: mujoco.MjModel) -> list[MocapHold]:
    """Every active weld or connect constraint between a mocap body and a body that is not one."""
    m = model
    out: list[MocapHold] = []
    if m.nmocap == 0:
        return out
    for e in range(m.neq):
        if int(m.eq_type[e]) not in _HOLDS or not m.eq_active0[e]:
            continue
        sites = int(m.eq_objtype[e]) != int(_OBJ.mjOBJ_BODY)
        if sites:  # a weld between sites
            b1 = int(m.site_bodyid[m.eq_obj1id[e]])
            b2 = int(m.site_bodyid[m.eq_obj2id[e]])
        else:
            b1, b2 = int(m.eq_obj1id[e]), int(m.eq_obj2id[e])
        moc1, moc2 = m.body_mocapid[b1] >= 0, m.body_mocapid[b2] >= 0
        if moc1 == moc2:
            continue
        mocap, body = (b1, b2) if moc1 else (b2, b1)
        joints: list[str] = []
        b = body
        while b > 0:
            for j in range(int(m.body_jntadr[b]), int(m.body_jntadr[b]) + int(m.body_jntnum[b])):
                joints.append(_name(m, _OBJ.mjOBJ_JOINT, j, "joint"))
            b = int(m.body_parentid[b])
        joints.reverse()
        label = mujoco.mj_id2name(m, _OBJ.mjOBJ_EQUALITY, e)
        out.append(MocapHold(f"equality {label or e}", _name(m, _OBJ.mjOBJ_BODY, mocap, "body"),
                             _name(m, _OBJ.mjOBJ_BODY, body, "body"), tuple(joints), e, sites))
    return out


def mocap_advice(holds: list[MocapHold]) -> str:
    """One advice sentence for the holds :func:`mocap_holds` found ('' for none)."""
    if not holds:
        return ""
    what = "; ".join(h.describe() for h in holds)
    stages = ", ".join(f'{{ body = "{m}", speed = 1.0 }}' for m in dict.fromkeys(h.mocap for h in holds))
    return (f"{what}: only code that sets data.mocap_pos / mocap_quat moves a mocap body, and a plan's controls are "
            "the actuators' (the mocap pose stays where the start puts it), so those joints stay where the "
            "constraint holds them; to move it as a suite's code does, make the mocap body a stage of "
            f"velocity-commanded x, y, z slides: [model_edits] mocap_stages = [{stages}] (speed: the fastest "
            "the code moves it, m/s; docs/problem-format.md, \"Model edits\"); or deactivate the constraint "
            "(<weld ... active=\"false\"/>, or MjSpec's equality.active = False) and give the joints actuators")


#: a position counts as outside its joint's range past this share of the range (a joint resting
#: against its limit sits a little past it: MuJoCo's limits are soft)
RANGE_SLACK = 0.02


def outside_ranges(model: mujoco.MjModel, qpos: np.ndarray) -> list[tuple[str, float, float, float]]:
    """(joint, position, lower, upper) of every limited hinge or slide whose position in ``qpos`` is
    outside its range by more than ``RANGE_SLACK`` of it, where MuJoCo enforces the limit (its
    ``limit`` and ``constraint`` flags on)."""
    m = model
    if m.opt.disableflags & (int(mujoco.mjtDisableBit.mjDSBL_LIMIT) | int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)):
        return []
    out: list[tuple[str, float, float, float]] = []
    for j in range(m.njnt):
        if int(m.jnt_type[j]) not in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
            continue
        if not m.jnt_limited[j]:
            continue
        lo, hi = (float(v) for v in m.jnt_range[j])
        q = float(qpos[int(m.jnt_qposadr[j])])
        slack = RANGE_SLACK * (hi - lo)
        if q < lo - slack or q > hi + slack:
            out.append((_name(m, _OBJ.mjOBJ_JOINT, j, "joint"), q, lo, hi))
    return out


def range_advice(found: list[tuple[str, float, float, float]], where: str) -> str:
    """One advice sentence for the joints :func:`outside_ranges` found ('' for none); ``where``
    names the start ("qpos0", "the start")."""
    if not found:
        return ""
    items = ", ".join(f"{n} = {q:.4g} outside [{lo:.4g}, {hi:.4g}]" for n, q, lo, hi in found)
    return (f"{where} puts {items}: MuJoCo's joint limit pushes {'it' if len(found) == 1 else 'them'} back at once, "
            "so a plan starts with that jerk; set [start] qpos inside the range (the pose the suite's own code "
            "resets to, where it has one)")
