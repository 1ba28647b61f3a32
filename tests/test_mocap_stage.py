"""``[model_edits] mocap_stages``: a mocap body made a velocity-servoed x-y-z stage (what a suite's
Python does to metaworld's hand), on a small synthetic MJCF: a ball on three unpowered slides
welded to a mocap body, a pillar in the way."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

import aomj
from aomj import caveats, probe, scaffold
from aomj.cli import main
from aomj.errors import ProblemError, UnknownNameError
from aomj.problem import STATE_SPEC
from aomj.spec import edits

# The weld's reference pose (qpos0: the ball 0.1 m below the mocap body) is not the start's, which
# puts the ball elsewhere; the mocap body's frame is turned (the stage moves along the world's axes);
# a weak motor on the ball stands for a gripper (aomj init needs an actuator)
XML = """<mujoco model="mocap_ball">
  <option timestep="0.005"/>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1" pos="0 0 -0.2" contype="0" conaffinity="0"/>
    <body name="handle" mocap="true" pos="0 0 0.1" euler="0 0 90">
      <geom type="sphere" size="0.01" contype="0" conaffinity="0" group="2"/>
    </body>
    <body name="ball">
      <joint name="bx" type="slide" axis="1 0 0" damping="1"/>
      <joint name="by" type="slide" axis="0 1 0" damping="1"/>
      <joint name="bz" type="slide" axis="0 0 1" damping="1"/>
      <geom name="ball" type="sphere" size="0.03" mass="2"/>
    </body>
    <geom name="pillar" type="box" pos="0.15 0 0" size="0.03 0.06 0.3" group="3"/>
    <body name="other_mocap" mocap="true" pos="1 1 1"/>
  </worldbody>
  <equality>
    <weld name="grab" body1="handle" body2="ball"/>
  </equality>
  <actuator>
    <motor name="nudge" joint="bz" ctrlrange="-0.1 0.1"/>
  </actuator>
</mujoco>
"""

SPEC = """name = "mocap_ball"
model = "mocap_ball.xml"

[model_edits]
mocap_stages = [{ body = "handle", speed = 0.5 }]

[start]
qpos = { bx = -0.05, by = 0.02 }

[state.bounds]
bx = [-0.3, 0.6]
by = [-0.4, 0.4]
bz = [-0.15, 0.3]

[goal]
type = "position"
entity = "body:ball"
target = [0.3, 0.0, 0.0]
radius = 0.04

[obstacles]
names = ["pillar"]

[controls]
duration = [0.02, 0.2]

[cost]
type = "time"
"""


def write(tmp_path: Path, spec: str = SPEC) -> Path:
    (tmp_path / "mocap_ball.xml").write_text(XML)
    p = tmp_path / "mocap_ball.toml"
    p.write_text(spec)
    return p


def eq_residual(m: mujoco.MjModel, state: np.ndarray) -> float:
    """The largest violation of the model's equality constraints in ``state``."""
    d = mujoco.MjData(m)
    mujoco.mj_setState(m, d, state, STATE_SPEC)
    mujoco.mj_forward(m, d)
    rows = d.efc_type == int(mujoco.mjtConstraint.mjCNSTR_EQUALITY)
    return float(np.abs(d.efc_pos[rows]).max())


def test_a_stage_replaces_the_mocap_body_and_its_servos_are_controls(tmp_path):
    p = aomj.load_problem(write(tmp_path))
    m = p.model
    names = [m.joint(j).name for j in range(m.njnt)]
    assert names == ["handle_x", "handle_y", "handle_z", "bx", "by", "bz"]  # the stage comes where the body was
    assert [m.actuator(a).name for a in range(m.nu)] == ["nudge", "handle_vx", "handle_vy", "handle_vz"]
    assert m.nmocap == 1  # other_mocap is not staged
    b = m.body("handle").id
    assert m.body_gravcomp[b] == 1.0
    assert m.body_mass[b] == pytest.approx(2.0)  # what the ball it holds weighs
    assert np.allclose(p.controls.lower[1:], -0.5) and np.allclose(p.controls.upper[1:], 0.5)
    gain = 2.0 / (edits.SERVO_STEPS * m.opt.timestep)
    assert np.allclose(m.actuator_gainprm[1:, 0], gain) and np.allclose(m.actuator_biasprm[1:, 2], -gain)
    # the weld holds the ball where the start puts it: the start is at rest
    assert eq_residual(m, p.start_state) < 1e-9
    raw = mujoco.MjModel.from_xml_path(str(tmp_path / "mocap_ball.xml"))
    assert caveats.mocap_holds(raw) and not caveats.mocap_holds(m)


def test_the_welded_body_follows_the_commanded_velocity(tmp_path):
    p = aomj.load_problem(write(tmp_path))
    m = p.model
    d = mujoco.MjData(m)
    mujoco.mj_setState(m, d, p.start_state, STATE_SPEC)
    mujoco.mj_forward(m, d)
    x0 = d.xpos[m.body("ball").id].copy()
    d.ctrl[:] = [0.0, -0.5, -0.25, 0.0]  # away from the pillar
    for _ in range(int(0.4 / m.opt.timestep)):
        mujoco.mj_step(m, d)
    moved = d.xpos[m.body("ball").id] - x0
    # the servo settles in a few timesteps, the weld a little later: most of 0.4 s at the commanded speed
    assert moved[0] == pytest.approx(-0.2, abs=0.03) and moved[1] == pytest.approx(-0.1, abs=0.02)
    # the stage is gravity-compensated; the ball's weight sinks it at weight / gain
    sink = 2.0 * 9.81 / m.actuator_gainprm[1, 0]
    assert moved[2] == pytest.approx(-0.4 * sink, abs=0.01)


