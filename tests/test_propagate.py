"""Propagation: feasibility (obstacles, bounds, divergence), exact step counts, goal stops, costs,
thread-count independence, and agreement with plain ``mujoco.mj_step``.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

import aomj
from models_for_tests import SLIDER_XML
from aomj import Propagator
from aomj.mjwarnings import collect
from aomj.problem import STATE_SPEC

MODELS = Path(__file__).resolve().parent.parent / "models"


@pytest.fixture(autouse=True)
def _quiet_mujoco():
    """These tests call the propagator directly, outside ``aomj.plan`` (which collects MuJoCo's
    warnings): the divergence tests would otherwise append to MUJOCO_LOG.TXT in the checkout."""
    with collect(report=False):
        yield

# A box that slides (and tips) on a ground plane, pushed by a motor: contacts that are not
# obstacles, so the constraint solver (and its warmstart) is part of ordinary dynamics.
SLIDER_TOML = """name = "slider"
model = "slider.xml"
[state]
coordinates = ["x", "x.vel"]
[state.bounds]
x = [-5.0, 5.0]
"x.vel" = [-20.0, 20.0]
[goal]
type = "box"
lower = { x = 1.0, "x.vel" = -20.0 }
upper = { x = 2.0, "x.vel" = 20.0 }
[controls]
duration = [0.0, 0.5]
[cost]
type = "time"
"""


def slider(tmp_path: Path, solver: str = "Newton") -> aomj.Problem:
    (tmp_path / "slider.xml").write_text(SLIDER_XML.format(solver=solver))
    (tmp_path / "slider.toml").write_text(SLIDER_TOML)
    return aomj.load_problem(tmp_path / "slider.toml")


def with_qpos(p: aomj.Problem, qpos, qvel=None, time: float | None = None) -> np.ndarray:
    s = p.start_state.copy()
    m = p.model
    s[1:1 + m.nq] = qpos
    if qvel is not None:
        s[1 + m.nq:1 + m.nq + m.nv] = qvel
    if time is not None:
        s[0] = time
    return s


def mj_step_states(p: aomj.Problem, state: np.ndarray, u: np.ndarray, k: int) -> np.ndarray:
    """States after each of k plain mj_step calls from ``state`` under constant ``u``."""
    m = p.model
    d = mujoco.MjData(m)
    mujoco.mj_setState(m, d, state, STATE_SPEC)
    d.ctrl[:] = u
    out = np.empty((k, p.nstate))
    for i in range(k):
        mujoco.mj_step(m, d)
        mujoco.mj_getState(m, d, out[i], STATE_SPEC)
    return out


@pytest.fixture(scope="module")
def kink():
    return aomj.load_problem("kink")


@pytest.fixture(scope="module")
def kprop(kink):
    with Propagator(kink, nthread=1) as pr:
        yield pr


# ---- obstacles and bounds ----------------------------------------------------------------
def test_drive_into_wall_stops_at_first_contact(kink, kprop):
    m = kink.model
    gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "obs3")
    rid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "robot")
    face = m.geom_pos[gid, 0] - m.geom_size[gid, 0]  # obs3's left face, x = 0.3
    r = m.geom_size[rid, 0]
    lo_y, hi_y = m.geom_pos[gid, 1] - m.geom_size[gid, 1], m.geom_pos[gid, 1] + m.geom_size[gid, 1]
    x0, y0, dt = 0.06, 0.25, kink.dt
    assert lo_y < y0 < hi_y
    # the point moves at (almost exactly) speed 1 along x: x_s = x0 + s dt; touches when x_s + r >= face
    s_touch = next(s for s in range(1, 1000) if x0 + s * dt + r >= face)
    u = np.array([[1.0, 0.0]])
    far = int(round(0.4 / dt))  # 0.4 long: past the wall
    ext = kprop.propagate(kink.start_state[None], np.zeros(1), u, np.array([far]), record=True)
    assert not ext.feasible[0] and ext.collided[0] and not ext.out_of_bounds[0] and not ext.diverged[0]
    assert ext.first_bad[0] == s_touch
    # the end state is the (first) contact state, and it is what mj_step gives there
    ref = mj_step_states(kink, kink.start_state, u[0], s_touch)
    np.testing.assert_array_equal(ext.state[0], ref[-1])
    assert abs(ext.x[0, 0] - (x0 + s_touch * dt)) < 1e-6 and abs(ext.x[0, 1] - y0) < 1e-12
    assert ext.x[0, 0] + r >= face and ext.x[0, 0] - dt + r < face
    # MuJoCo agrees the end state touches obs3, and the state before does not
    d = mujoco.MjData(m)
    for s, touching in [(s_touch, True), (s_touch - 1, False)]:
        mujoco.mj_setState(m, d, ref[s - 1], STATE_SPEC)
        mujoco.mj_forward(m, d)
        pairs = {(int(d.contact.geom1[i]), int(d.contact.geom2[i])) for i in range(d.ncon)}
        assert ((gid, rid) in pairs or (rid, gid) in pairs) == touching
    # stopping short of the wall is feasible
    ok = kprop.propagate(kink.start_state[None], np.zeros(1), u, np.array([s_touch - 1]))
    assert ok.feasible[0] and ok.first_bad[0] == 0


def test_leaving_bounds_is_infeasible(kink, kprop):
    start = with_qpos(kink, [0.06, 0.255])
    dt = kink.dt
    ext = kprop.propagate(start[None], np.zeros(1), np.array([[0.0, -1.0]]), np.array([int(round(0.4 / dt))]))
    # y_s = 0.255 - s dt < 0 first at s = 0.255 / dt + 1 (26 at dt = 0.01, 52 at 0.005)
    s_out = next(s for s in range(1, 1000) if 0.255 - s * dt < 0)
    assert not ext.feasible[0] and ext.out_of_bounds[0] and not ext.collided[0]
    assert ext.first_bad[0] == s_out and ext.x[0, 1] < 0 < ext.x[0, 1] + kink.dt
    ok = kprop.propagate(start[None], np.zeros(1), np.array([[0.0, -1.0]]), np.array([s_out - 1]))
    assert ok.feasible[0] and ok.x[0, 1] > 0


def test_truncate_ends_at_the_last_valid_state(kink, kprop):
    """truncate=True: an extension into a wall or out of the bounds ends one step before its
    first bad state, exactly the shorter rollout (same state, cost and sites), provided the
    problem's shortest duration remains; divergence is never truncated."""
    wall = (kink.start_state, np.array([1.0, 0.0]))
    down = (with_qpos(kink, [0.06, 0.255]), np.array([0.0, -1.0]))
    far = np.array([int(round(0.4 / kink.dt))])
    for start, u in (wall, down):
        plain = kprop.propagate(start[None], np.zeros(1), u[None], far)
        cut = kprop.propagate(start[None], np.zeros(1), u[None], far, truncate=True)
        k = int(plain.first_bad[0]) - 1
        assert not plain.feasible[0] and k >= kink.controls.min_steps
        short = kprop.propagate(start[None], np.zeros(1), u[None], np.array([k]))
        assert cut.feasible[0] and short.feasible[0] and cut.steps[0] == k
        for f in ("state", "x", "cost", "sites", "in_goal"):
            np.testing.assert_array_equal(getattr(cut, f), getattr(short, f))
        np.testing.assert_array_equal(cut.state[0], mj_step_states(kink, start, u, k)[-1])
    # a wall closer than the shortest duration (5 steps at unit speed): still infeasible
    m = kink.model
    gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "obs3")
    face = m.geom_pos[gid, 0] - m.geom_size[gid, 0]
    near = with_qpos(kink, [face - (kink.controls.min_steps - 1.5) * kink.dt, 0.25])
    ext = kprop.propagate(near[None], np.zeros(1), np.array([[1.0, 0.0]]), far, truncate=True)
    assert ext.first_bad[0] - 1 < kink.controls.min_steps
    assert not ext.feasible[0] and ext.collided[0]
    s = with_qpos(kink, [0.06, 0.25], [1e20, 0.0], time=2.5)
    ext = kprop.propagate(s[None], np.zeros(1), np.zeros((1, 2)), far, truncate=True)
    assert not ext.feasible[0] and ext.diverged[0]


