"""``aomj init`` (a commented spec from a bare MJCF), the guesses behind it (aomj.autoconfig),
and ``aomj plan model.xml`` on a model with keyframes ``start`` and ``goal``."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

import aomj
from aomj.space import state_column_names
from aomj import autoconfig, scaffold
from aomj.cli import main
from aomj.errors import ProblemError
from aomj.propagate import Propagator
from aomj.trajectory import report_verified

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parent.parent
MODEL_XMLS = sorted((ROOT / "models").glob("*.xml"))

# A block on a rail pushed by a force-limited motor, with keyframes to plan between
RAIL_XML = """<mujoco model="rail">
  <option timestep="0.01"/>
  <worldbody>
    <body name="block">
      <joint name="q" type="slide" axis="1 0 0" range="-1 1" damping="0.5"/>
      <geom name="block" type="box" size="0.05 0.05 0.05" mass="1" contype="0" conaffinity="0"/>
      <site name="tip" pos="0.05 0 0"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="push" joint="q" ctrlrange="-2 2"/>
  </actuator>
  <keyframe>
    <key name="start" qpos="-0.5" qvel="0"/>
    {goal}
  </keyframe>
</mujoco>
"""
GOAL_KEY = '<key name="goal" qpos="0.5" qvel="0"/>'

# A two-link arm whose shoulder starts at its joint limit, pushed into it by gravity
AT_LIMIT_XML = """<mujoco model="at_limit">
  <compiler angle="radian"/>
  <option timestep="0.01" integrator="implicitfast"/>
  <default><geom contype="0" conaffinity="0"/></default>
  <worldbody>
    <body name="upper">
      <joint name="shoulder" type="hinge" axis="0 1 0" range="0 1.5" damping="0.1"/>
      <geom name="upper" type="capsule" fromto="0 0 0 0.5 0 0" size="0.03" mass="1"/>
      <body name="lower" pos="0.5 0 0">
        <joint name="elbow" type="hinge" axis="0 1 0" range="-2 2" damping="0.1"/>
        <geom name="lower" type="capsule" fromto="0 0 0 0.4 0 0" size="0.03" mass="0.5"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="tau_shoulder" joint="shoulder" ctrlrange="-8 8"/>
    <motor name="tau_elbow" joint="elbow" ctrlrange="-3 3"/>
  </actuator>
</mujoco>
"""


def write(d: Path, name: str, xml: str) -> Path:
    p = d / name
    p.write_text(xml)
    return p


def init_into(tmp_path: Path, model: Path) -> Path:
    out = tmp_path / (model.stem + ".toml")
    out.write_text(scaffold.init_toml(model, out))
    return out


def guessed_lines(text: str) -> dict:
    """The commented ``# key = value   # guessed`` lines of a written spec, parsed."""
    out: dict = {}
    for ln in text.splitlines():
        if ln.startswith("# ") and "# guessed" in ln[2:]:
            out.update(tomllib.loads(ln[2:].split("   # guessed")[0]))
    return out


# ---- aomj init -------------------------------------------------------------------------------
@pytest.mark.parametrize("xml", MODEL_XMLS, ids=lambda p: p.stem)
def test_init_spec_loads_for_every_bundled_model(tmp_path, xml):
    spec = init_into(tmp_path, xml)
    text = spec.read_text()
    p = aomj.load_problem(spec)
    m = p.model
    # every joint coordinate is planned, every unwrapped one with a bound and a comment saying why;
    # an enforced joint range and a guessed speed are written as comments only, so they stay
    # sampling boxes (not feasibility bounds: MuJoCo's limits are soft, a guessed speed is no limit)
    assert p.space.dim == m.nq + m.nv
    raw = tomllib.loads(text)
    speeds = set(autoconfig.coordinate_names(m)[1])
    for name in p.space.names:
        if name in raw["state"]["wrap"]:
            continue
        line = next(ln for ln in text.splitlines()
                    if ln.lstrip("# ").startswith((name + " =", f'"{name}" =')))
        assert "#" in line, line
        j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
        assert line.startswith("#") == bool(name in speeds or (j >= 0 and m.jnt_limited[j])), line
    checked = state_column_names(m)
    assert not any(checked.get(int(c)) in speeds for c in p.space.check_columns)
    # the comments list what the model has
    for obj, n in ((mujoco.mjtObj.mjOBJ_JOINT, m.njnt), (mujoco.mjtObj.mjOBJ_ACTUATOR, m.nu),
                   (mujoco.mjtObj.mjOBJ_SITE, m.nsite), (mujoco.mjtObj.mjOBJ_KEY, m.nkey)):
        for i in range(n):
            name = mujoco.mj_id2name(m, obj, i)
            if name:
                assert name in text, (obj, name)
    # the durations are whole timesteps, at least one
    assert 1 <= p.controls.min_steps <= p.controls.max_steps
    # weights, w_c and durations are left to the loader, and the commented lines marked
    # "guessed" show exactly what it guessed
    assert "metric" not in raw or not raw["metric"]
    assert "duration" not in raw["controls"]
    shown = guessed_lines(text)
    assert shown["weights"] == dict(zip(p.space.names, p.space.weights.tolist())) == p.guessed["metric.weights"]
    assert shown["cost_weight"] == p.cost_weight == p.guessed["metric.cost_weight"]
    assert shown["duration"] == p.guessed["controls.duration"]
    assert [round(v / p.dt) for v in shown["duration"]] == [p.controls.min_steps, p.controls.max_steps]
    # no keyframe "goal" in the bundled models: the goal is a marked placeholder away from the start
    assert "TODO" in text and p.goal.kind == "ball"
    assert not p.goal.contains(p.start_x, p.start_sites())


