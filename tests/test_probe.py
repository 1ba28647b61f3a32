"""``aomj check``: the breakdown of random extensions on models built to fail one way."""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np
import pytest

import aomj
from aomj import probe
from aomj.cli import main
from models_for_tests import BLOWUP_TOML, BLOWUP_XML

# A planar two-link arm (hinges about z, so gravity does no work) and two walls: "wall" stands
# where only the second link's far end passes (0.8 m from the shoulder), "far_wall" out of reach.
ARM_XML = """<mujoco model="twolink">
  <compiler angle="radian"/>
  <option timestep="0.01" integrator="implicitfast"/>
  <default>
    <joint type="hinge" axis="0 0 1" damping="0.2"/>
    <geom contype="1" conaffinity="0"/>
  </default>
  <worldbody>
    <geom name="wall" type="box" pos="0 0.85 0" size="0.5 0.02 0.1" group="3" contype="0" conaffinity="1"/>
    <geom name="far_wall" type="box" pos="0 -3 0" size="0.3 0.02 0.1" group="3" contype="0" conaffinity="1"/>
    <body name="link1">
      <joint name="shoulder" range="-3 3"/>
      <geom name="link1" type="capsule" fromto="0 0 0 0.45 0 0" size="0.02" mass="1"/>
      <body name="link2" pos="0.45 0 0">
        <joint name="elbow" range="-2.8 2.8"/>
        <geom name="link2" type="capsule" fromto="0 0 0 0.45 0 0" size="0.02" mass="0.5"/>
        <site name="tip" pos="0.45 0 0"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="tau_shoulder" joint="shoulder" ctrlrange="-3 3"/>
    <motor name="tau_elbow" joint="elbow" ctrlrange="-1.5 1.5"/>
  </actuator>
  <keyframe>
    <key name="start" qpos="0.9 0.2" qvel="0 0"/>
  </keyframe>
</mujoco>
"""

ARM_TOML = """name = "twolink"
model = "twolink.xml"
[state]
coordinates = ["shoulder", "elbow", "shoulder.vel", "elbow.vel"]
[state.bounds]
shoulder = [-3.1, 3.1]
elbow = [-2.9, 2.9]
"shoulder.vel" = [-30.0, 30.0]
"elbow.vel" = [{elbow_vel}]
{goal}
{obstacles}
[controls]
duration = [0.05, 0.5]
[cost]
type = "time"
"""


SITE_GOAL = """[goal]
type = "site"
site = "tip"
position = [-0.6, 0.0, 0.0]
radius = 0.05"""


def arm(tmp_path: Path, elbow_vel: str = "-30.0, 30.0", obstacles: str = "", goal: str = SITE_GOAL) -> aomj.Problem:
    (tmp_path / "twolink.xml").write_text(ARM_XML)
    spec = tmp_path / "twolink.toml"
    spec.write_text(ARM_TOML.format(elbow_vel=elbow_vel, obstacles=obstacles, goal=goal))
    return aomj.load_problem(spec)


def test_a_tight_bound_is_named_with_its_field(tmp_path):
    r = probe.check(arm(tmp_path, elbow_vel="-0.3, 0.3"), samples=200, draws=0)
    s = r.start
    assert s.share(s.out_of_bounds) > 0.3
    assert max(s.coordinates, key=lambda k: s.coordinates[k]) == "elbow.vel"
    # every out-of-bounds extension is put down to a coordinate, and each coordinate only to those
    assert max(s.coordinates.values()) <= s.out_of_bounds <= sum(s.coordinates.values())
    lo, hi = s.excursion["elbow.vel"]
    assert lo < -0.3 or hi > 0.3
    tip = [a for a in r.advice if a.startswith("elbow.vel leaves its bound")]
    assert len(tip) == 1 and 'state.bounds."elbow.vel"' in tip[0], r.advice
    assert "elbow.vel" in r.text()


def test_a_loose_bound_is_not_named(tmp_path):
    r = probe.check(arm(tmp_path), samples=200, draws=0)
    assert r.start.out_of_bounds == 0 and r.start.coordinates == {}
    assert not any("leaves its bound" in a for a in r.advice)