# ---- divergence ----------------------------------------------------------------------------
def test_huge_start_velocity_diverges(kink, kprop):
    for t0 in (0.0, 2.5):  # from time 0 MuJoCo's reset state even has the expected time dt
        s = with_qpos(kink, [0.06, 0.25], [1e20, 0.0], time=t0)
        for k in (1, 3):
            ext = kprop.propagate(s[None], np.zeros(1), np.zeros((1, 2)), np.array([k]))
            assert not ext.feasible[0] and ext.diverged[0], (t0, k)
            assert ext.first_bad[0] == 1


DIVERGE_XML = """<mujoco model="blowup">
  <option timestep="0.01"/>
  <worldbody>
    <body name="b">
      <joint name="x" type="slide" axis="1 0 0"/>
      <geom name="g" type="sphere" size="0.1" mass="1" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator><motor name="f" joint="x" gear="1e30" ctrlrange="-1 1"/></actuator>
</mujoco>
"""
DIVERGE_TOML = """model = "blowup.xml"
[state.bounds]
x = [-1e300, 1e300]
"x.vel" = [-1e300, 1e300]
[goal]
type = "ball"
center = { x = 1.0 }
radius = 0.1
[controls]
duration = [0.01, 0.5]
[cost]
type = "path_length"
coordinates = ["x"]
"""


