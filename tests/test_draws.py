"""``aomj check``'s probe tree: AO-RRT's nearest-node draws on a damped joint with a huge speed box."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

import aomj
from aomj import draws, probe
from aomj.cli import main

# One hinge about z (no gravity work), driven by a unit motor; its damping sets how fast it turns.
HINGE_XML = """<mujoco model="hinge">
  <option timestep="0.01" gravity="0 0 0"/>
  <worldbody>
    <body name="bar">
      <joint name="hinge" type="hinge" axis="0 0 1" range="-3 3" damping="{damping}"/>
      <geom type="capsule" fromto="0 0 0 0.5 0 0" size="0.03" mass="1"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="tau" joint="hinge" ctrlrange="-1 1"/>
  </actuator>
  <keyframe>
    <key name="start" qpos="0" qvel="0"/>
  </keyframe>
</mujoco>
"""

HINGE_TOML = """name = "hinge"
model = "hinge.xml"
[state]
coordinates = ["hinge", "hinge.vel"]
[state.bounds]
hinge = [-3.1, 3.1]
"hinge.vel" = [-{speed}, {speed}]
[metric]
weights = {{ hinge = 1.0, "hinge.vel" = 0.5 }}
[goal]
type = "box"
lower = {{ hinge = 2.9 }}
upper = {{ hinge = 3.0 }}
[controls]
duration = [0.1, 0.5]
[cost]
type = "time"
"""


def hinge(tmp_path: Path, damping: float, speed: float = 20.0) -> aomj.Problem:
    (tmp_path / "hinge.xml").write_text(HINGE_XML.format(damping=damping))
    (tmp_path / "hinge.toml").write_text(HINGE_TOML.format(speed=speed))
    return aomj.load_problem(tmp_path / "hinge.toml")


def test_damped_joint_with_a_huge_speed_box_concentrates_the_draws(tmp_path):
    # damping 50 under a unit torque: the joint turns at 0.02 rad/s at most, a thousandth of its box
    r = probe.check(hinge(tmp_path, 50.0), samples=32)
    d = r.draws
    assert d is not None and not d.solved and d.nodes == draws.ITERATIONS + 1
    lo, hi = d.reached["hinge.vel"]
    assert -0.03 < lo < 0 < hi < 0.03
    assert d.reach["hinge.vel"] < 0.01 and d.velocity_share > 0.9
    assert d.top_share > 0.7  # the nodes at the tree's two speed extremes take most targets
    assert d.concentrated() and d.unreached() == ["hinge.vel"]
    bound = d.suggested_bounds()["hinge.vel"]
    assert bound == float(f"{2 * max(-lo, hi):.2g}")
    (line,) = [a for a in r.advice if "draws concentrate" in a]
    assert "--planner ao-est" in line and "hinge.vel" in line and f'"hinge.vel" = [{-bound:g}, {bound:g}]' in line
    assert r.to_json()["draws"]["concentrated"] is True


def test_lightly_damped_joint_reaches_its_speed_box(tmp_path):
    # lightly damped, the same torque spins the bar across a fifth of its speed box in 500
    # iterations: the draws still go to the tree's edge (in one position and one speed, a few
    # nodes bound it), but not to a speed the tree cannot reach, so no advice
    r = probe.check(hinge(tmp_path, 0.05, speed=5.0), samples=32)
    d = r.draws
    assert d is not None and not d.solved
    assert d.reach["hinge.vel"] > 0.2 and d.unreached() == []
    assert not d.concentrated() and not any("draws concentrate" in a for a in r.advice)


def test_cartpole_spreads_the_draws():
    d = probe.check(aomj.load_problem("cartpole"), samples=16).draws
    assert d is not None and d.nodes > 400
    assert d.top_share < 0.3 and min(d.reach.values()) > 0.3 and not d.concentrated()


def test_nearest_is_the_exact_nearest_node_with_wrapped_angles(tmp_path):
    p = aomj.load_problem("pendulum")
    rng = np.random.default_rng(0)
    nodes, targets = p.space.sample(rng, 50), p.space.sample(rng, 300)
    best, diff = draws.nearest(p, targets, nodes)
    full = p.space.distance(targets[:, None], nodes[None])
    assert np.array_equal(best, np.argmin(full, axis=1))
    assert np.allclose(diff, p.space.difference(targets, nodes[best]))


def test_no_draws_and_cli(tmp_path, capsys):
    p = hinge(tmp_path, 50.0)
    assert probe.check(p, samples=16, draws=0).draws is None
    assert main(["check", str(tmp_path / "hinge.toml"), "--samples", "16", "--draws", "100", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["draws"]["iterations"] == 100 and out["draws"]["unreached"] == ["hinge.vel"]
    assert main(["check", str(tmp_path / "hinge.toml"), "--samples", "16", "--draws", "0", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["draws"] is None
