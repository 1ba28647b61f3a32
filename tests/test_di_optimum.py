"""scripts/bench_ao.py's exact minimum time of the double integrator, against hand-computed
cases: the 1-D bang-bang times, and the bundled problem's optimum (continuous time and whole
timesteps), which a seeded plan's cost never beats."""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

import aomj

SCRIPTS = Path(__file__).resolve().parent.parent / "scripts"


def bench_ao():
    if str(SCRIPTS) not in sys.path:
        sys.path.insert(0, str(SCRIPTS))
    spec = importlib.util.spec_from_file_location("bench_ao", SCRIPTS / "bench_ao.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("d, vf, want", [
    (0.05, 0.0, 0.2),            # peak 0.5 < 1: 0.1 s up (0.025), 0.1 s down (0.025)
    (0.88, 0.0, 1.08),           # 0.2 s to 1 m/s (0.1), 0.68 s cruising, 0.2 s braking (0.1)
    (0.88, 0.2, 1.08 - 0.04 + 0.004),  # braking to 0.2 takes 0.16 s over 0.096: cruise 0.684 s
    (0.01, 0.5, math.inf),       # 0.5 m/s needs 0.025 of run-up at 5 m/s^2
])
def test_bang_bang_times(d, vf, want):
    assert bench_ao()._min_time_to_state(d, vf, 5.0, 1.0) == pytest.approx(want, abs=1e-12)


def test_the_closest_reachable_state_by_hand():
    """One step of 0.05 s from rest at 0 toward (1, rest): f(u) = (u dt^2 / 2 - 1)^2 + (u dt)^2
    is least at u = (1/2) / (dt^2 / 4 + 1); two steps toward (10, rest): full acceleration first,
    then the second control a least-squares trade between position and speed."""
    closest = bench_ao().closest_at_step
    dt = 0.05
    f, u = closest(1, 0.0, 1.0, 5.0, 1.0, dt, -10.0, 10.0)
    want = 0.5 / (dt * dt / 4 + 1)
    assert u[0] == pytest.approx(want, abs=1e-6)
    assert f == pytest.approx((want * dt * dt / 2 - 1) ** 2 + (want * dt) ** 2, abs=1e-10)
    f, u = closest(2, 0.0, 10.0, 5.0, 1.0, dt, -10.0, 10.0)
    # u_1 at its bound; then x_2 = dt^2 (3/2 u_1 + 1/2 u_2), v_2 = dt (u_1 + u_2): least squares in u_2
    a1, b1 = 0.5 * dt * dt, 7.5 * dt * dt - 10.0
    a2, b2 = dt, 5.0 * dt
    u2 = -(a1 * b1 + a2 * b2) / (a1 * a1 + a2 * a2)
    assert u == pytest.approx([5.0, u2], abs=1e-6)
    assert f == pytest.approx((a1 * u2 + b1) ** 2 + (a2 * u2 + b2) ** 2, abs=1e-9)


def test_the_bundled_double_integrator_optimum():
    """By hand: along x from 0.06 at rest into the ball of radius 0.2 about (0.94, rest), with
    |u| <= 5 and |v| <= 1, entering at speed w the time is 1.08 - w / 5 + w^2 / 10 -
    sqrt(0.04 - w^2), least near w = 0.0378: 0.87619 s; in whole steps of 0.05 s that is at
    least 18 steps, and 18 suffice (any control per step)."""
    mod = bench_ao()
    opt = mod.double_integrator_optimum(aomj.load_problem("double_integrator"))
    w = min((i * 1e-6 for i in range(1, 199_999)),
            key=lambda w: 1.08 - w / 5 + w * w / 10 - math.sqrt(0.04 - w * w))
    hand = 1.08 - w / 5 + w * w / 10 - math.sqrt(0.04 - w * w)
    assert hand == pytest.approx(0.87619, abs=1e-5)
    assert opt["continuous"] == pytest.approx(hand, abs=1e-9)
    assert opt["steps"] == pytest.approx(0.90, abs=1e-12)
    # its controls, one a step through plain MuJoCo, enter the goal ball at step 18, not before
    p = aomj.load_problem("double_integrator")
    m = p.model
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = [0.06, 0.25], [0.0, 0.0]
    inside = []
    for u in opt["controls"]:
        d.ctrl[:] = u
        mujoco.mj_step(m, d)
        x = np.array([d.qpos[0], d.qpos[1], d.qvel[0], d.qvel[1]])
        inside.append(bool(p.goal.contains(x[None])[0]))
        assert abs(d.qvel[0]) <= 1 + 1e-9 and -1e-9 <= d.qpos[0] <= 1 + 1e-9
    assert len(inside) == 18 and inside[-1] and not any(inside[:-1])
    res = aomj.plan("double_integrator", "ao-rrt", iterations=3000, seed=0, nthread=1)
    assert res.solved and res.cost >= opt["steps"] - 1e-9
