"""The six native MuJoCo problems (cartpole, acrobot, quadrotor, car, pusher, arm): they load,
their starts are feasible, random extensions are mostly feasible and never diverge, the
physics does what the model comments say, and a short seeded plan grows a tree."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import aomj

NATIVE = ["cartpole", "acrobot", "quadrotor", "car", "pusher", "arm"]


@pytest.fixture(scope="module", params=NATIVE)
def problem(request):
    return aomj.load_problem(request.param)


def roll(p, ctrl, nstep, state=None):
    """Constant-control rollout with plain mj_step; returns the qpos trajectory (nstep, nq)."""
    d = mujoco.MjData(p.model)
    mujoco.mj_setState(p.model, d, p.start_state if state is None else state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    d.ctrl[:] = ctrl
    out = np.empty((nstep, p.model.nq))
    for t in range(nstep):
        mujoco.mj_step(p.model, d)
        out[t] = d.qpos
    return out


def qadr(p, joint):
    return int(p.model.jnt_qposadr[mujoco.mj_name2id(p.model, mujoco.mjtObj.mjOBJ_JOINT, joint)])


def test_loads_with_summary(problem):
    s = problem.summary()
    assert s["state_dim"] == len(s["coordinates"]) >= 4
    assert problem.controls.dim == problem.model.nu
    assert problem.view
    assert mujoco.mj_name2id(problem.model, mujoco.mjtObj.mjOBJ_KEY, "start") >= 0


def test_start_feasible(problem):
    p = problem
    assert p.space.in_bounds(p.start_state[None])[0]
    assert not p.goal.contains(p.start_x[None], p.start_sites()[None])[0]
    d = mujoco.MjData(p.model)
    mujoco.mj_setState(p.model, d, p.start_state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    mujoco.mj_forward(p.model, d)
    obs = set(p.obstacle_geoms.tolist())
    assert not any(int(c.geom1) in obs or int(c.geom2) in obs for c in d.contact[: d.ncon])


def test_obstacles_named_and_grouped(problem):
    p = problem
    for g in p.obstacle_geoms:
        assert mujoco.mj_id2name(p.model, mujoco.mjtObj.mjOBJ_GEOM, int(g))
        assert p.model.geom_group[g] == 3
    if p.name in ("quadrotor", "car", "pusher", "arm"):
        assert len(p.obstacle_geoms) >= 1


def test_random_extensions(problem):
    p = problem
    rng = np.random.default_rng(0)
    B = 64
    with aomj.Propagator(p, nthread=1) as pr:
        S = np.repeat(p.start_state[None], B, axis=0)
        e = pr.propagate(S, np.zeros(B), p.controls.sample(rng, B), p.controls.sample_steps(rng, B))
        assert e.feasible.mean() >= 0.5
        assert not e.diverged.any()
        assert np.isfinite(e.cost[e.feasible]).all() and (e.cost[e.feasible] > 0).all()
        # a second layer from the feasible ends
        ok = e.state[e.feasible]
        S2 = ok[rng.integers(len(ok), size=B)]
        e2 = pr.propagate(S2, np.zeros(B), p.controls.sample(rng, B), p.controls.sample_steps(rng, B))
        assert e2.feasible.mean() >= 0.5
        assert not e2.diverged.any()


# ------------------------------------------------------------------------------ physics

@pytest.mark.parametrize("name,joints", [("cartpole", ["cart", "pole"]), ("acrobot", ["shoulder", "elbow"])])
def test_swingup_rests_at_downward_equilibrium(name, joints):
    p = aomj.load_problem(name)
    q = roll(p, np.zeros(p.model.nu), 200)
    np.testing.assert_allclose(q[:, [qadr(p, j) for j in joints]], 0.0, atol=1e-9)
    # and a push does move it
    q = roll(p, p.controls.upper, 20)
    assert np.abs(q[-1]).max() > 0.05


def test_quadrotor_hovers_at_mg_over_4():
    p = aomj.load_problem("quadrotor")
    m = p.model
    hover = -m.opt.gravity[2] * m.body_subtreemass[1] / 4
    assert hover == pytest.approx(9.81 / 4)
    n = int(round(0.5 / p.dt))
    q = roll(p, np.full(4, hover), n)
    np.testing.assert_allclose(q[:, :3], np.broadcast_to(p.start_state[1:4], (n, 3)), atol=1e-3)
    np.testing.assert_allclose(q[-1, 3:7], [1, 0, 0, 0], atol=1e-6)
    # 10% more thrust climbs, 10% less sinks
    assert roll(p, np.full(4, 1.1 * hover), n)[-1, 2] > p.start_state[3] + 0.05
    assert roll(p, np.full(4, 0.9 * hover), n)[-1, 2] < p.start_state[3] - 0.05
    # differential thrust on front/back pitches it (rotor torques from site offsets)
    q = roll(p, np.array([1.2, 1.0, 0.8, 1.0]) * hover, 20)
    assert abs(q[-1, 5]) > 0.01  # qy


def test_car_drives_by_tyre_friction():
    p = aomj.load_problem("car")
    ix, iy, iyaw = qadr(p, "x"), qadr(p, "y"), qadr(p, "yaw")
    drive = p.controls.upper[0]
    q = roll(p, [drive, 0.0], 100)  # 1 s straight
    assert q[-1, ix] - q[0, ix] > 0.3
    assert abs(q[-1, iy]) < 1e-3 and abs(q[-1, iyaw]) < 1e-3
    assert roll(p, [-drive, 0.0], 100)[-1, ix] < p.start_state[1 + ix] - 0.3  # reverse
    assert roll(p, [drive, 0.5], 150)[-1, iyaw] > 0.3  # steering left turns left
    # without friction the wheels spin in place and the car goes nowhere
    m = p.model
    saved = m.geom_friction.copy()
    try:
        m.geom_friction[:, 0] = 0.0
        q = roll(p, [drive, 0.0], 100)
        assert abs(q[-1, ix] - p.start_state[1 + ix]) < 0.01
    finally:
        m.geom_friction[:] = saved


def test_pusher_pushes_box():
    p = aomj.load_problem("pusher")
    ipx, ibx, iby = qadr(p, "pusher_x"), qadr(p, "box_x"), qadr(p, "box_y")
    box0 = p.start_state[1 + ibx]
    q = roll(p, [0.3, 0.0], 150)  # towards the box
    assert q[-1, ibx] - box0 > 0.1
    assert q[-1, ipx] < q[-1, ibx]  # still behind it
    # moving away leaves it where it is (it cannot pull), and table friction stops it
    q = roll(p, [-0.3, 0.0], 100)
    assert q[-1, ibx] == pytest.approx(box0, abs=1e-6) and q[-1, iby] == pytest.approx(0.0, abs=1e-6)


def test_arm_pillar_is_an_obstacle():
    p = aomj.load_problem("arm")
    with aomj.Propagator(p, nthread=1) as pr:
        # full shoulder torque swings the stretched arm into the pillar
        e = pr.propagate(p.start_state[None], np.zeros(1), np.array([[4.0, 0.0, 0.0]]), np.array([300]))
        assert e.collided[0] and not e.feasible[0]


# ------------------------------------------------------------------------------ planning

@pytest.mark.parametrize("planner", ["ao-rrt", "ao-est"])
def test_short_plan_grows_tree(problem, planner):
    plan = getattr(aomj, "plan", None)
    if plan is None:
        pytest.skip("aomj.plan not available")
    r = plan(problem, planner=planner, iterations=60, seed=0, nthread=1)
    assert r.nodes > 10
    assert r.iterations >= 1
    if r.solved:
        rp = aomj.replay(problem, r.trajectory)
        assert rp.reached_goal and rp.obstacle_contacts == 0
        assert rp.cost == pytest.approx(r.cost, rel=1e-6, abs=1e-9)


# ------------------------------------------------------------------------------ spec choices (issue 6)

def test_quadrotor_attitude_limit_and_planning_state():
    p = aomj.load_problem("quadrotor")
    sp = p.space
    assert not any(n.startswith("base.w") for n in sp.names)  # spin rates: physics state only
    assert len(sp.names) == 10
    iw = sp.names.index("base.qw")
    assert sp.lower[iw] == pytest.approx(0.7)
    # hovering stays inside the box; a hard differential thrust tips it past the limit
    with aomj.Propagator(p, nthread=1) as pr:
        hover = 9.81 / 4
        e = pr.propagate(np.repeat(p.start_state[None], 2, axis=0), np.zeros(2),
                         np.array([[hover] * 4, [5.0, hover, 0.0, hover]]), np.array([30, 30]))
        assert e.feasible[0] and not e.feasible[1] and e.out_of_bounds[1]


@pytest.mark.parametrize("name,joint,lo,hi", [("car", "yaw", -1.2, 2.8), ("pusher", "box_yaw", -1.0, 1.8)])
def test_yaw_bounded_not_wrapped(name, joint, lo, hi):
    p = aomj.load_problem(name)
    i = p.space.names.index(joint)
    assert not p.space.wrap[i]
    assert (p.space.lower[i], p.space.upper[i]) == pytest.approx((lo, hi))
    assert p.start_x[i] == 0.0


def test_pusher_timestep_and_resting_box():
    p = aomj.load_problem("pusher")
    assert p.dt == pytest.approx(0.02)
    iz = qadr(p, "box_z")
    q = roll(p, [0.0, 0.0], 100)  # 2 s at rest: the box settles on the table, sinking < 5 mm
    assert np.abs(q[:, iz]).max() < 5e-3