def test_unstable_model_diverges_without_exception(tmp_path):
    (tmp_path / "blowup.xml").write_text(DIVERGE_XML)
    (tmp_path / "blowup.toml").write_text(DIVERGE_TOML)
    p = aomj.load_problem(tmp_path / "blowup.toml")
    s = p.start_state
    later = s.copy()
    later[0] = 1.0
    with Propagator(p, nthread=1) as pr:
        ext = pr.propagate(np.stack([s, s, later, s]), np.zeros(4), np.array([[1.0], [1.0], [1.0], [0.0]]),
                           np.array([1, 10, 5, 10]))
    np.testing.assert_array_equal(ext.feasible, [False, False, False, True])
    np.testing.assert_array_equal(ext.diverged, [True, True, True, False])
    np.testing.assert_array_equal(ext.first_bad, [1, 1, 1, 0])


# ---- step counts ---------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["double_integrator", "pendulum", "dubins"])
def test_mixed_durations_take_exactly_their_steps(name):
    p = aomj.load_problem(name)
    rng = np.random.default_rng(0)
    steps = np.array([1, 7, p.controls.max_steps, 3, 1, 12])
    B = len(steps)
    u = p.controls.sample(rng, B)
    states = np.repeat(p.start_state[None], B, axis=0)
    with Propagator(p, nthread=1) as pr:
        ext = pr.propagate(states, np.zeros(B), u, steps, record=True)
        np.testing.assert_array_equal(ext.steps, steps)
        for i in range(B):
            ref = mj_step_states(p, states[i], u[i], int(steps[i]))
            # an infeasible one (leaving the velocity bounds) ends at its first bad state
            k = int(steps[i]) if ext.feasible[i] else int(ext.first_bad[i])
            assert 1 <= k <= steps[i]
            np.testing.assert_array_equal(ext.state[i], ref[k - 1])
            assert ext.state[i][0] == pytest.approx(k * p.dt, abs=1e-12)
            one = pr.propagate(states[i:i + 1], np.zeros(1), u[i:i + 1], steps[i:i + 1], record=True)
            np.testing.assert_array_equal(one.state[0], ext.state[i])
            np.testing.assert_array_equal(one.cost[0], ext.cost[i])
            # past an infeasible one's first bad state the rollout may have stopped early
            np.testing.assert_array_equal(one.path[0, :k + 1], ext.path[i, :k + 1])
            np.testing.assert_array_equal(ext.path[i, 1:k + 1], p.space.project(ref[:k]))


@pytest.mark.parametrize("name", ["kink", "pendulum", "dubins"])
def test_prefix_gives_the_states_and_costs_propagate_gives(name):
    """prefix (the states a feasible extension passed through, without the checks) returns
    bit for bit what propagate returns for the shorter duration: physics state, planning
    state, cost and sites."""
    p = aomj.load_problem(name)
    rng = np.random.default_rng(3)
    B = 12
    u = p.controls.sample(rng, B)
    full = np.full(B, p.controls.max_steps)
    states = np.repeat(p.start_state[None], B, axis=0)
    costs = rng.uniform(0, 1, B)
    with Propagator(p, nthread=1) as pr:
        ext = pr.propagate(states, costs, u, full)
        ok = ext.feasible & (ext.steps > 1)
        assert ok.sum() >= 4
        j = (rng.random(int(ok.sum())) * (ext.steps[ok] - 1)).astype(np.int64) + 1
        state, x, cost, sites = pr.prefix(states[ok], costs[ok], u[ok], j)
        short = pr.propagate(states[ok], costs[ok], u[ok], j)
        assert short.feasible.all()
        np.testing.assert_array_equal(state, short.state)
        np.testing.assert_array_equal(x, short.x)
        np.testing.assert_array_equal(cost, short.cost)
        np.testing.assert_array_equal(sites, short.sites)


def test_bad_arguments(kink, kprop):
    with pytest.raises(ValueError):
        kprop.propagate(kink.start_state[None], np.zeros(1), np.zeros((1, 2)), np.array([0]))
    with pytest.raises(ValueError):
        kprop.propagate(kink.start_state[None], np.zeros(1), np.zeros((1, 3)), np.array([1]))
    empty = kprop.propagate(np.zeros((0, kink.nstate)), np.zeros(0), np.zeros((0, 2)), np.zeros(0, int))
    assert len(empty.feasible) == 0 and empty.state.shape == (0, kink.nstate)


