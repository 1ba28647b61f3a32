"""Defaults that work untuned: where a spec is silent, the loader takes the guesses of
aomj.autoconfig (sampling boxes of unbounded coordinates, metric weights, w_c, extension
durations); a stated value wins; the bundled paper problems keep their numbers."""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

import aomj
from aomj import autoconfig

# A puck on two slides (x in [-1, 1], y in [-0.5, 0.5]) with an unlimited heading, each driven by a motor
PUCK_XML = """<mujoco model="puck">
  <option timestep="0.01" gravity="0 0 0"/>
  <worldbody>
    <body name="puck">
      <joint name="x" type="slide" axis="1 0 0" range="-1 1" damping="0.2"/>
      <joint name="y" type="slide" axis="0 1 0" range="-0.5 0.5" damping="0.2"/>
      <joint name="th" type="hinge" axis="0 0 1" damping="0.05"/>
      <geom type="box" size="0.05 0.03 0.02" mass="1" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="fx" joint="x" ctrlrange="-2 2"/>
    <motor name="fy" joint="y" ctrlrange="-2 2"/>
    <motor name="tau" joint="th" ctrlrange="-0.05 0.05"/>
  </actuator>
</mujoco>
"""

SILENT = """model = "puck.xml"
[state]
coordinates = ["x", "y", "th", "x.vel", "y.vel", "th.vel"]
[goal]
type = "box"
lower = { x = 0.8 }
upper = { x = 1.0 }
[controls]
type = "box"
[cost]
type = "time"
"""


def load(tmp_path: Path, spec: str) -> aomj.Problem:
    (tmp_path / "puck.xml").write_text(PUCK_XML)
    p = tmp_path / "puck.toml"
    p.write_text(spec)
    return aomj.load_problem(p)


def steps(seconds: float, dt: float) -> int:
    return int(round(seconds / dt))


def test_a_silent_spec_gets_the_guesses(tmp_path):
    p = load(tmp_path, SILENT)
    sp, dt = p.space, p.dt
    w = dict(zip(sp.names, sp.weights))
    # positions: every box the same size, the two slides sharing the narrowest translation box
    # (y's, width 1) so that the metric is the same along x and y; the wrapped heading's box is 2 pi
    assert w["x"] == w["y"] == 1.0
    assert w["th"] == autoconfig.round_sig((1.0 / (2 * math.pi)) ** 2)
    # velocities: unbounded in the spec, so sampled in their guessed speed box, which is no
    # feasibility bound; each weighs as the position difference it makes over a mean extension
    g = autoconfig.guess(p.model)
    for n in ("x.vel", "y.vel", "th.vel"):
        i = sp.index(n)
        speed = g.coordinate(n).upper
        assert speed > 0 and (sp.lower[i], sp.upper[i]) == (-speed, speed)
        assert sp.columns[i] not in sp.check_columns
    T = 0.5 * (p.controls.min_steps + p.controls.max_steps) * dt
    for n in ("x", "y", "th"):
        assert w[n + ".vel"] == pytest.approx(w[n] * T * T, rel=0.03)
    # durations: the longest DURATION_SHARE of the median time a powered joint takes to cross
    # its box at its speed bound, the shortest a tenth of it, whole timesteps
    crossing = [(sp.upper[sp.index(n)] - sp.lower[sp.index(n)]) / sp.upper[sp.index(n + ".vel")] for n in ("x", "y", "th")]
    dmax = autoconfig.DURATION_SHARE * float(np.median(crossing))
    assert abs(p.controls.max_steps - dmax / dt) <= max(1.0, 0.01 * dmax / dt)
    assert p.controls.min_steps == max(1, steps(autoconfig.round_sig(0.1 * p.controls.max_steps * dt), dt))
    assert p.cost_weight == 1.0
    # and the problem says what it guessed
    assert set(p.guessed) == {"state.bounds", "metric.weights", "metric.cost_weight", "controls.duration"}
    assert set(p.guessed["state.bounds"]) == {"x.vel", "y.vel", "th.vel"}
    assert p.guessed["metric.weights"] == w
    assert p.guessed["controls.duration"] == pytest.approx([p.controls.min_steps * dt, p.controls.max_steps * dt])


