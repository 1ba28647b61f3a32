"""Features of public suites' models that `aomj init`, `aomj check` and the loader must read right,
each on a small synthetic MJCF: muscles (myosuite: activation states, tendons, peak forces that
MuJoCo computes), a hand welded to a mocap body (metaworld), a start outside a joint's range
(robosuite's arms at qpos0), and a mesh that is not where the model says."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

import aomj
from aomj import autoconfig, caveats, probe, scaffold
from aomj.cli import main
from aomj.errors import ProblemError

# A forearm on an elbow hinge, flexed by a muscle (peak force stated) and extended by one whose
# peak force MuJoCo computes from scale / acc0, each on its own tendon through a site path
MUSCLE_XML = """<mujoco model="muscle_elbow">
  <compiler angle="radian"/>
  <option timestep="0.002"/>
  <worldbody>
    <site name="s_up" pos="0 0 0.3"/>
    <site name="s_back" pos="-0.03 0 0.3"/>
    <body name="forearm">
      <joint name="elbow" type="hinge" axis="0 1 0" range="0 2.2" damping="0.5"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" mass="1" contype="0" conaffinity="0"/>
      <site name="s_front" pos="0.05 0 0.02"/>
      <site name="s_rear" pos="-0.02 0 -0.02"/>
      <site name="tip" pos="0.3 0 0"/>
    </body>
  </worldbody>
  <tendon>
    <spatial name="t_flex"><site site="s_up"/><site site="s_front"/></spatial>
    <spatial name="t_ext"><site site="s_back"/><site site="s_rear"/></spatial>
  </tendon>
  <actuator>
    <muscle name="flexor" tendon="t_flex" force="{force}" ctrlrange="0 1"/>
    <muscle name="extensor" tendon="t_ext" scale="300" ctrlrange="0 1"/>
  </actuator>
</mujoco>
"""

# The same forearm driven by a motor of the flexor's peak force times its moment arm at qpos0
MOTOR_XML = MUSCLE_XML.replace(
    '<muscle name="flexor" tendon="t_flex" force="{force}" ctrlrange="0 1"/>\n'
    '    <muscle name="extensor" tendon="t_ext" scale="300" ctrlrange="0 1"/>',
    '<motor name="tau" joint="elbow" ctrlrange="-{force} {force}"/>')

ELBOW_GOAL = """
[goal]
type = "state"
target = { elbow = 1.2, "elbow.vel" = 0.0 }
tolerance = { elbow = 0.1, "elbow.vel" = 1.0 }
"""

# An arm whose hand is welded to a mocap body, as metaworld moves its Sawyer's hand, and a
# second joint that qpos0 leaves outside its range
MOCAP_XML = """<mujoco model="mocap_arm">
  <compiler angle="radian"/>
  <worldbody>
    <body name="mocap" mocap="true" pos="0.5 0 0"/>
    <body name="upper">
      <joint name="shoulder" type="hinge" axis="0 1 0" range="-2 2"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" mass="1" contype="0" conaffinity="0"/>
      <body name="hand" pos="0.3 0 0">
        <joint name="wrist" type="hinge" axis="0 1 0" range="{lo} 1"/>
        <geom type="capsule" fromto="0 0 0 0.2 0 0" size="0.02" mass="0.5" contype="0" conaffinity="0"/>
      </body>
    </body>
    <body name="free_link" pos="0 1 0">
      <joint name="slider" type="slide" axis="1 0 0" range="-1 1"/>
      <geom type="box" size="0.05 0.05 0.05" mass="1" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <equality>
    <weld name="grab" body1="mocap" body2="hand" active="{active}"/>
  </equality>
  <actuator>
    <motor name="push" joint="slider" ctrlrange="-1 1"/>
    <motor name="lift" joint="shoulder" ctrlrange="-20 20"/>
    <motor name="turn" joint="wrist" ctrlrange="-5 5"/>
  </actuator>
</mujoco>
"""


def write(d: Path, name: str, text: str) -> Path:
    p = d / name
    p.write_text(text)
    return p


def spec_with_goal(tmp_path: Path, model: Path, goal: str) -> Path:
    """`aomj init` and then a user's goal in place of the placeholder."""
    text = scaffold.init_toml(model, tmp_path / "x.toml")
    head, rest = text.split("\n[goal]\n", 1)
    tail = rest.split("\n\n", 1)[1]
    out = tmp_path / (model.stem + ".toml")
    out.write_text(head + "\n" + goal + "\n" + tail)
    return out