@pytest.mark.parametrize("name, iterations", [("arm", 400), ("double_integrator", 300)])
def test_init_spec_plans_and_replays(tmp_path, name, iterations):
    spec = init_into(tmp_path, ROOT / "models" / f"{name}.xml")
    p = aomj.load_problem(spec)
    res = aomj.plan(p, "ao-rrt", iterations=iterations, seed=0, nthread=1)
    assert res.solved and res.nodes > 10
    rep = aomj.replay(p, res.trajectory)
    assert report_verified(rep.report()) and rep.out_of_bounds == 0


def test_init_goal_keyframe_gives_a_ball_around_it(tmp_path):
    model = write(tmp_path, "rail.xml", RAIL_XML.format(goal=GOAL_KEY))
    p = aomj.load_problem(init_into(tmp_path, model))
    assert p.goal.kind == "ball"
    centre = dict(zip((p.space.names[i] for i in p.goal.columns), p.goal.center))
    assert centre == {"q": 0.5, "q.vel": 0.0}
    # the position alone may be off by a tenth of its box, the velocity by what moves it that far
    # in a mean extension (a velocity weighs as the position difference it makes over one)
    reach = dict(zip((p.space.names[c] for c in p.goal.columns), p.goal.radius / np.sqrt(p.goal.weights)))
    width = p.space.upper[p.space.index("q")] - p.space.lower[p.space.index("q")]
    T = 0.5 * (p.controls.min_steps + p.controls.max_steps) * p.dt
    assert reach["q"] == pytest.approx(autoconfig.GOAL_RADIUS_SHARE * width, rel=0.05)
    assert reach["q.vel"] == pytest.approx(autoconfig.GOAL_RADIUS_SHARE * width / T, rel=0.05)


def test_init_without_start_keyframe_starts_at_qpos0(tmp_path):
    model = write(tmp_path, "rail.xml", RAIL_XML.format(goal="").replace('<key name="start" qpos="-0.5" qvel="0"/>',
                                                                          ""))
    text = scaffold.init_toml(model)
    assert 'no keyframe "start"' in text and "TODO" in text
    p = aomj.load_problem(init_into(tmp_path, model))
    assert p.start_x.tolist() == [0.0, 0.0]


def test_init_starts_a_loose_body_where_it_comes_to_rest(tmp_path):
    """At qpos0 the drop model's box hangs 0.3 m above the floor: the written [start] puts it
    where it lands (its z slide at -0.25), and from there the idle rollout leaves it in place;
    the actuated arm, which gravity swings, keeps qpos0."""
    from test_probe import DROP_XML
    from aomj import probe

    model = write(tmp_path, "drop.xml", DROP_XML)
    text = scaffold.init_toml(model)
    assert "not at rest" in text and "box_z 0 -> -0.25" in text
    spec = tomllib.loads(text)
    assert set(spec["start"]["qpos"]) == {"box_z"} and spec["start"]["qpos"]["box_z"] == pytest.approx(-0.25, abs=0.01)
    p = aomj.load_problem(init_into(tmp_path, model))
    assert p.start_x[p.space.index("swing")] == 0.0
    assert probe.start_drift(p).moved == {}


