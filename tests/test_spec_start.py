"""[start] by name: another keyframe, joints or coordinates set by name (the rest from the
keyframe, else qpos0 and zero velocity), whole vectors as before; clear errors for the rest."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import aomj
from aomj.errors import ProblemError, UnknownNameError

MODELS = Path(__file__).resolve().parent / "models"
CHASE = (MODELS / "chase.toml").read_text()

FREE_XML = """<mujoco><option gravity="0 0 0"/><worldbody>
  <body name="obj" pos="0 0 1"><freejoint name="obj"/><geom type="sphere" size="0.1" mass="1"
    contype="0" conaffinity="0"/>
    <body name="arm" pos="0.3 0 0"><joint name="b" type="ball"/><geom type="sphere" size="0.05" mass="1"
      contype="0" conaffinity="0"/></body></body>
  <body name="slider"><joint name="s" type="slide" axis="1 0 0" range="-1 1"/><geom type="sphere" size="0.05"
    mass="1" contype="0" conaffinity="0"/></body>
  </worldbody><actuator><motor name="m" joint="s" ctrlrange="-1 1"/></actuator></mujoco>"""
FREE_TOML = """model = "free.xml"
[state]
coordinates = ["s", "s.vel"]
[state.bounds]
"s.vel" = [-1.0, 1.0]
[goal]
type = "state"
target = { s = 0.5 }
tolerance = 0.1
[controls]
duration = [0.01, 0.1]
[cost]
type = "time"
"""


def chase(tmp_path: Path, start: str) -> Path:
    (tmp_path / "chase.xml").write_text((MODELS / "chase.xml").read_text())
    path = tmp_path / "p.toml"
    path.write_text(CHASE.replace("[state]", start + "\n[state]"))
    return path


def free(tmp_path: Path, start: str) -> Path:
    (tmp_path / "free.xml").write_text(FREE_XML)
    path = tmp_path / "p.toml"
    path.write_text(FREE_TOML + start)
    return path


def qpos_qvel(p: aomj.Problem) -> tuple[np.ndarray, np.ndarray]:
    nq = p.model.nq
    return p.start_state[1:1 + nq], p.start_state[1 + nq:1 + nq + p.model.nv]


def test_keyframe_by_name_and_values_by_name(tmp_path):
    q, v = qpos_qvel(aomj.load_problem(chase(tmp_path, "")))  # the "start" keyframe
    np.testing.assert_array_equal(q, [0, 0, 0, 0])
    np.testing.assert_array_equal(v, [0, 0, 0, 0.2])
    q, v = qpos_qvel(aomj.load_problem(chase(tmp_path, '[start]\nkeyframe = "parked"\n')))
    np.testing.assert_array_equal(q, [0.2, 0.1, 0, 0.5])
    np.testing.assert_array_equal(v, [0, 0, 0, 0])
    q, v = qpos_qvel(aomj.load_problem(chase(tmp_path, '[start]\nqpos = { x = 0.3, cup_x = 0.1 }\n'
                                                       'qvel = { "y.vel" = -0.5 }\n')))
    np.testing.assert_array_equal(q, [0.3, 0, 0, 0.1])  # the rest from the "start" keyframe
    np.testing.assert_array_equal(v, [0, -0.5, 0, 0.2])
    q, v = qpos_qvel(aomj.load_problem(chase(tmp_path, '[start]\nkeyframe = "parked"\nqvel = { cup_x = 0.4 }\n')))
    np.testing.assert_array_equal(q, [0.2, 0.1, 0, 0.5])
    np.testing.assert_array_equal(v, [0, 0, 0, 0.4])
    q, v = qpos_qvel(aomj.load_problem(chase(tmp_path, '[start]\nqpos = [0.1, 0.2, 0.3, 0.4]\n')))
    np.testing.assert_array_equal(q, [0.1, 0.2, 0.3, 0.4])  # whole vectors, as before


def test_ball_and_free_joints_by_name(tmp_path):
    p = aomj.load_problem(free(tmp_path, '[start]\nqpos = { obj = [0.1, 0.2, 0.5, 0, 0, 0, 2], b = [1, 1, 0, 0],'
                                         ' s = -0.5 }\nqvel = { obj = [1, 2, 3, 4, 5, 6], "b" = [0, 0, 1] }\n'))
    q, v = qpos_qvel(p)
    np.testing.assert_allclose(q, [0.1, 0.2, 0.5, 0, 0, 0, 1, 0.5**0.5, 0.5**0.5, 0, 0, -0.5])  # unit quaternions
    np.testing.assert_array_equal(v, [1, 2, 3, 4, 5, 6, 0, 0, 1, 0])
    q, _ = qpos_qvel(aomj.load_problem(free(tmp_path, '[start]\nqpos = { "obj.z" = 2.0 }\n')))
    np.testing.assert_array_equal(q, [0, 0, 2.0, 1, 0, 0, 0, 1, 0, 0, 0, 0])  # qpos0 otherwise


@pytest.mark.parametrize("start, kind, words", [
    ('keyframe = "home"', UnknownNameError, ["keyframe 'home'", "parked", "start", "start.keyframe"]),
    ('qpos = { elbow = 0.3 }', UnknownNameError, ["'elbow'", "cup_x", "start.qpos", "joint or qpos coordinate"]),
    ('qvel = { "x.vl" = 0.3 }', UnknownNameError, ["'x.vl'", "x.vel", "start.qvel"]),
    ('qpos = { x = "a" }', ProblemError, ["start.qpos.x", "expected a number"]),
    ('qpos = [0.1, 0.2]', ProblemError, ["start.qpos", "expected 4"]),
    ('qpos = 3', ProblemError, ["start.qpos", "expected a table"]),
    ('pos = { x = 1.0 }', UnknownNameError, ["'pos'", "qpos"]),
    ('qpos = { x = 5.0 }', ProblemError, ["out of bounds", "x=5"]),
])
def test_start_errors(tmp_path, start, kind, words):
    with pytest.raises(ProblemError) as ei:
        aomj.load_problem(chase(tmp_path, "[start]\n" + start + "\n"))
    e = ei.value
    assert isinstance(e, kind), f"{type(e).__name__}: {e}"
    for w in words:
        assert w in str(e), str(e)


@pytest.mark.parametrize("start, words", [
    ('qpos = { obj = [0, 0, 1] }', ["start.qpos.obj", "expected 7"]),
    ('qpos = { obj = 1.0 }', ["start.qpos.obj", "list of 7 numbers"]),
    ('qpos = { b = [0, 0, 0, 0] }', ["start.qpos.b", "zero"]),
    ('qvel = { b = [0, 0, 0, 0] }', ["start.qvel.b", "expected 3"]),
])
def test_free_and_ball_joint_errors(tmp_path, start, words):
    with pytest.raises(ProblemError) as ei:
        aomj.load_problem(free(tmp_path, "[start]\n" + start + "\n"))
    for w in words:
        assert w in str(ei.value), str(ei.value)


def test_plan_from_a_start_by_name_replays(tmp_path):
    p = aomj.load_problem(chase(tmp_path, '[start]\nkeyframe = "parked"\nqpos = { y = 0.6 }\nqvel = { cup_x = -0.1 }\n'))
    r = aomj.plan(p, "ao-est", iterations=600, seed=0, nthread=1)
    assert r.solved
    np.testing.assert_array_equal(r.trajectory.start_state, p.start_state)
    rep = aomj.replay(p, r.trajectory)
    assert rep.reached_goal and rep.obstacle_contacts == 0 and abs(rep.cost - r.cost) < 1e-9
    np.testing.assert_array_equal(rep.qpos[0], [0.2, 0.6, 0, 0.5])