WELD = '<weld name="grab" body1="handle" body2="ball"/>'


@pytest.mark.parametrize("old, new", [
    # the ball also turns, and the start turns it: the weld's orientation is re-anchored too
    ('<joint name="bz" type="slide" axis="0 0 1" damping="1"/>',
     '<joint name="bz" type="slide" axis="0 0 1" damping="1"/><joint name="spin" axis="0 0 1" damping="1"/>'),
    (WELD, '<connect name="grab" body1="handle" body2="ball" anchor="0 0 0"/>'),
    # the ball holds the mocap body, at a stated pose the start does not satisfy
    (WELD, '<weld name="grab" body1="ball" body2="handle" relpose="0 0 0.3 1 0 0 0"/>'),
])
def test_every_weld_or_connect_holds_at_the_start(tmp_path, old, new):
    spec = write(tmp_path, SPEC.replace("by = 0.02 }", "by = 0.02, spin = 0.5 }") if "spin" in new else SPEC)
    (tmp_path / "mocap_ball.xml").write_text(XML.replace(old, new))
    p = aomj.load_problem(spec)
    assert eq_residual(p.model, p.start_state) < 1e-9


def test_a_plan_moves_the_welded_body_round_the_pillar_and_replays(tmp_path):
    spec = write(tmp_path)
    p = aomj.load_problem(spec)
    res = aomj.plan(p, "ao-rrt", iterations=600, seed=0, nthread=1)
    assert res.solved
    rep = aomj.replay(p, res.trajectory)
    assert rep.reached_goal and rep.obstacle_contacts == 0 and abs(rep.cost - res.cost) < 1e-9
    # the file pins the edited model: `aomj replay` loads it again from the spec
    out = tmp_path / "t.json"
    res.trajectory.save(out)
    assert main(["replay", str(out), "--json"]) == 0
    csv = tmp_path / "t.csv"
    assert main(["export", str(out), "--out", str(csv)]) == 0
    head = csv.read_text().splitlines()[0].split(",")
    assert "handle_x" in head and "handle_vx.ctrl" in head
    # a stage of another speed is another model
    spec.write_text(SPEC.replace("speed = 0.5", "speed = 0.6"))
    assert aomj.load_problem(spec).digest != p.digest
    assert main(["replay", str(out), "--json"]) != 0


@pytest.mark.parametrize("edit, field, words", [
    ('mocap_stages = [{ body = "nope", speed = 0.5 }]', "model_edits.mocap_stages[0].body",
     "unknown mocap body 'nope'; valid: handle, other_mocap"),
    ('mocap_stages = [{ body = "ball", speed = 0.5 }]', "model_edits.mocap_stages[0].body",
     "body 'ball' is not a mocap body (mocap=\"true\"); the model's mocap bodies: handle, other_mocap"),
    ('mocap_stages = [{ body = "handle", speed = -1 }]', "model_edits.mocap_stages[0].speed", "must be > 0"),
    ('mocap_stages = [{ body = "handle", speed = "fast" }]', "model_edits.mocap_stages[0].speed", "number"),
    ('mocap_stages = [{ body = "handle" }]', "model_edits.mocap_stages[0].speed", "missing"),
    ('mocap_stages = [{ body = "handle", speed = 0.5, spin = true }]', "model_edits.mocap_stages[0]", "spin"),
    ('mocap_stages = [{ body = "handle", speed = 0.5 }, { body = "handle", speed = 1 }]',
     "model_edits.mocap_stages[1].body", "twice"),
    ('stages = []', "model_edits", "stages"),
])
def test_bad_stages_name_the_file_the_field_and_the_choices(tmp_path, edit, field, words):
    spec = write(tmp_path, SPEC.replace('mocap_stages = [{ body = "handle", speed = 0.5 }]', edit))
    with pytest.raises(ProblemError) as e:
        aomj.load_problem(spec)
    msg = str(e.value)
    assert str(spec) in msg and f"[{field}]" in msg and words in msg


def test_a_stage_name_taken_by_a_joint_is_an_error(tmp_path):
    spec = write(tmp_path)
    (tmp_path / "mocap_ball.xml").write_text(XML.replace('name="by"', 'name="handle_y"').replace(
        "by = [-0.4, 0.4]", ""))
    spec.write_text(SPEC.replace("by = 0.02", '"handle_y" = 0.02').replace("by = [-0.4, 0.4]", ""))
    with pytest.raises(ProblemError, match=r"already has a joint 'handle_y'"):
        aomj.load_problem(spec)


def test_an_unknown_stage_body_lists_the_mocap_bodies_only(tmp_path):
    spec = write(tmp_path, SPEC.replace('body = "handle"', 'body = "floor"'))
    with pytest.raises(UnknownNameError) as e:
        aomj.load_problem(spec)
    assert e.value.valid == ["handle", "other_mocap"]


def test_init_and_check_point_at_the_option(tmp_path):
    spec = write(tmp_path)
    text = scaffold.init_toml(tmp_path / "mocap_ball.xml", tmp_path / "x.toml")
    flat = " ".join(ln.lstrip("# ") for ln in text.splitlines())
    assert '[model_edits] mocap_stages = [{ body = "handle", speed = 1.0 }]' in flat
    plain = tmp_path / "plain.toml"
    plain.write_text(SPEC.replace('[model_edits]\nmocap_stages = [{ body = "handle", speed = 0.5 }]\n', ""))
    held = [a for a in probe.check(aomj.load_problem(plain), samples=16).advice if "mocap body handle" in a]
    assert len(held) == 1 and '[model_edits] mocap_stages = [{ body = "handle", speed = 1.0 }]' in held[0]
    assert not any("mocap" in a for a in probe.check(aomj.load_problem(spec), samples=16).advice)
