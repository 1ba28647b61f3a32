"""Energy pump: before the first path, a share of EST's candidates draws its control from the half
of the control box that pumps mechanical energy toward the goal's.

An underactuated swing-up is solved by pumping: the actuators must put in (or take out) energy
until the unactuated part holds what it needs to coast into the goal. The energy's rate of
change is affine in the control, so at a source state one MuJoCo forward pass per actuator gives
each actuator's effect on it: the change of the accelerations per unit of control, weighed by
the energy's gradient in the velocities (the mass matrix times the velocities counted; by
default the actuated joints' velocities are left out, as in
:class:`~aomj.planners.strategies.energy_tournament.MechanicalEnergy`). A claimed candidate's
uniform control is then reflected, actuator by actuator, onto the side of zero force
(clipped into the range) that moves the energy toward the goal's: the acrobot's classic
pumping law (torque with the sign of the elbow's velocity times the energy gap) and the
cart-pole's, found from the model alone. The paper draws every control uniformly; from the first
path on this strategy does nothing, and it does nothing for a goal with no energy or a control
set that is finite or norm-bounded (discrete actuators keep their draws).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import mujoco
import numpy as np

from aomj.planners.strategies.base import ControlProposal, ShareSettings
from aomj.planners.strategies.energy_tournament import MechanicalEnergy
from aomj.settings import one_of

#: control step of the finite difference of the accelerations (times the actuator's range)
_DELTA = 1e-3


@dataclass(frozen=True)
class EnergyPumpSettings(ShareSettings):
    """Settings of :class:`EnergyPump`."""

    name: ClassVar[str] = "energy_pump"
    share: float = field(default=0.5, metadata={
        "help": "share of the candidates whose control is drawn from the side that pumps energy toward the goal's"})
    kinetic: str = field(default="unactuated", metadata={
        "help": "kinetic energy counted: 'unactuated' (the actuated joints' velocities taken as 0) or 'all'"})

    def validate(self) -> None:
        super().validate()
        one_of(self, "kinetic", ("all", "unactuated"))


class EnergyPump(ControlProposal):
    """Until the first path, a share of the candidates gets its uniform control reflected, per
    continuous actuator, onto the side of zero that drives the source's energy toward the goal's;
    the paper keeps the uniform draw."""

    name = "energy_pump"
    when = "unbounded"
    Settings = EnergyPumpSettings

    def tree_changed(self) -> None:
        self._sign = np.zeros((0, self.ctx.problem.controls.dim))  # per tree row, the pumping side of each actuator (nan: not computed)
        if hasattr(self, "energy"):
            return
        p = self.ctx.problem
        self.energy = MechanicalEnergy(p, self.settings.kinetic, self.ctx.rng)
        cs, m = p.controls, p.model
        self._cont = np.array([d is None for d in cs.discrete], dtype=bool)
        usable = cs.values is None and cs.max_norm is None and cs.dim == m.nu and bool(self._cont.any())
        self._usable = usable and self.energy.goal is not None
        self._zero = np.clip(0.0, cs.lower, cs.upper)
        self._data = mujoco.MjData(m)
        self._counted = np.ones(m.nv)
        self._counted[self.energy.still] = 0.0

    def active(self, bounded: bool) -> bool:
        return not bounded and self._usable

    def _signs(self, rows: np.ndarray) -> np.ndarray:
        """Per row and actuator: +1 where more control moves the energy toward the goal's, -1
        where less does, 0 where it has no effect (or the goal's energy is reached)."""
        n = self.ctx.tree.n
        nu = len(self._zero)
        if len(self._sign) < n:
            grown = np.full((max(n, 2 * len(self._sign)), nu), np.nan)
            grown[: len(self._sign)] = self._sign
            self._sign = grown
        todo = np.unique(rows[np.isnan(self._sign[rows, 0])])
        if len(todo):
            self._sign[todo] = [self._pump_side(self.ctx.tree.state[r]) for r in todo.tolist()]
        return self._sign[rows]

    def _pump_side(self, state: np.ndarray) -> np.ndarray:
        p = self.ctx.problem
        m, d, cs = p.model, self._data, p.controls
        goal = self.energy.goal
        assert goal is not None
        gap = goal - self.energy.of(state)
        mujoco.mj_setState(m, d, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        d.ctrl[:] = self._zero
        mujoco.mj_forward(m, d)
        grad = np.empty(m.nv)  # the energy's gradient in the velocities: M v, v the counted velocities
        mujoco.mj_mulM(m, d, grad, d.qvel * self._counted)
        grad *= self._counted
        base = d.qacc.copy()
        out = np.zeros(m.nu)
        for a in np.flatnonzero(self._cont).tolist():
            step = _DELTA * max(float(cs.upper[a] - cs.lower[a]), 1e-12)
            d.ctrl[:] = self._zero
            d.ctrl[a] += step
            mujoco.mj_forwardSkip(m, d, int(mujoco.mjtStage.mjSTAGE_VEL), 0)
            out[a] = np.sign(gap * float(grad @ (d.qacc - base)))
        return out

    def propose(self, src: np.ndarray, claimed: np.ndarray, controls: np.ndarray) -> None:
        """Reflect the claimed candidates' controls onto their sources' pumping sides."""
        if not len(claimed):
            return
        cs = self.ctx.problem.controls
        side = self._signs(src[claimed])
        u = controls[claimed]
        c = self._zero
        lo, hi = cs.lower, cs.upper
        up = (side > 0) & (u < c)  # below zero where more pumps: onto [c, hi]
        down = (side < 0) & (u > c)  # above zero where less pumps: onto [lo, c]
        span_lo, span_hi = c - lo, hi - c
        with np.errstate(divide="ignore", invalid="ignore"):
            u_up = c + (c - u) * np.where(span_lo > 0, span_hi / span_lo, 0.0)
            u_down = c - (u - c) * np.where(span_hi > 0, span_lo / span_hi, 0.0)
        u = np.where(up, u_up, np.where(down, u_down, u))
        controls[claimed] = np.clip(u, lo, hi)