def test_the_pair_that_collides_is_named(tmp_path):
    p = arm(tmp_path, obstacles='[obstacles]\nnames = ["wall", "far_wall"]')
    r = probe.check(p, samples=200, draws=0)
    s = r.start
    assert s.share(s.collided) > 0.05
    # only the second link reaches the wall; nothing reaches the far wall
    assert set(s.pairs) == {"link2 - wall"}
    assert s.pairs["link2 - wall"] == s.collided
    assert any(a.startswith("geom link2 touches obstacle wall") and "[obstacles]" in a for a in r.advice), r.advice
    assert "link2 - wall" in r.text()


@pytest.mark.parametrize("half, named", [(0.01, True), (10.0, False)])
def test_a_goal_thinner_than_one_timestep_is_named(tmp_path, half, named):
    goal = (f'[goal]\ntype = "box"\nlower = {{ shoulder = 2.0, "shoulder.vel" = {-half} }}\n'
            f'upper = {{ shoulder = 2.5, "shoulder.vel" = {half} }}')
    r = probe.check(arm(tmp_path, goal=goal), samples=100, draws=0)
    tips = [a for a in r.advice if a.startswith("one timestep moves")]
    if named:
        assert len(tips) == 1 and tips[0].startswith("one timestep moves shoulder.vel"), r.advice
        assert max(r.start.step_worst, key=lambda k: r.start.step_worst[k]) == "shoulder.vel"
    else:
        assert tips == []


def test_an_any_goal_is_measured_by_its_smallest_part(tmp_path):
    """Of a union of a wide and a thin goal, the probe compares motion with the thin part."""
    box = ('type = "box"\nlower = {{ shoulder = 2.0, "shoulder.vel" = {lo} }}\n'
           'upper = {{ shoulder = 2.5, "shoulder.vel" = {hi} }}')
    goal = ('[goal]\ntype = "any"\n[[goal.of]]\n' + box.format(lo=-10.0, hi=10.0)
            + '\n[[goal.of]]\n' + box.format(lo=-0.01, hi=0.01))
    r = probe.check(arm(tmp_path, goal=goal), samples=100, draws=0)
    assert r.goal_size == pytest.approx(0.01 * float(np.sqrt(r_weights(tmp_path, goal)[2])))
    assert "part any[1]" in r.goal_size_what
    tips = [a for a in r.advice if a.startswith("one timestep moves")]
    assert len(tips) == 1 and tips[0].startswith("one timestep moves shoulder.vel"), r.advice


def r_weights(tmp_path: Path, goal: str) -> np.ndarray:
    return arm(tmp_path, goal=goal).space.weights


def test_divergence_share(tmp_path, capfd):
    (tmp_path / "blowup.xml").write_text(BLOWUP_XML)
    (tmp_path / "blowup.toml").write_text(BLOWUP_TOML)
    r = probe.check(aomj.load_problem(tmp_path / "blowup.toml"), samples=200, draws=0)
    # MuJoCo's instability warnings are the diverged share, not lines on stderr
    assert "unstable" not in capfd.readouterr().err
    # half the control set pushes along y with gear 1e30: every such extension diverges
    assert 0.35 < r.start.share(r.start.diverged) < 0.65
    assert any("diverge" in a and "timestep" in a for a in r.advice)


def test_same_seed_same_report(tmp_path):
    p = arm(tmp_path, elbow_vel="-0.3, 0.3")
    a, b = probe.check(p, samples=64, seed=3), probe.check(p, samples=64, seed=3)
    assert a.to_json() == b.to_json()
    assert probe.check(p, samples=64, seed=4).to_json() != a.to_json()
    rng = np.random.default_rng(3)
    assert probe.check(p, samples=64, rng=rng).to_json() == a.to_json()


def test_random_states_stay_in_bounds_and_off_obstacles(tmp_path):
    p = arm(tmp_path, obstacles='[obstacles]\nnames = ["wall"]')
    states, dropped = probe.random_states(p, np.random.default_rng(0), 300)
    assert len(states) + dropped == 300 and dropped > 0  # the wall crosses the box
    assert p.space.in_bounds(states).all()


