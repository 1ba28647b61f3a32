"""The bundled models realise the paper's dynamics and geometry (plain MuJoCo, no loader).

Each model is loaded with ``mujoco.MjModel.from_xml_path`` and rolled out with
``mujoco.rollout`` under constant controls; the result is compared with the paper's equations
integrated independently here (closed form or ``scipy.integrate.solve_ivp``).
"""

from __future__ import annotations

import sys

import importlib.util
import math
if sys.version_info >= (3, 11):
    import tomllib
else:  # Python 3.10
    import tomli as tomllib
from pathlib import Path

import mujoco
import numpy as np
import pytest
from mujoco import rollout
from scipy.integrate import solve_ivp

MODELS = Path(__file__).resolve().parent.parent / "models"
ROOT = MODELS.parent
ALL = ["kink", "bugtrap", "box", "dubins", "double_integrator", "pendulum", "flappy", "flappy_low"]
KINEMATIC = ["kink", "bugtrap", "box"]


def load(name):
    return mujoco.MjModel.from_xml_path(str(MODELS / f"{name}.xml"))


def sidecar(name):
    with open(MODELS / f"{name}.toml", "rb") as f:
        return tomllib.load(f)


def start_state(m, qpos=None, qvel=None):
    """FULLPHYSICS state at the 'start' keyframe (or at the given qpos/qvel)."""
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "start"))
    if qpos is not None:
        d.qpos[:] = qpos
    if qvel is not None:
        d.qvel[:] = qvel
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    s = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, s, spec)
    return s


def roll(m, x0s, ctrls, nstep):
    """Roll out B initial states under B constant controls; returns qpos, qvel (B, T, .)."""
    init = np.array(x0s, dtype=float)
    ctrl = np.repeat(np.array(ctrls, dtype=float)[:, None, :], nstep, axis=1)
    state, _ = rollout.rollout(m, mujoco.MjData(m), init, ctrl)
    # FULLPHYSICS layout: time, qpos, qvel, ...
    qpos = state[..., 1:1 + m.nq]
    qvel = state[..., 1 + m.nq:1 + m.nq + m.nv]
    return state[..., 0], qpos, qvel


def test_state_layout_assumed_by_roll():
    m = load("pendulum")
    s = start_state(m, qpos=[0.25], qvel=[-0.5])
    assert s[1] == 0.25 and s[2] == -0.5


# --------------------------------------------------------------------------- sidecars

@pytest.mark.parametrize("name", ALL)
def test_sidecar_matches_model(name):
    cfg = sidecar(name)
    m = mujoco.MjModel.from_xml_path(str(MODELS / cfg["model"]))
    joints = {m.joint(i).name for i in range(m.njnt)}
    for c in cfg["state"]["coordinates"]:
        assert c.removesuffix(".vel") in joints, c
    # the TOML start equals the "start" keyframe
    key = m.key("start")
    np.testing.assert_array_equal(key.qpos, cfg["start"]["qpos"])
    np.testing.assert_array_equal(key.qvel, cfg["start"]["qvel"])
    acts = {m.actuator(i).name for i in range(m.nu)}
    for a in cfg["controls"].get("discrete", {}):
        assert a in acts
    if cfg["controls"].get("type") == "discrete":
        assert all(len(row) == m.nu for row in cfg["controls"]["values"])


def test_sidecar_numbers_follow_benchmarks():
    assert sidecar("kink")["goal"]["center"] == {"x": 0.94, "y": 0.25}
    assert sidecar("box")["goal"]["center"] == {"x": 0.9, "y": 0.5}
    dub = sidecar("dubins")
    assert dub["goal"]["center"] == {"x": 0.5, "y": 0.7, "theta": 0.0}
    assert dub["metric"]["weights"]["theta"] == pytest.approx(1 / (2 * math.pi))
    assert dub["controls"]["duration"] == [0.0, 0.25]
    di = sidecar("double_integrator")
    assert di["goal"]["radius"] == 0.2 and di["controls"]["duration"] == [0.0, 0.5]
    pen = sidecar("pendulum")
    assert pen["goal"]["lower"]["hinge"] == pytest.approx(math.pi - 0.1)
    assert pen["goal"]["upper"]["hinge"] == pytest.approx(math.pi + 0.1)
    assert pen["controls"]["values"] == [[-2.0], [0.0], [2.0]]
    for f in ("flappy", "flappy_low"):
        fl = sidecar(f)
        assert fl["goal"]["lower"] == {"x": 900.0, "y": 150.0}
        assert fl["goal"]["upper"] == {"x": 1000.0, "y": 250.0}
        assert fl["controls"]["duration"] == [0.0, 10.0]
    assert sidecar("flappy_low")["cost"]["function"] == "aomj.examples:flappy_lower_half_length"
    for k in KINEMATIC:
        c = sidecar(k)["controls"]
        assert c["max_norm"] == c["min_norm"] == 1.0 and c["duration"] == [0.05, 0.15]


