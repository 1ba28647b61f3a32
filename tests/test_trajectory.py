"""Trajectories: JSON round trip, atomic writes, clear errors for bad files and foreign problems,
and replay through plain mj_step agreeing with the planner's own numbers.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import mujoco
import numpy as np
import pytest

import aomj
from models_for_tests import SLIDER_XML
from aomj import Propagator, Trajectory, TrajectoryError, replay
from aomj.problem import STATE_SPEC

MODELS = Path(__file__).resolve().parent.parent / "models"


def chain(p: aomj.Problem, segments, start=None) -> Trajectory:
    """A trajectory made of Propagator extensions, each from the previous one's end."""
    s = (p.start_state if start is None else start)[None]
    c = np.zeros(1)
    controls, steps, states, costs = [], [], [], []
    with Propagator(p, nthread=1) as pr:
        for u, k in segments:
            ext = pr.propagate(s, c, np.atleast_2d(np.asarray(u, float)), np.array([k]))
            assert ext.feasible[0], (u, k)
            s, c = ext.state, ext.cost
            controls.append(u)
            steps.append(k)
            states.append(s[0])
            costs.append(c[0])
    phi = float(p.cost.phi(p.space.project(s))[0])
    return Trajectory(problem=p.name, spec=str(p.spec_path), digest=p.digest,
                      start_state=(p.start_state if start is None else start).copy(),
                      controls=np.array(controls, float).reshape(len(segments), p.model.nu),
                      steps=np.array(steps), states=np.array(states), costs=np.array(costs),
                      cost=float(costs[-1]) + phi, timestep=p.dt, meta={"planner": "hand"})


def kink_path(dt: float) -> list:
    """Around the kink obstacles: up above them (y > 0.7), across, down into the goal
    (segment lengths in units of 0.01, converted to whole timesteps of ``dt``)."""
    up, right, down = [0.0, 1.0], [1.0, 0.0], [0.0, -1.0]

    def k(n: int) -> int:
        return int(round(n * 0.01 / dt))
    return [(up, k(15))] * 4 + [(right, k(15))] * 5 + [(right, k(13))] + [(down, k(15))] * 3 + [(down, k(12))]


@pytest.fixture(scope="module")
def kink():
    return aomj.load_problem("kink")


@pytest.fixture(scope="module")
def kink_traj(kink):
    return chain(kink, kink_path(kink.dt))


# ---- files ---------------------------------------------------------------------------------
def test_round_trip(tmp_path, kink_traj):
    path = kink_traj.save(tmp_path / "sub" / "t.json")
    text = path.read_text()
    assert text.startswith("{\n ")  # indented, readable
    data = json.loads(text)
    assert data["problem"] == "kink" and len(data["segments"]) == len(kink_traj.steps)
    back = Trajectory.load(path)
    for f in ("start_state", "controls", "steps", "states", "costs"):
        np.testing.assert_array_equal(getattr(back, f), getattr(kink_traj, f), err_msg=f)
    assert back.cost == kink_traj.cost and back.digest == kink_traj.digest and back.meta == kink_traj.meta
    assert back.timestep == kink_traj.timestep
    assert back.duration == pytest.approx(kink_traj.steps.sum() * kink_traj.timestep)


def test_atomic_write_leaves_no_temp_files(tmp_path, kink_traj, monkeypatch):
    path = kink_traj.save(tmp_path / "t.json")
    kink_traj.save(path)  # overwrite
    assert sorted(os.listdir(tmp_path)) == ["t.json"]
    mask = os.umask(0o022)
    os.umask(mask)
    assert (path.stat().st_mode & 0o777) == (0o666 & ~mask)  # not mkstemp's 0600
    before = path.read_bytes()

    def fail(*a):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", fail)
    with pytest.raises(aomj.AomjError, match="t.json: cannot write: disk full"):
        kink_traj.save(path)
    monkeypatch.undo()
    assert sorted(os.listdir(tmp_path)) == ["t.json"] and path.read_bytes() == before


@pytest.mark.parametrize("damage", ["truncate", "garbage", "empty", "list", "format", "no_segments",
                                    "steps_fraction", "steps_zero", "nan", "ragged", "control_text"])
