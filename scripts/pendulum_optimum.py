#!/usr/bin/env python
"""The pendulum swing-up's minimum time, by an exhaustive reachable-set search on a grid.

From the start, every state reachable in k steps is propagated under the three torques
{-2, 0, 2} N m; of the states landing in one cell of a fine (theta, omega) grid only the first
is kept, and a cell reached at step k is never re-expanded later. Each kept state is reached
exactly (no rounding), so the first step k at which a kept state lies in the goal is an
achievable time: an upper bound on the true optimum that falls towards it as the grid is
refined (it stops moving at about 4000 x 4000 cells).

It compares three integrators of omega' = -9.8 sin(theta) + tau at the paper's 0.01 s:

* ``mujoco``: MuJoCo's semi-implicit Euler, what ``models/pendulum.xml`` simulates;
* ``explicit``: explicit (forward) Euler, what the paper's reference implementation integrates
  (x += dt * f(x, u)); it gains energy every step, so its swing-up is artificially cheap;
* ``rk4``: classic RK4 at 0.01 s, close to the exact continuous dynamics.

For ``mujoco`` the control sequence found is replayed through plain MuJoCo and written as an
aomj trajectory, so ``aomj replay pendulum_optimum.json`` re-checks it independently.

    python scripts/pendulum_optimum.py                   # all three at 4000 x 4000, ~10 s
    python scripts/pendulum_optimum.py --res 2000,4000,8000 --schemes mujoco
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import mujoco
import numpy as np

import aomj
from aomj.problem import STATE_SPEC
from aomj.trajectory import Trajectory, replay

TAUS = np.array([-2.0, 0.0, 2.0])
G = 9.8
DT = 0.01
OMEGA_MAX = 10.0


def step(th: np.ndarray, om: np.ndarray, tau: np.ndarray, scheme: str) -> tuple[np.ndarray, np.ndarray]:
    if scheme == "mujoco":
        om2 = om + DT * (-G * np.sin(th) + tau)
        return th + DT * om2, om2
    if scheme == "explicit":
        return th + DT * om, om + DT * (-G * np.sin(th) + tau)
    if scheme == "rk4":
        def f(a, b):
            return b, -G * np.sin(a) + tau
        k1 = f(th, om)
        k2 = f(th + DT / 2 * k1[0], om + DT / 2 * k1[1])
        k3 = f(th + DT / 2 * k2[0], om + DT / 2 * k2[1])
        k4 = f(th + DT * k3[0], om + DT * k3[1])
        return (th + DT / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0]),
                om + DT / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1]))
    raise ValueError(f"unknown scheme {scheme!r}; choose mujoco, explicit or rk4")


def in_goal(th: np.ndarray, om: np.ndarray) -> np.ndarray:
    return (np.abs(np.mod(th, 2 * np.pi) - np.pi) <= 0.1) & (np.abs(om) <= 0.5)


def search(res: int, scheme: str, horizon: float = 8.0) -> tuple[float, list[int]]:
    """(minimum time found, torque index per step) on a res x res grid."""
    def cell(th, om):
        a = np.floor(np.mod(th, 2 * np.pi) / (2 * np.pi) * res).astype(np.int64) % res
        b = np.clip(np.floor((om + OMEGA_MAX) / (2 * OMEGA_MAX) * res).astype(np.int64), 0, res - 1)
        return a * res + b

    parent = np.full(res * res, -1, dtype=np.int64)
    torque = np.zeros(res * res, dtype=np.int8)
    th, om = np.zeros(1), np.zeros(1)
    ids = cell(th, om)
    parent[ids] = ids  # the root is its own parent
    for k in range(1, int(round(horizon / DT)) + 1):
        n = len(th)
        TH, OM = np.repeat(th, 3), np.repeat(om, 3)
        U = np.tile(np.arange(3), n)
        src = np.repeat(ids, 3)
        th2, om2 = step(TH, OM, TAUS[U], scheme)
        ok = np.abs(om2) <= OMEGA_MAX
        th2, om2, U, src = th2[ok], om2[ok], U[ok], src[ok]
        goal = np.flatnonzero(in_goal(th2, om2))
        if len(goal):
            seq = [int(U[goal[0]])]
            c = int(src[goal[0]])
            while parent[c] != c:
                seq.append(int(torque[c]))
                c = int(parent[c])
            return k * DT, seq[::-1]
        c = cell(th2, om2)
        new = parent[c] < 0
        c, th2, om2, U, src = c[new], th2[new], om2[new], U[new], src[new]
        c, first = np.unique(c, return_index=True)
        parent[c] = src[first]
        torque[c] = U[first]
        th, om, ids = th2[first], om2[first], c
        if len(th) == 0:
            break
    return math.inf, []


def to_trajectory(problem: aomj.Problem, seq: list[int]) -> Trajectory:
    """Constant-torque segments of ``seq``, with end states simulated by plain MuJoCo."""
    m = problem.model
    d = mujoco.MjData(m)
    mujoco.mj_setState(m, d, problem.start_state, STATE_SPEC)
    mujoco.mj_forward(m, d)
    controls, steps, states = [], [], []
    i = 0
    while i < len(seq):
        j = i
        while j < len(seq) and seq[j] == seq[i]:
            j += 1
        d.ctrl[:] = TAUS[seq[i]]
        d.qacc_warmstart[:] = 0.0
        for _ in range(j - i):
            mujoco.mj_step(m, d)
        s = np.empty(problem.nstate)
        mujoco.mj_getState(m, d, s, STATE_SPEC)
        controls.append([TAUS[seq[i]]])
        steps.append(j - i)
        states.append(s)
        i = j
    steps_a = np.array(steps, dtype=np.int64)
    costs = np.cumsum(steps_a) * problem.dt
    return Trajectory(problem=problem.name, spec=str(problem.spec_path), digest=problem.digest,
                      start_state=problem.start_state.copy(), controls=np.array(controls), steps=steps_a,
                      states=np.array(states), costs=costs, cost=float(costs[-1]), timestep=problem.dt,
                      meta={"planner": "grid reachable-set search (scripts/pendulum_optimum.py)"})


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--res", default="4000", help="grid cells per axis, comma-separated")
    ap.add_argument("--schemes", default="mujoco,explicit,rk4")
    ap.add_argument("--out", default="pendulum_optimum.json", help="trajectory found for the mujoco scheme")
    args = ap.parse_args()
    problem = aomj.load_problem("pendulum")
    for scheme in args.schemes.split(","):
        for res in (int(r) for r in args.res.split(",")):
            t, seq = search(res, scheme)
            line = f"{scheme:9s} {res:6d} x {res:<6d} minimum time found {t:.2f} s"
            if scheme == "mujoco" and seq:
                traj = to_trajectory(problem, seq)
                rep = replay(problem, traj)
                traj.save(args.out)
                line += (f"; replayed through MuJoCo: reached goal {rep.reached_goal}, cost {rep.cost:.2f} s, "
                         f"{len(traj.steps)} segments -> {Path(args.out)}")
            print(line, flush=True)


if __name__ == "__main__":
    main()