# ---- goal stops ----------------------------------------------------------------------------
def test_stop_at_goal_truncates_at_first_goal_state(kink, kprop):
    start = with_qpos(kink, [0.7525, 0.25])
    k = kink.controls.max_steps  # 0.15 long: into the goal ball, which starts 0.0875 ahead (no step lands on its edge)
    c, r = np.array([0.94, 0.25]), 0.1
    first = next(s for s in range(1, 1000) if np.linalg.norm([0.7525 + s * kink.dt - c[0], 0.0]) <= r)
    u = np.array([[1.0, 0.0]])
    ext = kprop.propagate(start[None], np.array([0.5]), u, np.array([k]), stop_at_goal=True, record=True)
    assert ext.feasible[0] and ext.in_goal[0] and ext.steps[0] == first
    assert ext.cost[0] == pytest.approx(0.5 + first * kink.dt, abs=1e-6)
    np.testing.assert_array_equal(ext.state[0], mj_step_states(kink, start, u[0], first)[-1])
    assert not kink.goal.contains(ext.path[0, first - 1])
    # without stop_at_goal the extension goes on; with a cost bound below the goal cost it does too
    full = kprop.propagate(start[None], np.array([0.5]), u, np.array([k]))
    assert full.steps[0] == k and full.in_goal[0]
    tight = kprop.propagate(start[None], np.array([0.5]), u, np.array([k]), stop_at_goal=True,
                            cost_bound=0.5 + (first + 2.5) * kink.dt)
    assert tight.steps[0] == first
    tighter = kprop.propagate(start[None], np.array([0.5]), u, np.array([k]), stop_at_goal=True,
                              cost_bound=0.5)
    assert tighter.steps[0] == k


def test_collision_before_goal_is_infeasible_after_goal_is_not(kink, kprop):
    # from (0.06, 0.25) the wall comes first: stop_at_goal cannot rescue it
    ext = kprop.propagate(kink.start_state[None], np.zeros(1), np.array([[1.0, 0.0]]),
                          np.array([int(round(0.4 / kink.dt))]), stop_at_goal=True)
    assert not ext.feasible[0]


# ---- costs ---------------------------------------------------------------------------------
def test_time_cost_is_steps_times_dt_exactly():
    p = aomj.load_problem("pendulum")
    steps = np.arange(1, p.controls.max_steps + 1)
    B = len(steps)
    with Propagator(p, nthread=1) as pr:
        ext = pr.propagate(np.repeat(p.start_state[None], B, axis=0), np.zeros(B),
                           np.full((B, 1), 2.0), steps, record=True)
    np.testing.assert_array_equal(ext.cost, steps * p.dt)
    np.testing.assert_array_equal(ext.path_cost[0, :2], [0.0, p.dt])


def test_path_length_of_straight_rollout_is_displacement(kink, kprop):
    start = with_qpos(kink, [0.1, 0.8])
    rng = np.random.default_rng(1)
    ang = rng.uniform(-np.pi, np.pi, 8)
    u = np.stack([np.cos(ang), np.sin(ang)], axis=1) * rng.uniform(0.1, 1.0, (8, 1))
    ang[:] = 0
    u[0] = [1.0, 0.0]
    steps = rng.integers(1, 16, 8)
    ext = kprop.propagate(np.repeat(start[None], 8, axis=0), np.full(8, 0.25), u, steps)
    assert ext.feasible.all()
    disp = np.linalg.norm(ext.x - kink.space.project(start), axis=1)
    np.testing.assert_allclose(ext.cost - 0.25, disp, rtol=0, atol=1e-9)


CALLABLE_TOML = """model = "{xml}"
[state]
coordinates = ["x", "y"]
[state.bounds]
x = [0.0, 1.0]
y = [0.0, 1.0]
[goal]
type = "ball"
center = {{ x = 0.94, y = 0.25 }}
radius = 0.1
[obstacles]
groups = [3]
[controls]
duration = [0.0, 0.15]
[cost]
type = "callable"
function = "{fn}"
"""