# ---- muscles ----------------------------------------------------------------------------------
def test_a_muscle_force_bound_is_its_peak_force(tmp_path):
    m = mujoco.MjModel.from_xml_path(str(write(tmp_path, "m.xml", MUSCLE_XML.format(force=400))))
    F = autoconfig.actuator_force_bounds(m)
    # stated: force="400"; computed: scale / acc0, as MuJoCo's muscle gain does
    assert F[0] == pytest.approx(400.0)
    assert F[1] == pytest.approx(300.0 / m.actuator_acc0[1])
    d = mujoco.MjData(m)
    d.act[:] = 1.0
    mujoco.mj_forward(m, d)
    # within the force-length-velocity factors of what MuJoCo's muscle exerts at full activation
    assert np.all(np.abs(d.actuator_force) <= 1.3 * F) and np.all(np.abs(d.actuator_force) >= 0.1 * F)


def test_a_muscle_moves_its_joint_as_fast_as_a_motor_of_its_force(tmp_path):
    """The guessed acceleration of a muscle-driven joint is about that of a motor of the muscles' peak forces
    through their moment arms at qpos0 (the bound takes the largest over a few poses, where the arms differ)."""
    mus = mujoco.MjModel.from_xml_path(str(write(tmp_path, "m.xml", MUSCLE_XML.format(force=400))))
    a_mus = autoconfig.accelerations(mus)[0]
    d = mujoco.MjData(mus)
    mujoco.mj_forward(mus, d)
    arms = np.abs(d.actuator_moment)  # nv = 1: one moment per muscle
    torque = float(arms @ autoconfig.actuator_force_bounds(mus))
    mot = mujoco.MjModel.from_xml_path(str(write(tmp_path, "t.xml", MOTOR_XML.format(force=f"{torque:.6f}"))))
    assert a_mus[0] == pytest.approx(autoconfig.accelerations(mot)[0][0], rel=0.1)
    assert a_mus[0] > 100  # a length-range bound (gainprm[0], under 1 N) gave a fraction of 1 rad/s^2


def test_muscle_durations_span_the_activation_time(tmp_path):
    mus = mujoco.MjModel.from_xml_path(str(write(tmp_path, "m.xml", MUSCLE_XML.format(force=400))))
    assert autoconfig.activation_time(mus).tolist() == [0.04, 0.04]  # MuJoCo's default deactivation constant
    g = autoconfig.guess(mus)
    assert g.activation_time == 0.04
    assert g.duration[1] >= autoconfig.ACTIVATION_SPAN * 0.04 - 1e-12
    assert autoconfig.DURATION_SHARE * g.median_crossing < g.duration[1]  # the floor is what sets it here
    # a motor of the same strength has no activation, and its extensions are as short as its crossing says
    d = mujoco.MjData(mus)
    mujoco.mj_forward(mus, d)
    torque = float(np.abs(d.actuator_moment) @ autoconfig.actuator_force_bounds(mus))
    mot = mujoco.MjModel.from_xml_path(str(write(tmp_path, "t.xml", MOTOR_XML.format(force=f"{torque:.6f}"))))
    gm = autoconfig.guess(mot)
    assert gm.activation_time == 0.0 and gm.duration[1] < g.duration[1]


def test_init_names_muscles_and_its_spec_plans_and_replays(tmp_path):
    model = write(tmp_path, "muscle_elbow.xml", MUSCLE_XML.format(force=400))
    text = scaffold.init_toml(model, tmp_path / "x.toml")
    assert "flexor (muscle on tendon t_flex, ctrlrange [0, 1])" in text
    assert "activation time constant (0.04 s)" in text
    assert "#   5 sites: tip, 4 more on tendon paths" in text  # via points counted, not listed
    p = aomj.load_problem(spec_with_goal(tmp_path, model, ELBOW_GOAL))
    assert p.controls.max_steps * p.dt >= 0.08 - 1e-9
    res = aomj.plan(p, "ao-rrt", iterations=400, seed=0, nthread=1)
    assert res.solved
    rep = aomj.replay(p, res.trajectory)  # activations are part of the replayed state
    assert rep.reached_goal and rep.obstacle_contacts == 0 and abs(rep.cost - res.cost) < 1e-9
    assert np.ptp(rep.act, axis=0).max() > 0.1


# ---- mocap welds ------------------------------------------------------------------------------
def test_a_hand_welded_to_a_mocap_body_is_named_with_its_joints(tmp_path):
    m = mujoco.MjModel.from_xml_path(str(write(tmp_path, "a.xml", MOCAP_XML.format(lo=-1, active="true"))))
    holds = caveats.mocap_holds(m)
    assert [(h.equality, h.mocap, h.body, h.joints) for h in holds] == [("equality grab", "mocap", "hand",
                                                                         ("shoulder", "wrist"))]
    off = mujoco.MjModel.from_xml_path(str(write(tmp_path, "b.xml", MOCAP_XML.format(lo=-1, active="false"))))
    assert caveats.mocap_holds(off) == [] and caveats.mocap_advice([]) == ""