# --------------------------------------------------------------------------- dynamics

def test_pendulum_matches_ode():
    """Semi-implicit Euler at 0.01 s of omega' = -9.8 sin(theta) + tau, integrated here step by
    step: equal to 1e-9 over 2 s; and within 0.15 (rad, rad/s) of an accurate solve_ivp
    solution over 2 s (the scheme's O(dt) error; measured 0.10)."""
    m = load("pendulum")
    starts = [(0.0, 0.0), (1.0, -2.0), (3.0, 0.3)]
    taus = [-2.0, 0.0, 2.0]
    cases = [(s, t) for s in starts for t in taus]
    nstep = 200
    dt = 0.01
    x0s = [start_state(m, qpos=[s[0]], qvel=[s[1]]) for s, _ in cases]
    time, qpos, qvel = roll(m, x0s, [[t] for _, t in cases], nstep)
    t_eval = dt * np.arange(1, nstep + 1)
    np.testing.assert_allclose(time[0], t_eval, atol=1e-12)
    worst_scheme = worst_ode = 0.0
    for i, (s, tau) in enumerate(cases):
        th, om = s
        ths, oms = [], []
        for _ in range(nstep):
            om = om + dt * (-9.8 * math.sin(th) + tau)
            th = th + dt * om
            ths.append(th)
            oms.append(om)
        worst_scheme = max(worst_scheme, np.abs(qpos[i, :, 0] - ths).max(), np.abs(qvel[i, :, 0] - oms).max())
        sol = solve_ivp(lambda t, y: [y[1], -9.8 * math.sin(y[0]) + tau], (0, t_eval[-1]), s,
                        t_eval=t_eval, rtol=1e-12, atol=1e-12, method="DOP853")
        err = max(np.abs(qpos[i, :, 0] - sol.y[0]).max(), np.abs(qvel[i, :, 0] - sol.y[1]).max())
        worst_ode = max(worst_ode, err)
    assert worst_scheme < 1e-9, worst_scheme  # measured 2e-11 (round-off, inertia 1 + 1e-12)
    assert worst_ode < 0.15, worst_ode  # measured 0.10 (semi-implicit Euler, 200 steps of 0.01 s)
    # sanity: the torque matters and gravity wins against 2 N m (it cannot lift directly)
    assert qpos[1, -1, 0] != qpos[0, -1, 0]
    assert np.abs(qpos[2, :, 0]).max() < 0.5


def test_double_integrator_matches_closed_form():
    """q(t) = q0 + v0 t + u t^2 / 2, v = v0 + u t: exact to round-off (< 1e-12)."""
    m = load("double_integrator")
    us = [(5.0, 0.0), (-5.0, 3.0), (1.5, -2.5), (0.0, 0.0)]
    q0, v0 = np.array([0.06, 0.25]), np.array([0.3, -0.2])
    nstep = 10
    _, qpos, qvel = roll(m, [start_state(m, qpos=q0, qvel=v0)] * len(us), us, nstep)
    t = (0.05 * np.arange(1, nstep + 1))[:, None]
    for i, u in enumerate(us):
        u = np.array(u)
        np.testing.assert_allclose(qpos[i], q0 + v0 * t + 0.5 * u * t**2, rtol=0, atol=1e-12)
        np.testing.assert_allclose(qvel[i], v0 + u * t, rtol=0, atol=1e-12)