def test_init_an_actuator_without_ctrlrange_gets_a_marked_range(tmp_path):
    xml = RAIL_XML.format(goal="").replace('ctrlrange="-2 2"', 'ctrllimited="false"')
    spec = init_into(tmp_path, write(tmp_path, "rail.xml", xml))
    assert "TODO: actuators without a ctrlrange" in spec.read_text()
    p = aomj.load_problem(spec)
    assert p.controls.lower.tolist() == [-1.0] and p.controls.upper.tolist() == [1.0]


def test_init_a_model_without_actuators_is_one_clear_error(tmp_path):
    xml = RAIL_XML.format(goal="").replace('<motor name="push" joint="q" ctrlrange="-2 2"/>', "")
    model = write(tmp_path, "rail.xml", xml)
    with pytest.raises(ProblemError, match="no actuators") as e:
        scaffold.init_toml(model)
    assert "rail.xml" in str(e.value)


def test_init_a_joint_at_its_limit_extends_freely(tmp_path):
    """MuJoCo's joint limits are soft: the shoulder, starting at its lower limit with gravity
    pushing it down, passes it a little. init leaves enforced ranges as sampling boxes only
    (commented out); the same ranges written as bounds make most extensions from the start
    infeasible."""
    model = write(tmp_path, "at_limit.xml", AT_LIMIT_XML)
    spec = init_into(tmp_path, model)
    text = spec.read_text()
    assert "# shoulder = [0.0, 1.5]" in text and "# elbow = [-2.0, 2.0]" in text
    exact = tmp_path / "exact.toml"
    exact.write_text(text.replace("# shoulder = [", "shoulder = [").replace("# elbow = [", "elbow = ["))

    def feasible_share(path: Path) -> float:
        p = aomj.load_problem(path)
        rng = np.random.default_rng(0)
        n = 200
        with Propagator(p, nthread=1) as prop:
            ext = prop.propagate(np.repeat(p.start_state[None], n, axis=0), np.zeros(n),
                                 p.controls.sample(rng, n), p.controls.sample_steps(rng, n))
        return float(ext.feasible.mean())

    assert feasible_share(spec) > 0.9
    assert feasible_share(exact) < 0.7