def test_callable_cost(tmp_path, monkeypatch):
    (tmp_path / "my_costs.py").write_text(
        "import numpy as np\n"
        "def y_weighted(x0, x1, u, dt):\n"
        "    return (1.0 + x0[..., 1]) * np.abs(x1[..., 0] - x0[..., 0]) + 0.0 * u[:, None, 0]\n"
        "def wrong_shape(x0, x1, u, dt):\n"
        "    return np.zeros(3)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    sys.modules.pop("my_costs", None)
    (tmp_path / "kink.xml").write_text((MODELS / "kink.xml").read_text())
    spec = tmp_path / "c.toml"
    spec.write_text(CALLABLE_TOML.format(xml="kink.xml", fn="my_costs:y_weighted"))
    p = aomj.load_problem(spec)
    start = with_qpos(p, [0.1, 0.8])
    u = np.array([[1.0, 0.0], [-0.5, 0.5]])
    with Propagator(p, nthread=1) as pr:
        ext = pr.propagate(np.stack([start, start]), np.zeros(2), u, np.array([10, 6]), record=True)
        assert ext.feasible.all()
        for i, k in enumerate([10, 6]):
            path = ext.path[i, :k + 1]
            want = np.sum((1.0 + path[:-1, 1]) * np.abs(np.diff(path[:, 0])))
            assert ext.cost[i] == pytest.approx(want, abs=1e-12)
        spec.write_text(CALLABLE_TOML.format(xml="kink.xml", fn="my_costs:wrong_shape"))
        bad = aomj.load_problem(spec)
    with Propagator(bad, nthread=1) as pr, pytest.raises(aomj.ProblemError, match="wrong_shape"):
        pr.propagate(start[None], np.zeros(1), u[:1], np.array([3]))
    spec.write_text(CALLABLE_TOML.format(xml="kink.xml", fn="my_costs_missing:y_weighted"))
    with pytest.raises(aomj.ProblemError, match="my_costs_missing"):
        aomj.load_problem(spec)
    sys.modules.pop("my_costs", None)


# ---- threads -------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["kink", "pendulum", "dubins", "slider"])
def test_threads_give_bit_identical_results(name, tmp_path):
    p = slider(tmp_path) if name == "slider" else aomj.load_problem(name)
    rng = np.random.default_rng(2)
    B = 64
    u = p.controls.sample(rng, B)
    steps = p.controls.sample_steps(rng, B)
    states = np.repeat(p.start_state[None], B, axis=0)
    costs = rng.uniform(0, 1, B)
    with Propagator(p, nthread=1) as a, Propagator(p, nthread=2) as b:
        ea = a.propagate(states, costs, u, steps, record=True)
        eb = b.propagate(states, costs, u, steps, record=True)
        # and a second round from the ends (the thread pool's data objects are reused)
        ea2 = a.propagate(ea.state, ea.cost, u[::-1], steps[::-1], record=True)
        eb2 = b.propagate(eb.state, eb.cost, u[::-1], steps[::-1], record=True)
    for x, y in [(ea, eb), (ea2, eb2)]:
        for f in ("feasible", "steps", "state", "x", "cost", "first_bad", "path", "path_cost"):
            np.testing.assert_array_equal(getattr(x, f), getattr(y, f), err_msg=f)


# ---- warmstart -----------------------------------------------------------------------------
@pytest.mark.parametrize("solver", ["Newton", "PGS"])
def test_chained_extensions_match_mj_step_with_rollout_warmstart(tmp_path, solver):
    """Each extension is one mujoco.rollout call, which starts from a zero qacc_warmstart. A
    chained propagation equals a continuous mj_step run exactly when that run zeroes
    qacc_warmstart at each segment boundary, as aomj's replay does."""
    p = slider(tmp_path, solver)
    segs = [(np.array([15.0]), 30), (np.array([-5.0]), 20), (np.array([8.0]), 25)]
    with Propagator(p, nthread=1) as pr:
        s, c, ends = p.start_state[None], np.zeros(1), []
        for u, k in segs:
            ext = pr.propagate(s, c, u[None], np.array([k]))
            assert ext.feasible[0]
            s, c = ext.state, ext.cost
            ends.append(s[0])
    m = p.model
    d = mujoco.MjData(m)
    mujoco.mj_setState(m, d, p.start_state, STATE_SPEC)
    got = np.empty(p.nstate)
    ncon = 0
    for (u, k), end in zip(segs, ends):
        d.ctrl[:] = u
        d.qacc_warmstart[:] = 0.0
        for _ in range(k):
            mujoco.mj_step(m, d)
            ncon = max(ncon, d.ncon)
        mujoco.mj_getState(m, d, got, STATE_SPEC)
        np.testing.assert_array_equal(got, end)
    assert ncon > 0  # the box really is in contact with the ground


def test_shared_and_split_rollouts_are_exact():
    """Members with the same start and control share one rollout, and short and long members may
    be rolled in separate groups: each must still be exactly its own mj_step run."""
    p = aomj.load_problem("pendulum")
    rng = np.random.default_rng(5)
    B = 24
    steps = np.where(np.arange(B) < 20, rng.integers(1, 4, B), 50)
    u = np.array([[-2.0], [0.0], [2.0]])[rng.integers(0, 3, B)]
    states = np.repeat(p.start_state[None], B, axis=0)
    states[::2, 0] = 1.0  # two distinct start times
    with Propagator(p, nthread=1) as pr:
        ext = pr.propagate(states, np.zeros(B), u, steps, record=True)
        assert ext.rollout_steps <= B * (steps.max() + 1)
    for i in range(B):
        ref = mj_step_states(p, states[i], u[i], int(steps[i]))
        assert ext.feasible[i] and ext.steps[i] == steps[i]
        np.testing.assert_array_equal(ext.state[i], ref[-1])
        np.testing.assert_array_equal(ext.path[i, 1:steps[i] + 1], p.space.project(ref))


# ---- chunked rollouts ----------------------------------------------------------------------
def test_chunking_is_exact_only_when_obstacles_are_the_only_constraints(tmp_path):
    from aomj.propagate import chunking_is_exact

    for name in ("kink", "flappy", "pendulum", "dubins"):
        p = aomj.load_problem(name)
        assert chunking_is_exact(p.model, p.obstacle_geoms), name
        assert Propagator(p, nthread=1).chunks > 1
    # the slider's box rests on the ground: contacts that are not obstacles
    s = slider(tmp_path)
    assert not chunking_is_exact(s.model, s.obstacle_geoms)
    assert Propagator(s, nthread=1).chunks == 1
    # kink without its obstacles named as obstacles: robot-wall contacts are ordinary dynamics
    k = aomj.load_problem("kink")
    assert not chunking_is_exact(k.model, np.zeros(0, dtype=int))
    # a joint limit is a constraint too
    m = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><body><joint name="j" range="-1 1"/><geom size="0.1"/></body></worldbody></mujoco>')
    assert m.jnt_limited.any() and not chunking_is_exact(m, np.zeros(0, dtype=int))


class _Starts:
    """Start states for batches of extensions: the problem's start, grown by the ends of
    earlier batches, so later batches start all over the reachable set."""

    def __init__(self, p):
        self.p = p
        self.states, self.costs = p.start_state[None], np.zeros(1)

    def batch(self, rng, B=96):
        """(states, costs, controls, steps) of B extensions from random pool members."""
        i = rng.integers(len(self.states), size=B)
        u, k = self.p.controls.sample(rng, B), self.p.controls.sample_steps(rng, B)
        return self.states[i], self.costs[i], u, k

    def grow(self, ext, keep):
        self.states = np.concatenate([self.states, ext.state[keep]])
        self.costs = np.concatenate([self.costs, ext.cost[keep]])


@pytest.mark.parametrize("name", ["pendulum", "acrobot", "kink", "arm"])
def test_the_last_state_alone_is_the_traces_last_column(name):
    """The bound check after a first chunk reads state n's planning state, features and cost
    alone (Propagator._last: for a time cost without the states before it), bit for bit what
    the whole trace (Propagator._trace) gives there, for every n."""
    p = aomj.load_problem(name)
    rng = np.random.default_rng(6)
    with Propagator(p, nthread=1) as prop:
        s0, c0, u, k = _Starts(p).batch(rng, 24)
        c0 = c0 + rng.uniform(0.0, 3.0, len(c0))
        out, sens, _ = prop._rollout_split(s0, u, k + 1)
        for n in range(1, int(k.max()) + 1):
            X, S, cum = prop._trace(s0, c0, u, out[:, :n], sens[:, : n + 1], n)
            x, s, c = prop._last(s0, c0, u, out[:, :n], sens[:, : n + 1], n)
            for a, b in ((X[:, -1], x), (S[:, -1], s), (cum[:, -1], c)):
                assert a.shape == b.shape and a.tobytes() == b.tobytes(), n


@pytest.mark.parametrize("name", ["kink", "flappy", "quadrotor", "pendulum"])
def test_chunked_rollouts_equal_one_rollout(name):
    """Rollouts cut into chunks, with members that hit an obstacle or leave the bounds
    stopped early, give exactly what one rollout gives, over a growing set of start states."""
    p = aomj.load_problem(name)
    rng = np.random.default_rng(3)
    whole, chunked = Propagator(p, nthread=1), Propagator(p, nthread=1)
    whole.chunks = 1
    # at most two calls a rollout, so that the steps saved are the chunks' own (grouping by
    # length saves steps too, in both, and is tested on its own below)
    whole.max_calls = chunked.max_calls = 2
    assert chunked.chunks > 1
    starts = _Starts(p)
    infeasible = 0
    for _ in range(5):
        s0, c0, u, k = starts.batch(rng)
        for truncate, goal in [(False, False), (True, True)]:
            a = whole.propagate(s0, c0, u, k, record=True, stop_at_goal=goal, truncate=truncate)
            b = chunked.propagate(s0, c0, u, k, record=True, stop_at_goal=goal, truncate=truncate)
            for f in ("feasible", "collided", "out_of_bounds", "diverged", "truncated", "first_bad", "in_goal",
                      "steps"):
                np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
            ok = a.feasible
            for f in ("state", "x", "cost", "sites"):
                np.testing.assert_array_equal(getattr(a, f)[ok], getattr(b, f)[ok], err_msg=f)
            for r in range(len(u)):  # each path up to its end (feasible) or first bad state
                e = a.steps[r] if ok[r] else a.first_bad[r]
                np.testing.assert_array_equal(a.path[r, :e + 1], b.path[r, :e + 1])
                np.testing.assert_array_equal(a.path_cost[r, :e + 1], b.path_cost[r, :e + 1])
            infeasible += int((~ok).sum())
        starts.grow(a, a.feasible)
    assert chunked.rollout_steps < whole.rollout_steps
    if name != "pendulum":
        assert infeasible > 0  # the comparison covered members that were stopped early


@pytest.mark.parametrize("name", ["kink", "box", "flappy", "dubins", "double_integrator", "pendulum"])
def test_stopping_over_the_bound_keeps_every_useful_extension(name):
    """With a consistent heuristic, members stopped once c + h passes the bound are exactly
    the ones that would have ended over it: the useful extensions (feasible, under the bound)
    and the goal hits are the same, bit for bit, and fewer steps are simulated."""
    p = aomj.load_problem(name)
    assert p.cost.monotone
    rng = np.random.default_rng(5)
    plain, stopping = Propagator(p, nthread=1), Propagator(p, nthread=1)
    starts = _Starts(p)
    stopped = 0
    for _ in range(5):
        s0, c0, u, k = starts.batch(rng)
        probe = plain.propagate(s0, c0, u, k)
        f = probe.cost + p.cost.h(probe.x, probe.sites)
        bound = float(np.quantile(f[probe.feasible], 0.5)) if probe.feasible.any() else np.inf
        for truncate in (False, True):
            a = plain.propagate(s0, c0, u, k, stop_at_goal=True, cost_bound=bound, truncate=truncate)
            b = stopping.propagate(s0, c0, u, k, stop_at_goal=True, cost_bound=bound, truncate=truncate,
                                   stop_over_bound=True)
            assert not a.over_bound.any()
            fa = a.cost + p.cost.h(a.x, a.sites)
            useful = a.feasible & (fa < bound)
            np.testing.assert_array_equal(useful, b.feasible & (b.cost + p.cost.h(b.x, b.sites) < bound))
            for fld in ("state", "x", "cost", "sites", "steps", "in_goal", "truncated"):
                np.testing.assert_array_equal(getattr(a, fld)[useful], getattr(b, fld)[useful], err_msg=fld)
            # every stopped member would have ended infeasible or at or over the bound
            assert not useful[b.over_bound].any()
            assert not (b.over_bound & (b.feasible | b.collided | b.out_of_bounds | b.truncated)).any()
            stopped += int(b.over_bound.sum())
        starts.grow(a, useful)
    assert stopped > 0
    assert stopping.rollout_steps < plain.rollout_steps


def test_only_consistent_heuristics_stop_rollouts_at_the_bound(tmp_path):
    """Path length with a straight-line heuristic over the same coordinates is recognised as
    consistent; other heuristics count only where the spec declares them consistent (the
    bundled time-cost problems do, with the argument in their spec), never by default."""
    monotone = {name: aomj.load_problem(name).cost.monotone
                for name in ("kink", "box", "bugtrap", "flappy", "dubins", "double_integrator", "pendulum",
                             "quadrotor")}
    assert monotone == {"kink": True, "box": True, "bugtrap": True, "flappy": True, "dubins": True,
                        "double_integrator": True, "pendulum": True, "quadrotor": False}
    for name in ("dubins", "double_integrator", "pendulum"):  # the same problem, undeclared
        shutil.copy(MODELS / f"{name}.xml", tmp_path / f"{name}.xml")
        spec = tmp_path / f"{name}.toml"
        spec.write_text((MODELS / f"{name}.toml").read_text().replace("consistent = true", ""))
        p = aomj.load_problem(spec)
        assert not p.cost.monotone
        prop = Propagator(p, nthread=1)
        u, k = p.controls.sample(np.random.default_rng(0), 32), np.full(32, 20)
        e = prop.propagate(np.repeat(p.start_state[None], 32, axis=0), np.zeros(32), u, k, stop_at_goal=True,
                           cost_bound=0.01, stop_over_bound=True)
        assert not e.over_bound.any()


def test_length_groups_partition_the_batch_into_few_calls():
    from aomj.propagate import length_groups

    rng = np.random.default_rng(0)
    need = rng.integers(51, 402, 80)
    for max_calls in (1, 2, 5, 16):
        groups = length_groups(need, max_calls)
        assert 1 <= len(groups) <= max_calls
        np.testing.assert_array_equal(np.sort(np.concatenate(groups)), np.arange(80))
        rolled = sum(len(g) * need[g].max() for g in groups)
        assert rolled <= 80 * need.max()
    # many calls roll little more than each member's own need
    assert sum(len(g) * need[g].max() for g in length_groups(need)) < 1.1 * need.sum()
    assert len(length_groups(np.full(80, 200))) == 1  # equal lengths: one call


def test_length_groups_split_the_most_wasteful_part_first():
    """With more parts worth splitting than calls allowed, the calls go where they save most: a
    large batch of widely spread durations (lookahead trials on a fine timestep) rolls little
    more than its members' own steps, and cheaper calls split it further."""
    from aomj.propagate import length_groups

    rng = np.random.default_rng(1)
    need = rng.integers(51, 402, 640)
    rolled = sum(len(g) * need[g].max() for g in length_groups(need, 16))
    assert rolled < 1.06 * need.sum()
    short = rng.integers(5, 42, 64)  # an RK4 model's extensions: a call is worth fewer steps
    dear = sum(len(g) * short[g].max() for g in length_groups(short, 16))
    cheap = length_groups(short, 16, call_cost=2.0, member_cost=0.5)
    assert sum(len(g) * short[g].max() for g in cheap) < dear
    np.testing.assert_array_equal(np.sort(np.concatenate(cheap)), np.arange(64))


def _length_groups_by_members(need, max_calls, call_cost, member_cost):
    """length_groups' greedy split searched member by member, every split point tried: the
    reference its search over runs of equal needs must agree with."""
    import heapq

    order = np.argsort(need, kind="stable")
    if max_calls <= 1 or len(need) < 2:
        return [order]
    srt = need[order].astype(np.float64)

    def best_split(lo, hi):
        U = hi - lo
        if U < 2:
            return 0.0, lo
        c = np.arange(1.0, U) * (srt[lo: hi - 1] - srt[hi - 1])
        b = int(np.argmin(c))
        return float(-c[b] - call_cost - member_cost * U), lo + b + 1

    save, mid = best_split(0, len(need))
    heap, out = [(-save, 0, len(need), mid)], []
    while heap:
        neg, lo, hi, mid = heapq.heappop(heap)
        if -neg <= 0 or len(heap) + len(out) + 2 > max_calls:
            out.append((lo, hi))
            continue
        for a, b in ((lo, mid), (mid, hi)):
            heapq.heappush(heap, (-best_split(a, b)[0], a, b, best_split(a, b)[1]))
    return [order[lo:hi] for lo, hi in sorted(out)]


def test_length_groups_split_where_a_search_of_every_member_would():
    """Searching split points only at the ends of runs of equal needs (a few in plain floats,
    many as arrays) gives exactly the groups of trying every member, ties included."""
    from aomj.propagate import length_groups

    rng = np.random.default_rng(5)
    split = 0
    for _ in range(600):
        n, top = int(rng.integers(1, 200)), int(rng.choice([2, 3, 8, 40, 400]))
        need = rng.integers(1, top + 1, n)
        args = int(rng.choice([1, 2, 5, 16])), float(rng.choice([0.0, 2.0, 8.0])), float(rng.choice([0.0, 0.5, 2.0]))
        got, want = length_groups(need, *args), _length_groups_by_members(need, *args)
        assert [g.tolist() for g in got] == [g.tolist() for g in want], (need.tolist(), args)
        split += len(got) > 1
    assert split > 300


def test_an_rk4_model_counts_a_rollout_call_as_fewer_of_its_steps():
    euler, rk4 = aomj.load_problem("pendulum"), aomj.load_problem("double_integrator")
    assert euler.model.opt.integrator != mujoco.mjtIntegrator.mjINT_RK4
    assert rk4.model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    with Propagator(euler, nthread=1) as a, Propagator(rk4, nthread=1) as b:
        assert b.call_cost * 4 == a.call_cost and b.member_cost * 4 == a.member_cost


def test_a_plan_on_an_rk4_model_replays_at_its_cost():
    """Cartpole (RK4): the grouped rollouts of a seeded plan are what plain mj_step gives."""
    p = aomj.load_problem("cartpole")
    r = aomj.plan(p, "ao-est", iterations=400, seed=0, nthread=1)
    assert r.solved
    check = aomj.replay(p, r.trajectory)
    assert check.reached_goal and check.obstacle_contacts == 0
    assert abs(check.cost - r.cost) < 1e-9
    assert check.final_error == 0.0  # every segment ends where the planner's rollout did, bit for bit


@pytest.mark.parametrize("name", ["pendulum", "kink", "double_integrator"])
def test_length_grouped_rollouts_equal_one_rollout(name, monkeypatch):
    """Extensions of mixed durations rolled in groups by length give exactly what one call gives."""
    p = aomj.load_problem(name)
    rng = np.random.default_rng(4)
    starts = _Starts(p)
    one, many = Propagator(p, nthread=1), Propagator(p, nthread=1)
    one.max_calls = 1
    for _ in range(3):
        s0, c0, u, k = starts.batch(rng)
        k = rng.integers(1, 3 * p.controls.max_steps, len(k))
        a = one.propagate(s0, c0, u, k, record=True, stop_at_goal=True)
        b = many.propagate(s0, c0, u, k, record=True, stop_at_goal=True)
        for f in ("feasible", "collided", "out_of_bounds", "diverged", "first_bad", "in_goal", "steps", "state",
                  "x", "cost", "sites"):
            np.testing.assert_array_equal(getattr(a, f), getattr(b, f), err_msg=f)
        for r in range(len(u)):
            e = a.steps[r] if a.feasible[r] else a.first_bad[r]
            np.testing.assert_array_equal(a.path[r, :e + 1], b.path[r, :e + 1])
        starts.grow(a, a.feasible)
    assert many.rollout_steps < one.rollout_steps