def test_flappy_matches_closed_form():
    """x = 50 + 5 t, y = 250 + v0 t + (-1 + 4u) t^2 / 2 over 10 s from the start: < 1e-9 px."""
    m = load("flappy")
    nstep = 50  # 10 s at 0.2 s
    _, qpos, qvel = roll(m, [start_state(m)] * 2, [[0.0], [1.0]], nstep)
    t = 0.2 * np.arange(1, nstep + 1)
    for i, u in enumerate([0.0, 1.0]):
        a = -1.0 + 4.0 * u
        np.testing.assert_allclose(qpos[i, :, 0], 50 + 5 * t, rtol=0, atol=1e-9)
        np.testing.assert_allclose(qvel[i, :, 0], 5.0, rtol=0, atol=1e-12)
        np.testing.assert_allclose(qpos[i, :, 1], 250 + 0.5 * a * t**2, rtol=0, atol=1e-9)
        np.testing.assert_allclose(qvel[i, :, 1], a * t, rtol=0, atol=1e-9)


def test_flappy_piecewise_constant_exact():
    """A switch of u between rollouts continues exactly from the stored state."""
    m = load("flappy")
    _, qp1, qv1 = roll(m, [start_state(m)], [[1.0]], 10)
    _, qp2, qv2 = roll(m, [start_state(m, qpos=qp1[0, -1], qvel=qv1[0, -1])], [[0.0]], 10)
    # after 2 s at +3: y = 256, v = 6; then 2 s at -1: y = 256 + 12 - 2 = 266, v = 4
    assert qp2[0, -1, 1] == pytest.approx(266.0, abs=1e-9)
    assert qv2[0, -1, 1] == pytest.approx(4.0, abs=1e-9)
    assert qp2[0, -1, 0] == pytest.approx(70.0, abs=1e-9)


@pytest.mark.parametrize("v", [1.0, -1.0])
def test_dubins_arcs(v):
    """Constant (v, phi): theta = phi t; (x, y) on a circle of radius 1/|phi| (rel. 1e-4),
    within 2e-4 + (h/2)|phi| t of the exact arc (Euler's half-step heading lag; measured
    3.8e-3 at |phi| = pi, t = 0.25); straight line for phi = 0 (within 1e-6)."""
    m = load("dubins")
    h = m.opt.timestep
    phis = [math.pi, -math.pi, 2.0, -1.0, 0.0]
    nstep = 25  # one full 0.25 s extension
    theta0 = 0.4
    p0 = np.array([0.5, 0.3])
    x0 = start_state(m, qpos=[*p0, theta0])
    _, qpos, qvel = roll(m, [x0] * len(phis), [[v, p] for p in phis], nstep)
    t = h * np.arange(1, nstep + 1)
    for i, phi in enumerate(phis):
        xy, th = qpos[i, :, :2], qpos[i, :, 2]
        np.testing.assert_allclose(th, theta0 + phi * t, atol=1e-6)
        np.testing.assert_allclose(np.hypot(*qvel[i, :, :2].T), 1.0, atol=1e-5)  # speed |v|
        if phi == 0.0:
            exact = p0 + v * t[:, None] * np.array([math.cos(theta0), math.sin(theta0)])
            np.testing.assert_allclose(xy, exact, atol=1e-6)
            continue
        r = 1.0 / abs(phi)
        exact_c = p0 + (v / phi) * np.array([-math.sin(theta0), math.cos(theta0)])
        exact = exact_c + (v / phi) * np.stack([np.sin(theta0 + phi * t), -np.cos(theta0 + phi * t)], 1)
        dev = np.linalg.norm(xy - exact, axis=1)
        assert np.all(dev <= 2e-4 + 0.5 * h * abs(phi) * t), dev.max()
        # circle through the start and the rolled-out points: least-squares fit
        pts = np.vstack([p0, xy])
        A = np.column_stack([2 * pts, np.ones(len(pts))])
        sol, *_ = np.linalg.lstsq(A, (pts**2).sum(1), rcond=None)
        c = sol[:2]
        rad = math.sqrt(sol[2] + c @ c)
        assert abs(rad - r) / r < 1e-4, (rad, r)
        assert np.abs(np.linalg.norm(pts - c, axis=1) - rad).max() < 1e-7
        # turning left (phi v > 0) puts the centre on the left of the initial heading
        left = np.array([-math.sin(theta0), math.cos(theta0)])
        assert np.sign((c - p0) @ left) == np.sign(v / phi)


