"""Energy tournament: before the first path, each EST source is the draw whose mechanical energy
is nearest the goal's.

An underactuated swing-up reaches its goal (upright and slow) by pumping energy, not by going
toward it: the states nearest the upright on the way are rarely on the way. The energy of the
goal state is what the system must hold to coast into it, so ranking a few density draws by
how far their total mechanical energy (MuJoCo's potential plus kinetic) lies from the goal's
extends the nodes that have pumped the right amount. The paper's EST draws every source by
density alone; from the first path on this strategy does nothing. The goal's energy is that of
the start state with the goal region's centre put in (the centre of a box or ball goal's
coordinates); for other goals it does nothing. By default (``kinetic = "unactuated"``) the
kinetic energy leaves out the actuated joints' velocities: what must be pumped is the energy of
the part no actuator drives, and a cart's own speed is no part of it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import mujoco
import numpy as np

from aomj.planners.strategies.base import KeyedRanking
from aomj.settings import one_of, positive


@dataclass(frozen=True)
class EnergyTournamentSettings:
    """Settings of :class:`EnergyTournament`."""

    name: ClassVar[str] = "energy_tournament"
    size: int = field(default=4, metadata={
        "help": "density draws per source before the first path; the one with energy nearest the goal's is kept"})

    kinetic: str = field(default="unactuated", metadata={
        "help": "kinetic energy counted: 'unactuated' (the actuated joints' velocities taken as 0) or 'all'"})

    def validate(self) -> None:
        positive(self, "size")
        one_of(self, "kinetic", ("all", "unactuated"))

    def noop(self) -> bool:
        return self.size == 1


class EnergyTournament(KeyedRanking):
    """Before a first path bounds the cost, each source is the draw whose potential plus kinetic
    energy (``kinetic``: without the actuated joints' velocities, or all) lies nearest the goal
    state's, of ``size`` of the planner's density draws; the paper draws one. Once bounded, or
    for a goal without a centre in the planning state, it does nothing."""

    name = "energy_tournament"
    when = "unbounded"
    primary = "size"
    Settings = EnergyTournamentSettings

    def tree_changed(self) -> None:
        super().tree_changed()
        if not hasattr(self, "_goal_energy"):
            p = self.ctx.problem
            m = p.model
            self._data = mujoco.MjData(m)
            self._still = np.empty(0, dtype=np.int64)  # dofs whose velocity the kinetic energy leaves out
            if self.settings.kinetic == "unactuated":
                joints = [int(m.actuator_trnid[a, 0]) for a in range(m.nu)
                          if int(m.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_JOINT)]
                self._still = np.array([m.jnt_dofadr[j] for j in joints], dtype=np.int64)
            self._goal_energy = self._goal()

    def active(self, bounded: bool) -> bool:
        return not bounded and self._goal_energy is not None

    def _energy(self, state: np.ndarray) -> float:
        p = self.ctx.problem
        m, d = p.model, self._data
        mujoco.mj_setState(m, d, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_makeM(m, d)  # the inertia matrix mj_energyVel reads (mj_crb alone fills it only in newer MuJoCo)
        mujoco.mj_energyPos(m, d)
        if len(self._still):
            d.qvel[self._still] = 0.0
        mujoco.mj_energyVel(m, d)
        return float(d.energy[0] + d.energy[1])

    def _goal(self) -> float | None:
        """The energy of the start state with the goal's centre put in, or None."""
        p = self.ctx.problem
        g = p.goal
        if g.kind not in ("box", "ball") or not len(g.columns):
            return None
        state = p.start_state.copy()
        cols = p.space.columns[g.columns]
        state[cols] = g.center
        return self._energy(state)

    def compute_keys(self, rows: np.ndarray) -> np.ndarray:
        """|E(row) - E(goal)| of tree rows."""
        t = self.ctx.tree
        assert self._goal_energy is not None
        return np.array([abs(self._energy(t.state[r]) - self._goal_energy) for r in rows.tolist()])