def test_init_and_check_say_what_a_mocap_weld_holds(tmp_path):
    model = write(tmp_path, "mocap_arm.xml", MOCAP_XML.format(lo=-1, active="true"))
    text = scaffold.init_toml(model, tmp_path / "x.toml")
    assert "NOTE: body hand is held by equality grab to mocap body mocap" in text
    goal = '[goal]\ntype = "position"\nentity = "body:hand"\ntarget = [0.3, 0, 0.3]\nradius = 0.05\n'
    r = probe.check(aomj.load_problem(spec_with_goal(tmp_path, model, goal)), samples=32)
    held = [a for a in r.advice if "mocap body mocap" in a]
    assert len(held) == 1 and "(shoulder, wrist)" in held[0] and "active" in held[0]
    free = write(tmp_path, "free_arm.xml", MOCAP_XML.format(lo=-1, active="false"))
    r = probe.check(aomj.load_problem(spec_with_goal(tmp_path, free, goal)), samples=32)
    assert not any("mocap" in a for a in r.advice)


# ---- a start outside a joint's range ----------------------------------------------------------
def test_init_and_check_name_a_start_outside_a_joint_range(tmp_path):
    model = write(tmp_path, "arm.xml", MOCAP_XML.format(lo=0.5, active="false"))
    m = mujoco.MjModel.from_xml_path(str(model))
    assert caveats.outside_ranges(m, m.qpos0) == [("wrist", 0.0, 0.5, 1.0)]
    text = scaffold.init_toml(model, tmp_path / "x.toml")
    assert "the start (no keyframe \"start\") puts wrist = 0 outside [0.5, 1]" in " ".join(
        ln.lstrip("# ") for ln in text.splitlines())
    assert "qpos0 at rest" not in text
    goal = '[goal]\ntype = "box"\nlower = { slider = 0.5 }\nupper = { slider = 0.7 }\n'
    spec = spec_with_goal(tmp_path, model, goal)
    r = probe.check(aomj.load_problem(spec), samples=32)
    assert sum("the start puts wrist = 0 outside [0.5, 1]" in a for a in r.advice) == 1
    # a [start] inside the range (or past it by soft-limit slack): nothing to say
    spec.write_text(spec.read_text() + "\n[start]\nqpos = { wrist = 0.495 }\n")
    r = probe.check(aomj.load_problem(spec), samples=32)
    assert not any("outside" in a for a in r.advice)
    # limits disabled: MuJoCo does not push it back
    nolim = write(tmp_path, "nolim.xml", MOCAP_XML.format(lo=0.5, active="false").replace(
        "<worldbody>", '<option><flag limit="disable"/></option>\n  <worldbody>', 1))
    m = mujoco.MjModel.from_xml_path(str(nolim))
    assert caveats.outside_ranges(m, m.qpos0) == []


# ---- random states faster than the start's rollouts ------------------------------------------
# A block in water on a rail: the drag (quadratic in speed) is stiff for the explicit integrator only
# at speeds far above what its motor reaches from rest
WATER_XML = """<mujoco model="water_rail">
  <option timestep="0.01" density="1000" gravity="0 0 0" integrator="Euler"/>
  <worldbody>
    <body name="block">
      <joint name="x" type="slide" axis="1 0 0" range="-1 1"/>
      <geom type="box" size="0.05 0.05 0.05" mass="1" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator><motor name="push" joint="x" ctrlrange="-1 1"/></actuator>
</mujoco>
"""


def test_check_says_when_only_random_states_diverge(tmp_path):
    model = write(tmp_path, "water_rail.xml", WATER_XML)
    goal = '[goal]\ntype = "box"\nlower = { x = 0.5 }\nupper = { x = 0.7 }\n'
    spec = spec_with_goal(tmp_path, model, goal)
    spec.write_text(spec.read_text().replace("[state.bounds]", '[state.bounds]\n"x.vel" = [-3000, 3000]', 1))
    r = probe.check(aomj.load_problem(spec), samples=64)
    assert r.start.share(r.start.diverged) < 0.01 and r.random.share(r.random.diverged) > 0.2
    said = [a for a in r.advice if "diverge" in a]
    assert len(said) == 1 and "under 1 % from the start" in said[0] and "velocity uniformly" in said[0]


# ---- files MuJoCo cannot open -----------------------------------------------------------------
def test_a_missing_mesh_names_the_path_mujoco_tried(tmp_path, capsys):
    (tmp_path / "robot").mkdir()
    model = write(tmp_path / "robot", "robot.xml", """<mujoco>
  <asset><mesh name="link" file="meshes/link.stl"/></asset>
  <worldbody><body><geom type="mesh" mesh="link"/></body></worldbody>
</mujoco>""")
    with pytest.raises(ProblemError) as e:
        scaffold.compile_model(model)
    tried = str((tmp_path / "robot" / "meshes" / "link.stl").resolve())
    assert "meshes/link.stl" in str(e.value) and tried in str(e.value)
    assert main(["init", str(model)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and tried in err[0]