@pytest.mark.parametrize("name", KINEMATIC)
def test_kinematic_constant_velocity(name):
    """q' = u: positions start + u t and velocity u within 1e-6 over one 0.15 s extension."""
    m = load(name)
    us = [(0.6, -0.8), (-1.0, 0.0), (0.3, 0.2), (0.0, 1.0)]
    x0 = start_state(m)
    p0 = m.key("start").qpos.copy()
    nstep = 15
    _, qpos, qvel = roll(m, [x0] * len(us), us, nstep)
    t = (m.opt.timestep * np.arange(1, nstep + 1))[:, None]
    for i, u in enumerate(us):
        np.testing.assert_allclose(qpos[i], p0 + np.array(u) * t, rtol=0, atol=1e-6)
        np.testing.assert_allclose(qvel[i], np.broadcast_to(u, (nstep, 2)), rtol=0, atol=1e-6)
    # a velocity change takes effect within one step
    _, qp2, qv2 = roll(m, [start_state(m, qpos=qpos[0, -1], qvel=qvel[0, -1])], [us[1]], 1)
    np.testing.assert_allclose(qv2[0, 0], us[1], atol=1e-5)


# --------------------------------------------------------------------------- geometry

def obstacle_geoms(m):
    return [i for i in range(m.ngeom) if m.geom_group[i] == 3]


def n_contacts(m, qpos):
    d = mujoco.MjData(m)
    d.qpos[:] = qpos
    mujoco.mj_forward(m, d)
    return d.ncon


@pytest.mark.parametrize("name", ["kink", "bugtrap", "box", "dubins", "double_integrator", "pendulum", "flappy"])
def test_start_contact_free(name):
    m = load(name)
    assert n_contacts(m, m.key("start").qpos) == 0
    obs = obstacle_geoms(m)
    for g in obs:  # obstacles: box geoms that collide with the robot but never with each other
        assert m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX
        assert m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 1
    if obs:
        # the contact check is live: the robot placed in an obstacle's centre touches it
        g = obs[0]
        centre = m.geom_pos[g]
        q = [centre[0], centre[2]] if name == "flappy" else centre[:2]
        assert n_contacts(m, q) > 0


def rects(m, axes):
    out = []
    for g in obstacle_geoms(m):
        c, s = m.geom_pos[g][list(axes)], m.geom_size[g][list(axes)]
        out.append(tuple(np.round(np.concatenate([c - s, c + s]), 9)))
    return sorted(out)


def test_kink_obstacles_equal_benchmarks():
    w = 0.02
    expected = [(0.3, 0, 0.5 + w / 2, 0.2 - w / 2), (0.5 + w / 2, 0, 0.7, 0.3 - w / 2),
                (0.3, 0.2 + w / 2, 0.5 - w / 2, 0.7), (0.5 - w / 2, 0.3 + w / 2, 0.7, 0.7)]
    got = rects(load("kink"), (0, 1))
    assert len(got) == 4
    np.testing.assert_allclose(got, sorted(expected), atol=1e-12)


def test_flappy_obstacles_equal_benchmarks():
    table = [(175, 450, 50, 100), (175, 0, 50, 100), (175, 150, 50, 200), (375, 200, 50, 300),
             (375, 0, 50, 100), (575, 500, 50, 100), (575, 0, 50, 125), (575, 200, 50, 200),
             (775, 200, 50, 400)]
    expected = sorted((x, y, x + w, y + h) for x, y, w, h in table)
    got = rects(load("flappy"), (0, 2))  # screen = world x-z plane
    np.testing.assert_allclose(got, expected, atol=1e-9)


def test_box_obstacle():
    assert rects(load("box"), (0, 1)) == [(0.3, 0.3, 0.7, 0.7)]