def test_cli_init_writes_and_keeps_an_existing_spec(tmp_path, capsys):
    model = write(tmp_path, "rail.xml", RAIL_XML.format(goal=""))
    assert main(["init", str(model)]) == 0
    out = capsys.readouterr().out
    spec = tmp_path / "rail.toml"
    assert spec.is_file() and str(spec) in out and "aomj check" in out
    aomj.load_problem(spec)
    before = spec.read_text()
    spec.write_text("# mine\n" + before)
    assert main(["init", str(model)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "rail.toml" in err[0] and "--force" in err[0]
    assert spec.read_text().startswith("# mine")
    assert main(["init", str(model), "--force"]) == 0
    assert spec.read_text() == before
    other = tmp_path / "sub" / "other.toml"
    assert main(["init", str(model), "--out", str(other)]) == 0
    assert tomllib.loads(other.read_text())["model"] == "../rail.xml"
    aomj.load_problem(other)


def test_cli_init_unloadable_model(tmp_path, capsys):
    model = write(tmp_path, "bad.xml", "<mujoco><worldbody>")
    assert main(["init", str(model)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.xml" in err[0] and "MuJoCo cannot load" in err[0]


# ---- the guesses -----------------------------------------------------------------------------
def test_guess_is_a_pure_function_of_the_model():
    m = mujoco.MjModel.from_xml_path(str(ROOT / "models" / "acrobot.xml"))
    a, b = autoconfig.guess(m), autoconfig.guess(m)
    assert a.coordinates == b.coordinates and a.duration == b.duration and a.cost_weight == b.cost_weight


def test_guess_rules_on_a_rail(tmp_path):
    """A free mass of 1 kg on a rail of range [-1, 1] pushed by 2 N: the box is the range plus
    the soft-limit margin, the speed bound sqrt(a W) (here under the terminal speed 2 x 2 / 0.5),
    and the longest extension DURATION_SHARE of the box-crossing time W / v."""
    m = mujoco.MjModel.from_xml_path(str(write(tmp_path, "rail.xml", RAIL_XML.format(goal=""))))
    g = autoconfig.guess(m)
    q, v = g.coordinate("q"), g.coordinate("q.vel")
    W = 2.0 * (1 + 2 * autoconfig.LIMIT_MARGIN)
    assert (q.lower, q.upper) == (pytest.approx(-W / 2, rel=1e-3), pytest.approx(W / 2, rel=1e-3))
    speed = autoconfig.round_sig(math.sqrt(2.0 * W))
    assert v.upper == speed and v.lower == -speed
    dmax = autoconfig.DURATION_SHARE * W / speed
    assert g.duration[1] == pytest.approx(dmax, abs=m.opt.timestep)
    assert round(g.duration[1] / m.opt.timestep, 9) % 1 == 0
    # the velocity weighs as the position difference it makes over a mean extension
    T = 0.5 * (g.duration[0] + g.duration[1])
    assert v.weight == pytest.approx(q.weight * T * T, rel=0.05)


def test_guess_velocity_servo_and_damping(tmp_path):
    xml = RAIL_XML.format(goal="").replace('<motor name="push" joint="q" ctrlrange="-2 2"/>',
                                           '<velocity name="push" joint="q" kv="30" ctrlrange="-0.3 0.3"/>')
    g = autoconfig.guess(mujoco.MjModel.from_xml_path(str(write(tmp_path, "servo.xml", xml))))
    assert g.coordinate("q.vel").upper == pytest.approx(autoconfig.SERVO_SPEED_MARGIN * 0.3)
    heavy = RAIL_XML.format(goal="").replace('damping="0.5"', 'damping="20"')
    g = autoconfig.guess(mujoco.MjModel.from_xml_path(str(write(tmp_path, "damped.xml", heavy))))
    assert g.coordinate("q.vel").upper == pytest.approx(autoconfig.TERMINAL_SPEED_MARGIN * 2.0 / 20)


# ---- aomj plan model.xml ---------------------------------------------------------------------
def test_bare_model_plans_to_its_goal_keyframe_and_replays(tmp_path, capsys):
    model = write(tmp_path, "rail.xml", RAIL_XML.format(goal=GOAL_KEY))
    out = tmp_path / "rail.json"
    code = main(["plan", str(model), "--iterations", "300", "--seed", "0", "--out", str(out), "--quiet"])
    o, err = capsys.readouterr()
    assert code == 0, err
    inferred = tomllib.loads(err)  # the spec it inferred, as TOML, on stderr
    assert inferred["goal"]["type"] == "ball" and inferred["goal"]["center"] == {"q": 0.5, "q.vel": 0.0}
    assert inferred["cost"]["type"] == "time" and "obstacles" not in inferred
    assert Path(inferred["model"]) == model.resolve()
    problem, text = scaffold.load_bare(model)
    assert tomllib.loads(text) == inferred
    # the printout says what the loader guessed: weights, w_c and durations, as commented lines
    shown = guessed_lines(err)
    assert shown["weights"] == problem.guessed["metric.weights"] == {"q": 1.0, "q.vel": problem.space.weights[1]}
    assert shown["duration"] == problem.guessed["controls.duration"] and shown["cost_weight"] == 1.0
    traj = aomj.Trajectory.load(out)
    rep = aomj.replay(problem, traj)
    assert report_verified(rep.report())
    assert abs(rep.x[-1, 0] - 0.5) <= 0.1 * 2.08


@pytest.mark.parametrize("keys, missing", [("", ['"goal"']), ("start", ['"goal"']), ("neither", ['"start"', '"goal"'])])
def test_bare_model_without_keyframes_says_what_to_add(tmp_path, capsys, keys, missing):
    xml = RAIL_XML.format(goal="")
    if keys == "neither":
        xml = xml.replace('<key name="start" qpos="-0.5" qvel="0"/>', "")
    model = write(tmp_path, "rail.xml", xml)
    assert main(["plan", str(model), "--time", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0]
    assert "rail.xml" in err[0] and "aomj init" in err[0]
    for k in missing:
        assert f"<key name={k}" in err[0]
    if keys == "start":
        assert '<key name="start"' not in err[0]


def test_a_missing_model_is_one_line_naming_it(tmp_path, capsys):
    missing = tmp_path / "nope.xml"
    for argv in (["plan", str(missing), "--time", "1"], ["check", str(missing)], ["init", str(missing)]):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "nope.xml" in err[0] and "no such model file" in err[0], err


def test_a_model_with_a_spec_beside_it_plans_that_spec(tmp_path, capsys):
    model = write(tmp_path, "rail.xml", RAIL_XML.format(goal=GOAL_KEY))
    spec = tmp_path / "rail.toml"
    spec.write_text(scaffold.init_toml(model).replace('name = "rail"', 'name = "own"'))
    assert main(["plan", str(model), "--iterations", "50", "--json"]) in (0, 1)
    o, err = capsys.readouterr()
    assert '"problem": "own"' in o and "Inferred" not in err
