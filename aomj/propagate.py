"""Batched propagation of candidate extensions through MuJoCo's rollout module.

One :meth:`Propagator.propagate` call takes B extensions (start physics states, their costs,
constant controls, durations in steps), rolls them all out with ``mujoco.rollout`` on a
persistent thread pool, and returns for each whether it is feasible, where it ended, what it
cost, and (on request) every intermediate planning state.

Feasibility comes from the rollout itself: aomj's contact sensors on the obstacle geoms (any
contact is a collision), the state bounds, and divergence (non-finite values, or MuJoCo's
instability warning, after which MuJoCo resets the state and the simulated time stops
advancing). ``sensordata[t]`` describes the state *before* step t, so aomj rolls one step past
the longest extension to see the last state's sensors.

The state-cost wrapper of the paper's Theorem 1 lives here: z = (x, c) with c' = L(x, u),
accumulated over exactly the steps MuJoCo took.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import mujoco
import numpy as np
from mujoco import rollout

from aomj.cost import Steps
from aomj.problem import STATE_SPEC, Problem


@dataclass
class Extensions:
    """The outcome of a batch of B extensions.

    Attributes:
        feasible: (B,) no obstacle contact, bound violation or divergence up to the end.
        steps: (B,) steps actually taken (shorter than asked when stopped at the goal).
        state: (B, nstate) end physics states.
        x: (B, n) end planning states.
        cost: (B,) accumulated cost c at the end (start cost + extension cost).
        sites: (B, 3 * nsites) site features at the end.
        in_goal: (B,) end state lies in the goal region.
        first_bad: (B,) first step index whose state is infeasible (0 if none within the asked
            duration): the rollout "stops" there.
        collided, out_of_bounds, diverged: (B,) why an extension is infeasible.
        path: (B, T + 1, n) planning states from the start (index 0) on, when recorded.
        path_cost: (B, T + 1) accumulated cost along ``path``, when recorded.
        rollout_steps: MuJoCo steps simulated for this batch.
    """

    feasible: np.ndarray
    steps: np.ndarray
    state: np.ndarray
    x: np.ndarray
    cost: np.ndarray
    sites: np.ndarray
    in_goal: np.ndarray
    first_bad: np.ndarray
    collided: np.ndarray
    out_of_bounds: np.ndarray
    diverged: np.ndarray
    path: np.ndarray | None
    path_cost: np.ndarray | None
    rollout_steps: int


class Propagator:
    """Rolls batches of constant-control extensions forward through MuJoCo.

    Args:
        problem: the problem whose model, bounds, obstacles and cost apply.
        nthread: rollout threads (default: the machine's cores).
    """

    def __init__(self, problem: Problem, nthread: int | None = None):
        self.problem = problem
        self.model = problem.model
        self.nthread = max(1, nthread or os.cpu_count() or 1)
        self._datas = [mujoco.MjData(self.model) for _ in range(self.nthread)]
        self._pool = rollout.Rollout(nthread=self.nthread) if self.nthread > 1 else None
        self._sensors = self.model.nsensordata > 0
        self.rollout_steps = 0

    def close(self) -> None:
        """Release the rollout thread pool."""
        if self._pool is not None:
            self._pool.close()
            self._pool = None

    def __enter__(self) -> "Propagator":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _rollout(self, states: np.ndarray, controls: np.ndarray, nstep: int) -> tuple[np.ndarray, np.ndarray]:
        ctrl = np.ascontiguousarray(controls[:, None, :], dtype=np.float64)
        init = np.ascontiguousarray(states, dtype=np.float64)
        if self._pool is not None and len(states) > 1:
            return self._pool.rollout(self.model, self._datas, init, ctrl, nstep=nstep)
        return rollout.rollout(self.model, self._datas[0], init, ctrl, nstep=nstep)

    def propagate(
        self,
        states: np.ndarray,
        costs: np.ndarray,
        controls: np.ndarray,
        steps: np.ndarray,
        *,
        record: bool = False,
        stop_at_goal: bool = False,
        cost_bound: float = np.inf,
    ) -> Extensions:
        """Roll out B extensions.

        Args:
            states: (B, nstate) start physics states.
            costs: (B,) accumulated cost at each start.
            controls: (B, nu) constant control of each extension.
            steps: (B,) duration of each extension in model timesteps (>= 1).
            record: also return every intermediate planning state and cost.
            stop_at_goal: end an extension at its first state inside the goal whose cost plus
                terminal cost is within ``cost_bound`` (the goal set G_cbar of the paper).
            cost_bound: the bound cbar used with ``stop_at_goal``.
        """
        p = self.problem
        sp = p.space
        B = len(states)
        steps = np.asarray(steps, dtype=np.int64)
        kmax = int(steps.max())
        T = kmax + 1 if self._sensors else kmax
        out, sens = self._rollout(states, controls, T)
        self.rollout_steps += B * T
        # planning states, index s = 0 (start) .. kmax
        X = np.empty((B, kmax + 1, sp.dim))
        X[:, 0] = sp.project(states)
        X[:, 1:] = sp.project(out[:, :kmax])
        if len(p.site_sensors):
            S = sens[:, : kmax + 1][..., p.site_sensors]
        else:
            S = np.zeros((B, kmax + 1, 0))
        # infeasibility per state index s = 1..kmax
        finite = np.isfinite(out[:, :kmax]).all(axis=2)
        expected_t = states[:, :1] + p.dt * np.arange(1, kmax + 1)[None, :]
        diverged = ~finite | (np.abs(out[:, :kmax, 0] - expected_t) > 0.5 * p.dt)
        oob = ~sp.in_bounds(out[:, :kmax]) & ~diverged
        if len(p.contact_sensors):
            hit = sens[:, 1 : kmax + 1][..., p.contact_sensors].sum(axis=2) > 0
        else:
            hit = np.zeros((B, kmax), dtype=bool)
        bad = diverged | oob | hit
        idx = np.arange(1, kmax + 1)[None, :]
        within = idx <= steps[:, None]
        bad &= within
        # costs along each extension
        inc = p.cost.step(Steps(X[:, :-1], X[:, 1:], S[:, :-1], S[:, 1:], controls, p.dt))
        cum = np.concatenate([costs[:, None], costs[:, None] + np.cumsum(inc, axis=1)], axis=1)
        end = steps.copy()
        if stop_at_goal:
            ing = p.goal.contains(X[:, 1:], S[:, 1:]) & within
            if p.cost.terminal is not None:
                ing &= cum[:, 1:] + p.cost.phi(X[:, 1:]) <= cost_bound
            elif np.isfinite(cost_bound):
                ing &= cum[:, 1:] <= cost_bound
            g_any = ing.any(axis=1)
            g_first = np.argmax(ing, axis=1) + 1
            end = np.where(g_any, g_first, steps)
        b_any = bad.any(axis=1)
        first_bad = np.where(b_any, np.argmax(bad, axis=1) + 1, 0)
        feasible = ~b_any | (first_bad > end)
        rows = np.arange(B)
        ex = np.where(feasible, end, np.maximum(first_bad, 1))
        x_end = X[rows, ex]
        s_end = S[rows, ex]
        in_goal = p.goal.contains(x_end, s_end)
        diverged_any = (diverged & within).any(axis=1) & ~feasible
        return Extensions(
            feasible=feasible,
            steps=end,
            state=out[rows, ex - 1],
            x=x_end,
            cost=cum[rows, ex],
            sites=s_end,
            in_goal=in_goal,
            first_bad=first_bad,
            collided=(hit & within).any(axis=1) & ~feasible,
            out_of_bounds=(oob & within).any(axis=1) & ~feasible,
            diverged=diverged_any,
            path=X if record else None,
            path_cost=cum if record else None,
            rollout_steps=B * T,
        )