def test_damaged_files_raise_trajectory_error(tmp_path, kink_traj, damage):
    path = kink_traj.save(tmp_path / "t.json")
    text = path.read_text()
    data = json.loads(text)
    if damage == "truncate":
        path.write_text(text[: len(text) // 2])
    elif damage == "garbage":
        path.write_bytes(b"\x00\xff{{{")
    elif damage == "empty":
        path.write_text("")
    elif damage == "list":
        path.write_text("[1, 2]")
    else:
        if damage == "format":
            data["format"] = "something/else"
        elif damage == "no_segments":
            del data["segments"]
        elif damage == "steps_fraction":
            data["segments"][0]["steps"] = 2.5
        elif damage == "steps_zero":
            data["segments"][0]["steps"] = 0
        elif damage == "nan":
            data["segments"][1]["end_state"][1] = float("nan")
        elif damage == "ragged":
            data["segments"][1]["control"] = [1.0]
        elif damage == "control_text":
            data["segments"][1]["control"] = ["a", "b"]
        path.write_text(json.dumps(data))
    with pytest.raises(TrajectoryError) as ei:
        Trajectory.load(path)
    assert str(path) in str(ei.value)


def test_missing_file(tmp_path):
    with pytest.raises(TrajectoryError, match="nope.json"):
        Trajectory.load(tmp_path / "nope.json")


def test_other_problem_or_version(tmp_path, kink, kink_traj):
    box = aomj.load_problem("box")
    with pytest.raises(TrajectoryError, match="kink"):
        replay(box, kink_traj)
    # a copy of kink with its spec edited afterwards: same name, other digest
    shutil.copy(MODELS / "kink.xml", tmp_path / "kink.xml")
    spec = tmp_path / "kink.toml"
    spec.write_text((MODELS / "kink.toml").read_text())
    mine = aomj.load_problem(spec)
    t = chain(mine, kink_path(mine.dt)[:2])
    path = t.save(tmp_path / "t.json")
    assert Trajectory.load(path).resolve_problem(path).digest == mine.digest
    spec.write_text((MODELS / "kink.toml").read_text().replace("radius = 0.1", "radius = 0.12"))
    edited = aomj.load_problem(spec)
    with pytest.raises(TrajectoryError, match="another version"):
        replay(edited, t)
    with pytest.raises(TrajectoryError) as ei:
        Trajectory.load(path).resolve_problem(path)
    assert str(path) in str(ei.value)
    # the model counts too, but not its layout or comments
    spec.write_text((MODELS / "kink.toml").read_text() + "\n# a comment\n")
    (tmp_path / "kink.xml").write_text((MODELS / "kink.xml").read_text().replace('damping="2e8"', ' damping="2e8" '))
    assert isinstance(replay(aomj.load_problem(spec), t), aomj.Replay)  # accepted: the same version
    (tmp_path / "kink.xml").write_text((MODELS / "kink.xml").read_text().replace('damping="2e8"', 'damping="3e8"'))
    with pytest.raises(TrajectoryError, match="another version"):
        replay(aomj.load_problem(spec), t)


def test_included_model_files_count_for_the_version(tmp_path, kink):
    """An obstacle moved in an MJCF file the model includes makes saved trajectories stale."""
    xml = (MODELS / "kink.xml").read_text()
    walls = "\n".join(line for line in xml.splitlines() if 'class="obstacle"' in line and "<geom" in line)
    assert walls.count("<geom") == 4
    main = xml.replace(walls, '    <include file="walls.xml"/>')
    (tmp_path / "kink.xml").write_text(main)
    (tmp_path / "walls.xml").write_text(f"<mujoco>{walls}</mujoco>")  # inserted in place of the include
    (tmp_path / "kink.toml").write_text((MODELS / "kink.toml").read_text())
    mine = aomj.load_problem(tmp_path / "kink.toml")
    assert mine.digest == kink.digest  # the same compiled model as the bundled kink
    t = chain(mine, kink_path(mine.dt)[:2])
    (tmp_path / "walls.xml").write_text(f"<mujoco>{walls.replace('0.405 0.095', '0.41 0.095')}"
                                         "</mujoco>")
    moved = aomj.load_problem(tmp_path / "kink.toml")
    assert moved.digest != mine.digest
    with pytest.raises(TrajectoryError, match="another version"):
        replay(moved, t)


# ---- replay --------------------------------------------------------------------------------
def test_replay_of_planner_extensions_agrees(kink, kink_traj):
    r = replay(kink, kink_traj)
    assert r.obstacle_contacts == 0 and r.out_of_bounds == 0
    assert r.reached_goal
    assert r.final_error == 0.0
    assert abs(r.cost - kink_traj.cost) <= 1e-9
    assert r.cost == r.planner_cost == kink_traj.cost
    n = int(kink_traj.steps.sum())
    assert r.x.shape == (n + 1, 2) and r.ctrl.shape == (n + 1, 2) and r.times[-1] == pytest.approx(n * kink.dt)
    rep = r.report()
    assert json.loads(json.dumps(rep)) == rep
    assert replay("kink", kink_traj).report() == rep  # a bundled name works as for aomj.plan


@pytest.mark.parametrize("name", ["pendulum", "dubins", "double_integrator", "flappy_low"])
def test_replay_agrees_on_other_problems(name):
    p = aomj.load_problem(name)
    rng = np.random.default_rng(3)
    segs, s = [], p.start_state
    with Propagator(p, nthread=1) as pr:
        while len(segs) < 6:  # random feasible segments
            u = p.controls.sample(rng, 1)
            k = int(p.controls.sample_steps(rng, 1)[0])
            ext = pr.propagate(s[None], np.zeros(1), u, np.array([k]))
            if ext.feasible[0]:
                segs.append((u[0], k))
                s = ext.state[0]
    t = chain(p, segs)
    r = replay(p, t)
    assert r.final_error == 0.0 and r.obstacle_contacts == 0 and r.out_of_bounds == 0
    assert abs(r.cost - t.cost) <= 1e-9
    if name == "pendulum":  # time cost
        assert r.cost == pytest.approx(t.steps.sum() * p.dt, abs=1e-12)


def test_replay_counts_obstacle_contacts(kink):
    m = kink.model
    d = mujoco.MjData(m)
    mujoco.mj_setState(m, d, kink.start_state, STATE_SPEC)
    d.ctrl[:] = [1.0, 0.0]
    states = []
    seg = [int(round(n * 0.01 / kink.dt)) for n in (15, 15, 10)]  # 0.15, 0.15, 0.1 long
    for k in seg:  # into obs3 at x = 0.3 (0.24 from the start) and on
        d.qacc_warmstart[:] = 0.0  # as each planner extension (one rollout call) starts
        for _ in range(k):
            mujoco.mj_step(m, d)
        s = np.empty(kink.nstate)
        mujoco.mj_getState(m, d, s, STATE_SPEC)
        states.append(s)
    t = Trajectory(problem="kink", spec=str(kink.spec_path), digest=kink.digest, start_state=kink.start_state.copy(),
                   controls=np.tile([1.0, 0.0], (3, 1)), steps=np.array(seg), states=np.array(states),
                   costs=np.array([0.15, 0.3, 0.4]), cost=0.4, timestep=kink.dt)
    r = replay(kink, t)
    assert r.obstacle_contacts > 0 and r.final_error == 0.0 and not r.reached_goal


SLIDER_TOML = """name = "slider"
model = "slider.xml"
[state]
coordinates = ["x", "x.vel"]
[state.bounds]
x = [-5.0, 5.0]
"x.vel" = [-20.0, 20.0]
[goal]
type = "box"
lower = { x = 0.3, "x.vel" = -20.0 }
upper = { x = 5.0, "x.vel" = 20.0 }
[controls]
duration = [0.0, 0.5]
[cost]
type = "sum"
terms = [{ type = "time" }, { type = "control_effort", weight = 0.01 }, { type = "path_length", coordinates = ["x"] }]
"""


@pytest.mark.parametrize("solver", ["Newton", "PGS"])
def test_replay_with_ground_contacts_is_bit_exact(tmp_path, solver):
    """Contacts that are not obstacles (a box pushed along the ground): the replay restarts the
    solver's warmstart at each segment like mujoco.rollout does, so it reproduces the planner's
    states bit for bit (carrying qacc_warmstart over would differ at solver tolerance)."""
    (tmp_path / "slider.xml").write_text(SLIDER_XML.format(solver=solver))
    (tmp_path / "slider.toml").write_text(SLIDER_TOML)
    p = aomj.load_problem(tmp_path / "slider.toml")
    t = chain(p, [([15.0], 30), ([-5.0], 20), ([8.0], 25), ([0.0], 10)])
    r = replay(p, t)
    assert r.final_error == 0.0
    assert r.cost == t.cost
    assert r.obstacle_contacts == 0 and r.reached_goal


def test_the_code_of_a_callable_cost_counts_for_the_version(tmp_path, monkeypatch):
    """Editing the Python module that a spec's callable cost lives in makes saved trajectories
    stale; the same source is the same version."""
    import sys

    mod = tmp_path / "edited_costs.py"
    body = ("import numpy as np\n"
            "def length(x0, x1, u, dt):\n"
            "    return {k} * np.linalg.norm(x1 - x0, axis=-1) + 0.0 * u[:, None, 0]\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    shutil.copy(MODELS / "kink.xml", tmp_path / "kink.xml")
    spec = tmp_path / "kink.toml"
    text = (MODELS / "kink.toml").read_text()
    i, j = text.index("[cost]"), text.index("[heuristic]")
    spec.write_text(text[:i] + '[cost]\ntype = "callable"\nfunction = "edited_costs:length"\n\n' + text[j:])

    def load(k: str) -> aomj.Problem:
        mod.write_text(body.format(k=k))
        sys.modules.pop("edited_costs", None)
        return aomj.load_problem(spec)

    first = load("1.0")
    assert load("1.0").digest == first.digest
    assert load("2.0").digest != first.digest
    t = chain(first, kink_path(first.dt)[:2])
    with pytest.raises(TrajectoryError, match="another version"):
        replay(load("2.0"), t)
    assert replay(load("1.0"), t).cost == pytest.approx(t.cost)


def test_report_verified_checks_goal_contacts_and_cost():
    """A real replay's report verifies; a missed goal, one obstacle contact or a planner cost
    1e-5 off do not."""
    from aomj.trajectory import report_verified

    r = aomj.plan("kink", "ao-rrt", iterations=3000, seed=0, nthread=1)
    assert r.solved
    rep = aomj.replay("kink", r.trajectory).report()
    assert report_verified(rep)
    assert not report_verified({**rep, "reached_goal": False})
    assert not report_verified({**rep, "obstacle_contacts": 1})
    assert not report_verified({**rep, "planner_cost": rep["cost"] * (1 + 1e-5)})
    assert report_verified({**rep, "planner_cost": rep["cost"] * (1 + 1e-7)})