def test_stated_values_win(tmp_path):
    spec = SILENT.replace("[goal]", """[state.bounds]
"x.vel" = [-3.0, 3.0]
"y.vel" = [-3.0, 3.0]
"th.vel" = [-20.0, 20.0]
[metric]
weights = { th = 0.5 }
cost_weight = 2.5
[goal]""")
    p = load(tmp_path, spec)
    sp = p.space
    w = dict(zip(sp.names, sp.weights))
    assert w["th"] == 0.5 and p.cost_weight == 2.5
    assert (sp.lower[sp.index("x.vel")], sp.upper[sp.index("x.vel")]) == (-3.0, 3.0)
    assert sp.columns[sp.index("x.vel")] in sp.check_columns  # a stated bound is a feasibility bound
    assert "state.bounds" not in p.guessed and "metric.cost_weight" not in p.guessed
    assert set(p.guessed["metric.weights"]) == {"x", "y", "x.vel", "y.vel", "th.vel"}
    # the stated speeds are the speed bounds the durations come from: crossing times 2/3, 1/3,
    # 2 pi/20; the goal speaks of x alone, so x's sets them
    assert p.guessed["controls.duration"][1] == pytest.approx(autoconfig.DURATION_SHARE * 2 / 3, abs=p.dt)
    every = load(tmp_path, spec.replace("lower = { x = 0.8 }\nupper = { x = 1.0 }",
                                        "lower = { x = 0.8, y = -0.1, th = -0.1 }\nupper = { x = 1.0, y = 0.1, th = 0.1 }"))
    dmax = autoconfig.DURATION_SHARE * float(np.median([2 / 3, 1 / 3, 2 * math.pi / 20]))
    assert every.guessed["controls.duration"][1] == pytest.approx(dmax, abs=p.dt)
    stated = load(tmp_path, spec.replace('[controls]\n', '[controls]\nduration = [0.1, 0.3]\n'))
    assert (stated.controls.min_steps, stated.controls.max_steps) == (10, 30)
    assert "controls.duration" not in stated.guessed


# The bundled paper problems keep every number they loaded with before the loader guessed:
# their weights (written out where the specs relied on today's default of 1), w_c 1, durations,
# and a hash of every sampling and feasibility bound.
PAPER = {  # weights, (min, max) steps, numbers_digest recorded before the loader guessed anything
    "kink": ([1.0, 1.0], (10, 30), "497171c3b4c7a710"),
    "box": ([1.0, 1.0], (10, 30), "497171c3b4c7a710"),
    "dubins": ([1.0, 1.0, 0.15915494309189535], (1, 25), "f842690866543b29"),
    "double_integrator": ([1.0, 1.0, 1.0, 1.0], (1, 10), "0434cf07d8783a31"),
    "pendulum": ([1.0, 1.0], (1, 50), "17ecd3d9424445ef"),
    "flappy": ([1.0, 1.0, 1.0], (1, 50), "52f2396beffb7155"),
    "flappy_low": ([1.0, 1.0, 1.0], (1, 50), "52f2396beffb7155"),
}


def numbers_digest(p: aomj.Problem) -> str:
    sp = p.space
    h = hashlib.sha256()
    for a in (sp.columns, sp.wrap, sp.lower, sp.upper, sp.weights, sp.check_columns, sp.check_lower, sp.check_upper):
        h.update(np.ascontiguousarray(a).tobytes())
    h.update(repr((p.cost_weight, p.controls.min_steps, p.controls.max_steps, p.controls.samples)).encode())
    return h.hexdigest()[:16]


@pytest.mark.parametrize("name", sorted(PAPER))
def test_paper_specs_keep_their_numbers(name):
    p = aomj.load_problem(name)
    weights, dur, digest = PAPER[name]
    assert p.space.weights.tolist() == weights
    assert p.cost_weight == 1.0
    assert (p.controls.min_steps, p.controls.max_steps) == dur
    assert "metric.weights" not in p.guessed and "controls.duration" not in p.guessed
    assert numbers_digest(p) == digest


def test_a_model_whose_speed_bound_overflows_still_gets_finite_guesses(tmp_path):
    """A gear of 1e30 across a box of 2e300 overflows sqrt(a W): that joint falls back to an
    unpowered one's bound, finite, without a floating-point warning."""
    xml = PUCK_XML.replace('<motor name="fx" joint="x" ctrlrange="-2 2"/>',
                           '<motor name="fx" joint="x" gear="1e30" ctrlrange="-2 2"/>')
    (tmp_path / "puck.xml").write_text(xml)
    with np.errstate(all="raise"):
        g = autoconfig.guess(mujoco.MjModel.from_xml_path(str(tmp_path / "puck.xml")), bounds={"x": (-1e300, 1e300)})
    assert all(math.isfinite(v) for c in g.coordinates for v in (c.lower, c.upper, c.weight))
    assert all(math.isfinite(v) and v > 0 for v in g.duration)


