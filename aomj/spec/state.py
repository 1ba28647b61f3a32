"""``[state]`` and ``[metric]``: the planning coordinates, their sampling box and feasibility
bounds, SO(2) wrapping, the metric weights and w_c.

Bounds. A coordinate's sampling box is its ``[state.bounds]`` entry, else its joint's range,
else [-pi, pi] for a wrapped angle; any other coordinate needs an entry. Leaving an entry of
``[state.bounds]`` is infeasible. A joint range is a feasibility bound only where MuJoCo does
not enforce it (the model disables limits): MuJoCo's limits are soft constraints, so a joint
pushed into its limit passes it by an amount that grows with the effort and the speed of
impact, and a bound at the range would make that legal motion infeasible (see the problem
format's "Joint limits").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from aomj.space import StateSpace
from aomj.spec.fields import Field
from aomj.spec.model import ModelNames


@dataclass(frozen=True)
class StateSpec:
    """What ``[state]`` and ``[metric]`` give: the space and w_c."""

    space: StateSpace
    cost_weight: float


def limits_enforced(model: mujoco.MjModel) -> bool:
    """Whether MuJoCo applies joint-limit constraints in this model."""
    off = mujoco.mjtDisableBit.mjDSBL_LIMIT | mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    return not (int(model.opt.disableflags) & int(off))


def read_state(state: Field, metric: Field, names: ModelNames) -> StateSpec:
    state.table().keys({"coordinates", "wrap", "bounds"})
    m = names.model
    all_names = names.qpos_names + names.qvel_names
    if state.has("coordinates"):
        fields = state["coordinates"].items(nonempty=True, what="a list of coordinate names")
        coords = [names.coordinate(f) for f in fields]
        if len(set(coords)) != len(coords):
            raise state["coordinates"].err("coordinates listed twice")
    else:
        coords = all_names

    hinges: list[str] = []  # every hinge angle (the coordinates that may wrap)
    free_hinges: set[str] = set()  # hinges without a range: wrapped by default
    joint_range: dict[str, tuple[float, float]] = {}
    for j in range(m.njnt):
        if not names.hinge_or_slide(j):
            continue
        jn = names.qpos_names[m.jnt_qposadr[j]]
        hinge = names.joint_type(j) == int(mujoco.mjtJoint.mjJNT_HINGE)
        if hinge:
            hinges.append(jn)
        if m.jnt_limited[j]:
            joint_range[jn] = (float(m.jnt_range[j, 0]), float(m.jnt_range[j, 1]))
        elif hinge:
            free_hinges.add(jn)

    if state.has("wrap"):
        wrap = set()
        for f in state["wrap"].items(what="a list of coordinate names"):
            c = names.coordinate(f)
            if c not in hinges:
                raise f.err(f"{c!r} is not a hinge angle: only a hinge joint's angle wraps on SO(2) "
                            f"(hinge angles: {', '.join(hinges) if hinges else '(none)'})")
            wrap.add(c)
    else:
        wrap = free_hinges & set(coords)

    explicit: dict[str, tuple[float, float]] = {}
    for k, f in state["bounds"].table().entries():
        names.coordinate(Field(f.src, f.path, k))
        explicit[k] = f.range()
    box = {**joint_range, **explicit}
    lower, upper = [], []
    for n in coords:
        if n in box:
            lo, hi = box[n]
        elif n in wrap:
            lo, hi = -math.pi, math.pi
        else:
            raise state["bounds"].err(f"coordinate {n!r} needs a bound (a joint range or an entry here)")
        lower.append(lo)
        upper.append(hi)
    # feasibility: the spec's bounds, and joint ranges MuJoCo does not enforce; never a wrapped angle
    feasible = dict(explicit) if limits_enforced(m) else {**joint_range, **explicit}
    checked = [n for n in (list(joint_range) + [k for k in explicit if k not in joint_range])
               if n in feasible and n not in wrap]

    metric.table().keys({"weights", "cost_weight"})
    weights = np.ones(len(coords))
    for k, f in metric["weights"].table().entries():
        if k not in coords:
            raise metric["weights"].unknown("planning coordinate", k, coords)
        weights[coords.index(k)] = f.number(nonnegative=True)
    cost_weight = metric["cost_weight"].number(1.0, nonnegative=True)
    col = names.col_of
    space = StateSpace(
        names=tuple(coords),
        columns=np.array([col[n] for n in coords], dtype=int),
        wrap=np.array([n in wrap for n in coords], dtype=bool),
        lower=np.array(lower), upper=np.array(upper), weights=weights,
        check_columns=np.array([col[n] for n in checked], dtype=int),
        check_lower=np.array([feasible[n][0] for n in checked]),
        check_upper=np.array([feasible[n][1] for n in checked]),
    )
    return StateSpec(space, cost_weight)
