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
import time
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
        truncated: (B,) cut at its last valid state (``truncate=True``), so feasible.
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
    truncated: np.ndarray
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
        self.rollout_time = 0.0  # seconds inside mujoco.rollout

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
        t0 = time.perf_counter()
        if self._pool is not None and len(states) > 1:
            res = self._pool.rollout(self.model, self._datas, init, ctrl, nstep=nstep)
        else:
            res = rollout.rollout(self.model, self._datas[0], init, ctrl, nstep=nstep)
        self.rollout_time += time.perf_counter() - t0
        return res

    def _rollout_batch(self, states: np.ndarray, controls: np.ndarray,
                       need: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
        """Roll member i for ``need[i]`` steps; return (state, sensordata) padded to max(need)
        by repeating each member's last row, and the number of steps simulated.

        Exact shortcuts, since a rollout of a constant control is a prefix of any longer one:
        members with the same start state and control share one rollout (the longest), and
        the distinct rollouts are split into at most two groups by length when that saves
        enough steps to pay for the extra call.
        """
        B = len(states)
        T = int(need.max())
        if B > 1:
            key = np.ascontiguousarray(np.concatenate([states, controls], axis=1))
            width = key.shape[1] * key.itemsize
            raw = key.tobytes()
            index: dict[bytes, int] = {}
            inv = np.fromiter((index.setdefault(raw[i * width:(i + 1) * width], len(index)) for i in range(B)),
                              dtype=np.int64, count=B)
            first = np.full(len(index), B, dtype=np.int64)
            np.minimum.at(first, inv, np.arange(B))
        else:
            first, inv = np.zeros(1, dtype=np.int64), np.zeros(1, dtype=np.int64)
        U = len(first)
        u_need = np.zeros(U, dtype=np.int64)
        np.maximum.at(u_need, inv, need)
        order = np.argsort(u_need, kind="stable")
        srt = u_need[order]
        # best single split: group A = order[:j] rolled to srt[j-1], group B the rest to T
        cost_one = U * T
        split, best = U, cost_one
        overhead = 8 + 2 * U  # an extra call costs about this many steps' worth of time
        for j in range(1, U):
            c = j * int(srt[j - 1]) + (U - j) * T + overhead
            if c < best:
                split, best = j, c
        out_u = np.empty((U, T, self.problem.nstate))
        sens_u = np.empty((U, T, self.model.nsensordata))
        simulated = 0
        for grp in (order[:split], order[split:]):
            if len(grp) == 0:
                continue
            g_T = int(u_need[grp].max())
            rows = first[grp]
            o, se = self._rollout(states[rows], controls[rows], g_T)
            simulated += len(grp) * g_T
            out_u[grp, :g_T] = o
            sens_u[grp, :g_T] = se.reshape(len(grp), g_T, -1)
            if g_T < T:
                out_u[grp, g_T:] = o[:, -1:]
                sens_u[grp, g_T:] = se.reshape(len(grp), g_T, -1)[:, -1:]
        if U == B and np.array_equal(inv, np.arange(B)):
            return out_u, sens_u, simulated
        return out_u[inv], sens_u[inv], simulated

    def _empty(self, record: bool) -> Extensions:
        p = self.problem
        n, z = p.space.dim, np.zeros(0, dtype=bool)
        return Extensions(
            feasible=z, steps=np.zeros(0, np.int64), state=np.zeros((0, p.nstate)), x=np.zeros((0, n)),
            cost=np.zeros(0), sites=np.zeros((0, 3 * len(p.sites))), in_goal=z, first_bad=np.zeros(0, np.int64),
            collided=z, out_of_bounds=z, diverged=z, truncated=z, path=np.zeros((0, 1, n)) if record else None,
            path_cost=np.zeros((0, 1)) if record else None, rollout_steps=0)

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
        truncate: bool = False,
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
            truncate: an extension that collides or leaves the bounds ends at its last valid
                state instead (the same control for fewer steps), feasible if at least the
                problem's shortest duration remains. Extensions that diverge are never truncated.
        """
        p = self.problem
        sp = p.space
        states = np.asarray(states, dtype=np.float64)
        costs = np.asarray(costs, dtype=np.float64).reshape(-1)
        controls = np.asarray(controls, dtype=np.float64)
        steps = np.asarray(steps, dtype=np.int64).reshape(-1)
        B = len(states)
        if states.shape != (B, p.nstate) or costs.shape != (B,) or controls.shape != (B, p.model.nu) \
                or steps.shape != (B,):
            raise ValueError(f"propagate: expected states (B, {p.nstate}), costs (B,), controls (B, "
                             f"{p.model.nu}), steps (B,); got {states.shape}, {costs.shape}, "
                             f"{controls.shape}, {steps.shape}")
        if B == 0:
            return self._empty(record)
        if (steps < 1).any():
            raise ValueError(f"propagate: every extension needs at least one step, got {steps.min()}")
        kmax = int(steps.max())
        # One step past the longest extension: sensordata[t] describes the state before step t,
        # so the extra step gives the last state's contact and site sensors, and it tells a
        # step that triggered MuJoCo's instability reset (the rollout stops and repeats that
        # state) from an ordinary one.
        T = kmax + 1
        out, sens, simulated = self._rollout_batch(states, controls, steps + 1)
        self.rollout_steps += simulated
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
        # On a warning (bad qpos/qvel/qacc) MuJoCo resets the data to qpos0 at time 0 and goes on
        # with that step; the rollout then stops and repeats the reset state. So the time jumps
        # back (caught by the clock, except for a reset in the very first step from time 0, where
        # the reset state has the expected time dt), and the next state is an exact copy (caught
        # by comparing it with its successor: an ordinary step always advances the time).
        frozen = (out[:, 1 : kmax + 1] == out[:, :kmax]).all(axis=2)
        diverged = ~finite | (np.abs(out[:, :kmax, 0] - expected_t) > 0.5 * p.dt) | frozen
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
        run = p.cost.step.cumulative(Steps(X[:, :-1], X[:, 1:], S[:, :-1], S[:, 1:], controls, p.dt))
        cum = np.concatenate([costs[:, None], costs[:, None] + run], axis=1)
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
        truncated = np.zeros(B, dtype=bool)
        if truncate:
            # the state before the first bad one is valid, and a prefix of a constant-control
            # rollout is exactly a shorter rollout: replay reproduces it bit for bit
            last_ok = first_bad - 1
            truncated = ~feasible & (last_ok >= max(1, p.controls.min_steps)) & ~diverged[rows, np.maximum(last_ok, 0)]
            end = np.where(truncated, last_ok, end)
            feasible = feasible | truncated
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
            truncated=truncated,
            path=X if record else None,
            path_cost=cum if record else None,
            rollout_steps=simulated,
        )
