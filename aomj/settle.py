"""Whether a start state is at rest: the model rolled forward with its actuators idle.

A model without a ``start`` keyframe starts at ``qpos0``, where the bodies sit as the MJCF places
them: often in mid-air (dm_control's stacker places its boxes 0.4 m up and lets the task's
Python code drop them on the floor). A planner then starts from a falling state, and a goal
written against the numbers of the MJCF ("lift the box 5 cm above where it is") asks for
something else. :func:`drift` rolls the state forward through plain ``mujoco.rollout``, every
actuator at 0 (or at the centre of a ctrlrange that excludes 0), and reports the position
coordinates that no actuator moves (no actuator accelerates them through the mass matrix: a
loose object, not a limb), that are still at the start (a start velocity is a motion the start
means) and that travel more than ``DRIFT_SHARE`` of their box, with the values where they
end. ``aomj check`` turns it into advice and ``aomj init`` into the written ``[start]``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np
from mujoco import rollout

from aomj.autoconfig import accelerations, coordinate_dofs
from aomj.mjwarnings import collect
from aomj.space import STATE_SPEC, coordinate_names, wrap_angle

#: a coordinate that travels more than this share of its box with the actuators idle is drifting
DRIFT_SHARE = 0.05
#: the idle rollout lasts at least this long (seconds)
DRIFT_SECONDS = 1.0
#: and at most this many steps
DRIFT_MAX_STEPS = 20000


@dataclass(frozen=True)
class Drift:
    """What :func:`drift` found.

    Attributes:
        moved: per drifting coordinate, (its value at the start, its value at the end).
        rest: where every loose coordinate (no actuator moves it) that moved at all ends, the
            drifting ones among them: with these in ``[start]`` the loose bodies start where the
            idle rollout leaves them.
        settled: whether the drifting coordinates had come to rest by the end (they moved less
            than a tenth of the drift threshold over the last tenth of the rollout).
        seconds: how long the idle rollout lasted.
        qpos: the model's qpos at the end.
    """

    moved: dict[str, tuple[float, float]]
    rest: dict[str, float]
    settled: bool
    seconds: float
    qpos: np.ndarray

    def describe(self, limit: int = 4) -> str:
        """``name a -> b`` for the first ``limit`` drifting coordinates (and how many more)."""
        items = [f"{k} {a:.4g} -> {b:.4g}" for k, (a, b) in self.moved.items()]
        more = f" (and {len(items) - limit} more)" if len(items) > limit else ""
        return ", ".join(items[:limit]) + more

    def start_values(self) -> dict[str, float]:
        """``rest`` rounded to 4 significant digits: a ``[start] qpos`` table."""
        return {k: float(f"{v:.4g}") for k, v in self.rest.items()}


def idle_controls(model: mujoco.MjModel) -> np.ndarray:
    """(nu,) every actuator at 0, or at the centre of a ctrlrange that excludes 0."""
    lim = model.actuator_ctrllimited.astype(bool)
    lo = np.where(lim, model.actuator_ctrlrange[:, 0], 0.0)
    hi = np.where(lim, model.actuator_ctrlrange[:, 1], 0.0)
    return np.where((lo <= 0) & (hi >= 0), 0.0, 0.5 * (lo + hi))


def drift(model: mujoco.MjModel, state: np.ndarray, widths: dict[str, float], seconds: float | None = None,
          wrap: Sequence[str] = ()) -> Drift:
    """Roll the physics state ``state`` (``STATE_SPEC``) of ``model`` forward with the actuators
    idle for ``seconds`` (default ``DRIFT_SECONDS``, whole timesteps, at most ``DRIFT_MAX_STEPS``)
    and report the position coordinates among ``widths`` (coordinate name -> its box width)
    that no actuator moves, that are still at the start, and that travel more than
    ``DRIFT_SHARE`` of their width (angles named in ``wrap`` compared the shorter way round)."""
    m = model
    dt = float(m.opt.timestep)
    steps = int(min(DRIFT_MAX_STEPS, max(1, round((seconds or DRIFT_SECONDS) / dt))))
    d = mujoco.MjData(m)
    mujoco.mj_setState(m, d, np.asarray(state, dtype=float), STATE_SPEC)
    q0 = d.qpos.copy()
    a_act, _, _ = accelerations(m, q0)
    qpos_names, _ = coordinate_names(m)
    index = {n: i for i, n in enumerate(qpos_names)}
    ctrl = np.repeat(idle_controls(m)[None, None, :], steps, axis=1)
    with collect():
        out, _ = rollout.rollout(m, mujoco.MjData(m), np.asarray(state, dtype=float)[None], ctrl)
    qpos = out[0, :, 1 : 1 + m.nq]
    finite = np.isfinite(qpos).all(axis=1)
    last = int(np.flatnonzero(finite)[-1]) if finite.any() else -1
    if last < 0:
        return Drift({}, {}, False, steps * dt, q0)
    tail = max(0, int(0.9 * last))
    moved: dict[str, tuple[float, float]] = {}
    rest: dict[str, float] = {}
    settled = True
    for name, width in widths.items():
        i = index.get(name)
        if i is None or width <= 0:
            continue
        dofs = coordinate_dofs(m, [name])
        if not dofs.any() or (a_act[dofs] > 0).any() or (d.qvel[dofs] != 0).any():
            continue  # moved by an actuator, or already moving at the start (a motion the start means)
        start, end, before = float(q0[i]), float(qpos[last, i]), float(qpos[tail, i])
        gap, late = end - start, end - before
        if name in wrap:
            gap, late = float(wrap_angle(np.array(gap))), float(wrap_angle(np.array(late)))
            end = float(wrap_angle(np.array(end)))
        if abs(gap) > 1e-4 * width:
            rest[name] = end
        if abs(gap) > DRIFT_SHARE * width:
            moved[name] = (start, end)
            settled = settled and abs(late) <= 0.1 * DRIFT_SHARE * width
    return Drift(moved, rest if moved else {}, settled, (last + 1) * dt, qpos[last].copy())