def test_cli_check_json_is_one_object(tmp_path, capsys):
    arm(tmp_path, elbow_vel="-0.3, 0.3")
    assert main(["check", str(tmp_path / "twolink.toml"), "--json", "--samples", "50"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1
    rep = json.loads(out[0])
    assert rep["problem"] == "twolink" and rep["from_start"]["extensions"] == 50
    assert "elbow.vel" in rep["from_start"]["out_of_bounds_by_coordinate"]
    assert rep["advice"] and isinstance(rep["advice"][0], str)


def test_cli_check_text_and_bad_input(tmp_path, capsys):
    arm(tmp_path)
    assert main(["check", str(tmp_path / "twolink.toml"), "--samples", "20"]) == 0
    out = capsys.readouterr().out
    assert "from start" in out and "feasible" in out
    with pytest.raises(SystemExit) as e:
        main(["check", str(tmp_path / "twolink.toml"), "--samples", "0"])
    assert e.value.code == 2
    assert main(["check", str(tmp_path / "missing.toml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err[-1:]) == 1 and "missing.toml" in err[-1]


def test_plan_reports_out_of_bounds_by_coordinate(tmp_path):
    """``aomj plan``'s result carries the same breakdown as the probe: the coordinate that leaves
    its bound is named, and every out-of-bounds candidate is put down to some coordinate."""
    p = arm(tmp_path, elbow_vel="-0.3, 0.3")
    res = aomj.plan(p, "ao-est", iterations=300, seed=0, nthread=1)
    by = res.out_of_bounds_by_coordinate
    assert res.out_of_bounds > 0
    assert next(iter(by)) == "elbow.vel"
    assert max(by.values()) <= res.out_of_bounds <= sum(by.values())
    assert res.to_json()["out_of_bounds_by_coordinate"] == by
    assert "elbow.vel" in res.infeasible_summary()
    loose = aomj.plan(arm(tmp_path), "ao-est", iterations=300, seed=0, nthread=1)
    assert loose.out_of_bounds == 0 and loose.out_of_bounds_by_coordinate == {}


def test_an_unsolved_plan_says_how_close_it_came(tmp_path, capsys):
    """Unsolved, the result gives how far outside the goal the tree's nearest state is: for a tip
    goal beyond the arm's reach (0.9) that is at least the gap left by the reach, at most the
    start's distance, and it does not grow with more iterations (no pruning before a path)."""
    far = SITE_GOAL.replace("[-0.6, 0.0, 0.0]", "[-3.0, 0.0, 0.0]")
    p = arm(tmp_path, goal=far)
    d = mujoco.MjData(p.model)
    mujoco.mj_resetDataKeyframe(p.model, d, 0)
    mujoco.mj_kinematics(p.model, d)
    start = float(np.linalg.norm(d.site("tip").xpos - [-3.0, 0.0, 0.0])) - 0.05
    short = aomj.plan(p, "ao-est", iterations=100, seed=0, nthread=1)
    longer = aomj.plan(p, "ao-est", iterations=400, seed=0, nthread=1)
    assert not short.solved and short.closest is not None
    assert 3.0 - 0.9 - 0.05 - 1e-9 <= longer.closest <= short.closest < start - 0.3
    assert short.to_json()["closest"] == short.closest
    assert main(["plan", str(tmp_path / "twolink.toml"), "--iterations", "50", "--seed", "0"]) == 1
    assert "the tree's state nearest the goal is" in capsys.readouterr().out
    solved = aomj.plan(arm(tmp_path), "ao-est", iterations=300, seed=0, nthread=1)
    assert solved.solved and solved.closest is None


def test_a_rare_reason_is_not_rounded_away():
    from aomj.result import _percent
    assert _percent(1, 5000) == "< 0.1 %" and _percent(3, 1000) == "0.3 %" and _percent(1, 2) == "50 %"
    assert _percent(0, 10) == "0 %"


def test_unsolved_workers_report_the_closest_of_their_trees(tmp_path):
    """With no path found nothing is shared, so each worker grows the plain plan of its child
    generator, and the merged result's ``closest`` is the least of theirs."""
    from aomj.parallel import child_generators
    p = arm(tmp_path, goal=SITE_GOAL.replace("[-0.6, 0.0, 0.0]", "[-3.0, 0.0, 0.0]"))
    both = aomj.plan(p, "ao-est", iterations=60, seed=3, nthread=1, workers=2)  # worker 1 comes closer
    alone = [aomj.plan(p, "ao-est", iterations=60, rng=g, nthread=1).closest for g in child_generators(2, 3, None)]
    assert not both.solved and both.closest == min(alone)


def test_a_stated_speed_bound_that_ends_extensions_is_named_as_a_feasibility_bound(tmp_path):
    """A velocity bound the spec states is a feasibility bound: where random extensions leave it,
    the advice says so and how to make it a sampling box only; a guessed one is not named."""
    p = arm(tmp_path, elbow_vel="-1.0, 1.0")
    rep = probe.check(p, samples=64, draws=0)
    line = [a for a in rep.advice if a.startswith("speed bounds stated")]
    assert len(line) == 1 and "elbow.vel" in line[0] and "feasibility bound" in line[0], rep.advice
    spec = tmp_path / "twolink.toml"
    spec.write_text("\n".join(line for line in spec.read_text().splitlines() if ".vel\" = [" not in line))
    guessed = probe.check(aomj.load_problem(spec), samples=64, draws=0)
    assert not [a for a in guessed.advice if a.startswith("speed bounds stated")], guessed.advice


# An arm swinging under gravity (actuated) beside a loose box that the MJCF places 0.3 m above the
# floor (slides x and z, no actuator): at qpos0 the box falls
DROP_XML = """<mujoco model="drop">
  <option timestep="0.005"/>
  <worldbody>
    <geom name="floor" type="plane" size="2 2 0.1"/>
    <body name="arm" pos="-0.5 0 0.6">
      <joint name="swing" type="hinge" axis="0 1 0" damping="0.1"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" mass="0.5" contype="0" conaffinity="0"/>
    </body>
    <body name="box" pos="0.3 0 0.3">
      <joint name="box_x" type="slide" axis="1 0 0"/>
      <joint name="box_z" type="slide" axis="0 0 1"/>
      <geom name="box" type="box" size="0.05 0.05 0.05" mass="0.2"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="tau" joint="swing" ctrlrange="-2 2"/>
  </actuator>
</mujoco>
"""

DROP_TOML = """name = "drop"
model = "drop.xml"
{start}
[state]
coordinates = ["swing", "box_x", "box_z", "swing.vel", "box_x.vel", "box_z.vel"]
[goal]
type = "position"
entity = "body:box"
target = [0.3, 0.0, 0.05]
radius = 0.02
[controls]
duration = [0.05, 0.3]
[cost]
type = "time"
"""


def drop(tmp_path: Path, start: str = "") -> aomj.Problem:
    (tmp_path / "drop.xml").write_text(DROP_XML)
    spec = tmp_path / "drop.toml"
    spec.write_text(DROP_TOML.format(start=start))
    return aomj.load_problem(spec)


def test_a_start_that_is_not_at_rest_is_named_with_where_it_rests(tmp_path):
    """The box falls from qpos0 (z 0.3 -> resting on the floor at z -0.25, its slide's offset);
    the swinging arm is actuated and so not named; the advice's [start] table, written into the
    spec, gives a start that no longer drifts."""
    r = probe.check(drop(tmp_path), samples=16, draws=0)
    assert r.drift is not None and set(r.drift.moved) == {"box_z"} and r.drift.settled
    a, b = r.drift.moved["box_z"]
    assert a == 0.0 and b == pytest.approx(-0.25, abs=0.01)
    tip = [t for t in r.advice if t.startswith("the start is not at rest")]
    assert len(tip) == 1 and "box_z" in tip[0] and "swing" not in tip[0], r.advice
    assert r.to_json()["start_drift"]["box_z"][1] == pytest.approx(-0.25, abs=0.01)
    table = tip[0].split("set [start] qpos = ")[1].split(" (")[0]
    (tmp_path / "rested").mkdir()
    rested = probe.check(drop(tmp_path / "rested", start=f"[start]\nqpos = {table}"), samples=16, draws=0)
    assert rested.drift is not None and rested.drift.moved == {}
    assert not any(t.startswith("the start is not at rest") for t in rested.advice)


def test_a_start_that_is_already_moving_is_not_named(tmp_path):
    """The same box thrown upward ([start] qvel): its motion is one the start means, so it is
    not reported as drifting."""
    r = probe.check(drop(tmp_path, start="[start]\nqvel = { box_z = 1.0 }"), samples=16, draws=0)
    assert r.drift is not None and r.drift.moved == {}
    assert not any(t.startswith("the start is not at rest") for t in r.advice)
