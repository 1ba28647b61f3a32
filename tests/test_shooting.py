"""Shooting (aomj.shooting): batched segment rollouts agree with plain MuJoCo; on a linear system
(the double integrator: a constant acceleration is integrated exactly) one Gauss-Newton step
from finite differences lands on a reachable end state; the damped step keeps to its bounds
and its linear rows; goal residuals are zero at the centre and at most one inside."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import aomj
from aomj.propagate import Propagator
from aomj.shooting import damped_step, linearize, shoot


@pytest.fixture(scope="module")
def di():
    p = aomj.load_problem("double_integrator")
    with Propagator(p, 1) as prop:
        yield p, prop


def test_shoot_matches_plain_mujoco_steps(di):
    p, prop = di
    rng = np.random.default_rng(0)
    controls = rng.uniform(-5, 5, size=(3, 4, 2))
    steps = np.array([2, 1, 3, 2])
    shot = shoot(prop, p.start_state, 0.0, controls, steps)
    assert shot.x.shape == (3, 4, 4) and shot.state.shape == (3, 4, p.nstate)
    m, d = p.model, mujoco.MjData(p.model)
    for v in range(3):
        mujoco.mj_setState(m, d, p.start_state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        for j, n in enumerate(steps):
            d.ctrl[:] = controls[v, j]
            for _ in range(n):
                mujoco.mj_step(m, d)
            x = np.array([d.qpos[0], d.qpos[1], d.qvel[0], d.qvel[1]])
            assert np.array_equal(shot.x[v, j], x)
            assert shot.cost[v, j] == pytest.approx(steps[: j + 1].sum() * p.dt, abs=1e-12)


def test_members_sharing_first_segments_roll_them_once(di):
    """Members that agree on their first segments share those rollouts: the same numbers as
    each member shot alone, for fewer MuJoCo steps."""
    p, prop = di
    rng = np.random.default_rng(1)
    base = rng.uniform(-5, 5, size=(4, 2))
    controls = np.repeat(base[None], 5, axis=0)
    for v in range(1, 5):  # member v differs from the base from segment v - 1 on
        controls[v, v - 1:] += rng.uniform(-1, 1, size=(5 - v, 2))
    steps = np.array([[3, 2, 4, 1]] * 5)
    steps[2, 3] = 2
    before = prop.rollout_steps
    shot = shoot(prop, p.start_state, 0.0, controls, steps)
    together = prop.rollout_steps - before
    before = prop.rollout_steps
    alone = [shoot(prop, p.start_state, 0.0, controls[v: v + 1], steps[v: v + 1]) for v in range(5)]
    assert together < prop.rollout_steps - before
    for v in range(5):
        for field in ("state", "x", "cost", "sites"):
            assert np.array_equal(getattr(shot, field)[v], getattr(alone[v], field)[0])


def test_one_gauss_newton_step_lands_on_a_linear_systems_target(di):
    """Four end coordinates, six free controls (3 segments x 2 actuators): the minimum-norm
    step of the finite-difference Jacobian reaches an end state another control sequence
    reaches, to rounding."""
    p, prop = di
    rng = np.random.default_rng(1)
    steps = np.array([3, 2, 4])
    target_u = rng.uniform(-2, 2, size=(3, 2))
    target = shoot(prop, p.start_state, 0.0, target_u[None], steps).x[0, -1]
    u = rng.uniform(-2, 2, size=(3, 2))
    seg = np.repeat(np.arange(3), 2)
    dirs = np.tile(np.eye(2) * 0.01, (3, 1))
    lin = linearize(prop, p.start_state, 0.0, u, steps, seg, dirs)
    r0, jac = lin.jacobian(lin.shot.x[:, -1] - target)
    assert np.linalg.norm(r0) > 0.05  # far off before the step
    du = damped_step(jac, r0, 0.0, np.full(6, -1e9), np.full(6, 1e9))
    moved = u.copy()
    np.add.at(moved, seg, du[:, None] * dirs)
    after = shoot(prop, p.start_state, 0.0, moved[None], steps).x[0, -1]
    assert np.abs(after - target).max() < 1e-9


def test_the_damped_step_keeps_to_its_bounds_and_rows():
    jac = np.array([[1.0, 1.0]])
    r = np.array([-10.0])
    lo, hi = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    assert damped_step(jac, r, 0.0, lo, hi) == pytest.approx([1.0, 1.0])
    # one bound wide: the other control takes the rest, as bounded least squares does
    assert damped_step(jac, r, 0.0, lo, np.array([1.0, 20.0])) == pytest.approx([1.0, 9.0], abs=1e-9)
    # a row a du <= b binds: du_1 <= 2
    du = damped_step(jac, r, 0.0, np.full(2, -50.0), np.full(2, 50.0), np.array([[0.0, 1.0]]), np.array([2.0]))
    assert du[1] == pytest.approx(2.0, abs=1e-3) and du.sum() == pytest.approx(10.0, abs=1e-3)
    # damping shortens the step
    free = damped_step(jac, r, 0.0, np.full(2, -50.0), np.full(2, 50.0))
    damped = damped_step(jac, r, 1.0, np.full(2, -50.0), np.full(2, 50.0))
    assert free == pytest.approx([5.0, 5.0]) and 0 < damped.sum() < 10.0 - 1.0