def _untuned_script():
    import importlib.util

    path = Path(__file__).resolve().parent.parent / "scripts" / "untuned.py"
    spec = importlib.util.spec_from_file_location("untuned", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("name", ["car", "kink"])
def test_untuned_script_deletes_only_the_tuned_entries(tmp_path, name):
    """scripts/untuned.py's copy lacks [metric], controls.duration and [planners.*], keeps every
    other entry, and loads with those values guessed."""
    untuned = _untuned_script()
    path = untuned.write_stripped(name, tmp_path)
    root = Path(__file__).resolve().parent.parent / "models"
    tuned, left = (aomj.problem.tomllib.loads(p.read_text()) for p in (root / f"{name}.toml", path))
    tuned.pop("metric", None)
    tuned.pop("planners", None)
    tuned["controls"].pop("duration")
    assert Path(left.pop("model")) == (root / tuned.pop("model")).resolve()
    assert left == tuned
    p = aomj.load_problem(path)
    assert {"metric.weights", "metric.cost_weight", "controls.duration"} <= set(p.guessed)
    assert p.planner_defaults == {}


# One slide (x in [-1, 1], 1 kg, undamped) driven either by a motor or by a velocity servo
SLIDE_XML = """<mujoco model="slide">
  <option timestep="0.01" gravity="0 0 0"/>
  <worldbody>
    <body name="block">
      <joint name="x" type="slide" axis="1 0 0" range="-1 1"/>
      <geom type="box" size="0.05 0.05 0.05" mass="1" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator>
    ACTUATOR
  </actuator>
</mujoco>
"""
SLIDE_TOML = """model = "slide.xml"
[state]
coordinates = ["x", "x.vel"]
[goal]
type = "box"
lower = { x = 0.8 }
upper = { x = 1.0 }
[controls]
type = "box"
[cost]
type = "time"
"""


@pytest.mark.parametrize("actuator", ['<motor joint="x" ctrlrange="-2 2"/>',
                                      '<velocity joint="x" kv="200" ctrlrange="-0.5 0.5"/>'])
def test_the_longest_extension_covers_the_same_share_of_the_box_whatever_drives_it(tmp_path, actuator):
    """A force-driven slide accelerates from rest, a velocity-servoed one moves at its command at
    once: held at full effort from rest for the longest guessed extension, each covers
    DURATION_SHARE^2 / 2 of its box (real rollouts through mujoco.mj_step)."""
    (tmp_path / "slide.xml").write_text(SLIDE_XML.replace("ACTUATOR", actuator))
    (tmp_path / "slide.toml").write_text(SLIDE_TOML)
    p = aomj.load_problem(tmp_path / "slide.toml")
    assert "controls.duration" in p.guessed
    m = p.model
    d = mujoco.MjData(m)
    d.ctrl[:] = m.actuator_ctrlrange[:, 1]
    for _ in range(p.controls.max_steps):
        mujoco.mj_step(m, d)
    share = d.qpos[0] / (2.0 * (1 + 2 * autoconfig.LIMIT_MARGIN))
    assert share == pytest.approx(autoconfig.DURATION_SHARE ** 2 / 2, rel=0.1)


WALKER_XML = """<mujoco model="walker">
  <compiler angle="radian"/>
  <option timestep="0.005" gravity="0 0 0"/>
  <worldbody>
    <body name="torso">
      <joint name="root" type="slide" axis="1 0 0"/>
      <geom type="box" size="0.2 0.05 0.05" mass="5" contype="0" conaffinity="0"/>
      <body name="leg" pos="0.2 0 0">
        <joint name="hip" type="hinge" axis="0 0 1" range="-1 1"/>
        <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" mass="0.2" contype="0" conaffinity="0"/>
      </body>
      <body name="arm" pos="-0.2 0 0">
        <joint name="shoulder" type="hinge" axis="0 0 1" range="-1 1"/>
        <geom type="capsule" fromto="0 0 0 -0.3 0 0" size="0.02" mass="0.6" contype="0" conaffinity="0"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor joint="hip" ctrlrange="-1 1"/>
    <motor joint="shoulder" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
"""
WALKER_TOML = """model = "walker.xml"
[state.bounds]
root = [-1.0, 1.0]
GOAL
[controls]
type = "box"
[cost]
type = "time"
"""


@pytest.mark.parametrize("goal, dofs", [
    ('[goal]\ntype = "position"\nentity = "body:torso"\ntarget = [0.5, 0, 0]\naxes = ["x"]\nradius = 0.05', ["root"]),
    ('[goal]\ntype = "position"\nentity = "body:leg"\ntarget = [0.5, 0, 0]\naxes = ["x"]\nradius = 0.05', ["root", "hip"]),
    ('[goal]\ntype = "box"\nlower = { hip = 0.5 }\nupper = { hip = 0.9 }', ["hip"]),
    ('[goal]\ntype = "any"\n[[goal.of]]\ntype = "site"\nsite = "nowhere"\nposition = [0, 0, 0]\nradius = 0.1', None),
])
def test_the_durations_come_from_what_the_goal_speaks_of(tmp_path, goal, dofs):
    """A torso carried by fast limbs: with the goal on the torso, the longest extension is
    DURATION_SHARE of the torso's own crossing time, not of the limbs'; on the leg's body, of
    the median over its chain (root, hip); on a joint, of that joint's; a goal naming nothing
    the loader knows (an unknown site: the goal reader's error) falls back to every powered
    degree of freedom."""
    (tmp_path / "walker.xml").write_text(WALKER_XML)
    (tmp_path / "walker.toml").write_text(WALKER_TOML.replace("GOAL", goal))
    m = mujoco.MjModel.from_xml_path(str(tmp_path / "walker.xml"))
    g = autoconfig.guess(m, bounds={"root": (-1.0, 1.0), "hip": (-1.0, 1.0), "shoulder": (-1.0, 1.0)})
    crossing = dict(zip(["root", "hip", "shoulder"], g.crossing_time))
    assert crossing["root"] > 3 * crossing["shoulder"] > 3 * crossing["hip"]  # the torso slow, the limbs fast
    if dofs is None:
        with pytest.raises(aomj.AomjError, match="nowhere"):
            aomj.load_problem(tmp_path / "walker.toml")
        from aomj.spec.goals import goal_dofs
        from aomj.spec.model import ModelNames
        assert goal_dofs({"type": "any", "of": [{"type": "site", "site": "nowhere"}]}, ModelNames(m)) is None
        return
    p = aomj.load_problem(tmp_path / "walker.toml")
    dmax = autoconfig.DURATION_SHARE * float(np.median([crossing[d] for d in dofs]))
    assert p.controls.max_steps * p.dt == pytest.approx(dmax, rel=0.06, abs=p.dt)


# An arm beside a door whose hinge is tilted a hair from vertical: gravity alone moves the door,
# and so slowly that crossing its box takes minutes; nothing drives it but the arm's contact
DOOR_XML = """<mujoco model="door">
  <compiler angle="radian"/>
  <option timestep="0.005"/>
  <worldbody>
    <body name="arm" pos="0 0 0.5">
      <joint name="shoulder" type="hinge" axis="0 0 1" range="-1.5 1.5" damping="0.1"/>
      <geom type="capsule" fromto="0 0 0 0.4 0 0" size="0.02" mass="0.5"/>
    </body>
    <body name="door" pos="0.6 0 0.5">
      <joint name="door_hinge" type="hinge" axis="0.0001 0 1" range="0 1.5" damping="1"/>
      <geom type="box" pos="0 0.2 0" size="0.02 0.2 0.3" mass="2"/>
    </body>
  </worldbody>
  <actuator>
    <motor joint="shoulder" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
"""


def test_a_goal_joint_that_only_gravity_moves_does_not_set_the_durations(tmp_path):
    """The goal is on the door's hinge, which no actuator drives and gravity barely moves: its
    free fall across its box (minutes) would make every extension minutes long, so the
    durations come from the arm that must push it, as without a goal."""
    (tmp_path / "door.xml").write_text(DOOR_XML)
    (tmp_path / "door.toml").write_text('model = "door.xml"\n[goal]\ntype = "box"\nlower = { door_hinge = 0.5 }\n'
                                        'upper = { door_hinge = 1.5 }\n[controls]\ntype = "box"\n[cost]\ntype = "time"\n')
    m = mujoco.MjModel.from_xml_path(str(tmp_path / "door.xml"))
    g = autoconfig.guess(m, bounds={"shoulder": (-1.5, 1.5), "door_hinge": (0.0, 1.5)})
    arm, door = g.crossing_time
    assert door > 100 * arm  # the door's gravity crossing: no extension's length
    p = aomj.load_problem(tmp_path / "door.toml")
    assert p.controls.max_steps * p.dt == pytest.approx(autoconfig.DURATION_SHARE * arm, rel=0.06, abs=p.dt)