def test_bugtrap_is_a_trap():
    """Walls >= 0.04 thick inside [0,1]^2; the start is enclosed except for one narrow slot
    facing away from the goal."""
    m = load("bugtrap")
    r = rects(m, (0, 1))
    assert len(r) >= 3
    for x1, y1, x2, y2 in r:
        assert 0 <= x1 < x2 <= 1 and 0 <= y1 < y2 <= 1
        assert min(x2 - x1, y2 - y1) >= 0.04 - 1e-12
    d = mujoco.MjData(m)
    d.qpos[:] = m.key("start").qpos
    mujoco.mj_forward(m, d)
    start = np.array([*m.key("start").qpos, 0.0])
    goal = np.array([0.9, 0.5])
    group = np.array([0, 0, 0, 1, 0, 0], dtype=np.uint8)
    gid = np.array([-1], dtype=np.int32)
    open_dirs = []
    for a in np.linspace(0, 2 * math.pi, 720, endpoint=False):
        direction = np.array([math.cos(a), math.sin(a), 0.0])
        dist = mujoco.mj_ray(m, d, start, direction, group, 1, -1, gid)
        if dist < 0:
            open_dirs.append(direction[:2])
    assert open_dirs, "the trap has no opening"
    toward_goal = (goal - start[:2]) / np.linalg.norm(goal - start[:2])
    assert all(o @ toward_goal < -0.9 for o in open_dirs)  # the opening faces away
    spread = max(math.acos(np.clip(a @ b, -1, 1)) for a in open_dirs for b in open_dirs)
    assert spread < math.radians(20)  # narrow
    # the goal ball lies outside every wall and inside the workspace
    assert n_contacts(m, goal) == 0 and 0.1 <= goal[0] <= 0.9


# --------------------------------------------------------------------------- cost callable

def _examples():
    """aomj/examples.py loaded from its file (this module tests the models without the package)."""
    spec = importlib.util.spec_from_file_location("aomj_examples", ROOT / "aomj" / "examples.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_flappy_lower_half_length():
    mod = _examples()
    x0 = np.array([[[0.0, 299.0, 1.0], [3.0, 303.0, -7.0], [10.0, 300.0, 0.0]]])
    x1 = np.array([[[3.0, 303.0, 9.0], [6.0, 299.0, 5.0], [13.0, 304.0, 0.0]]])
    c = mod.flappy_lower_half_length(x0, x1, np.zeros((1, 1)), 0.2)
    assert c.shape == (1, 3)
    np.testing.assert_allclose(c, [[5.0, 0.0, 0.0]])  # v_y does not count; y = 300 is upper


@pytest.mark.parametrize("rate", [None, math.sqrt(2.0)])
def test_pendulum_energy_heuristic_is_consistent(rate, monkeypatch):
    """h drops by at most one timestep over every MuJoCo step from a 301 x 301 grid of the
    state bounds under every torque, and h = 0 on the goal: so h never overestimates the time
    to go. The continuous-time rate sqrt(2) is NOT enough for the discrete scheme (the test
    proves it fails), which is why the heuristic uses 1.75."""
    mod = _examples()
    if rate is not None:
        monkeypatch.setattr(mod, "PENDULUM_SQRT_ENERGY_RATE", rate)
    assert sidecar("pendulum")["heuristic"]["function"] == "aomj.examples:pendulum_energy_heuristic"
    m = load("pendulum")
    th, om = (a.ravel() for a in np.meshgrid(np.linspace(-math.pi, math.pi, 301), np.linspace(-10, 10, 301)))
    base = start_state(m)
    x0s = np.repeat(base[None], len(th), axis=0)
    x0s[:, 1], x0s[:, 2] = th, om
    worst = 0.0
    for tau in (-2.0, 0.0, 2.0):
        _, qpos, qvel = roll(m, x0s, [[tau]] * len(th), 1)
        after = np.stack([qpos[:, 0, 0], qvel[:, 0, 0]], axis=1)
        ok = np.abs(after[:, 1]) <= 10.0  # steps leaving the bounds are infeasible anyway
        drop = mod.pendulum_energy_heuristic(np.stack([th, om], axis=1)) - mod.pendulum_energy_heuristic(after)
        worst = max(worst, float(drop[ok].max()) / m.opt.timestep)
    if rate is None:
        assert worst <= 1.0, worst  # measured 0.931
        goal = np.stack(np.meshgrid(np.linspace(math.pi - 0.1, math.pi + 0.1, 41), np.linspace(-0.5, 0.5, 41)),
                        axis=-1).reshape(-1, 2)
        assert (mod.pendulum_energy_heuristic(goal) == 0).all()
        assert 2.5 < mod.pendulum_energy_heuristic(np.zeros((1, 2)))[0] < 5.43
    else:
        assert worst > 1.0, worst  # measured 1.152: sqrt(2) alone would overestimate
