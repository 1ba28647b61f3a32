"""Loading problems: every bundled one loads, and every broken spec gives a clear AomjError.

Broken specs are written into ``tmp_path``: a bundled MJCF is copied there and a TOML written
next to it from a dict (``write_spec``), so each test changes exactly one field of a known-good
spec. An error must be a ProblemError (or UnknownNameError) naming the file and the field, and
where a name was looked up, the valid ones; never a KeyError/TypeError/IndexError from inside.
"""

from __future__ import annotations

import copy
import json
import math
import shutil
import sys
if sys.version_info >= (3, 11):
    import tomllib
else:  # Python 3.10
    import tomli as tomllib
from pathlib import Path

import mujoco
import numpy as np
import pytest

import aomj
from aomj import autoconfig
from aomj.errors import AomjError, ProblemError, UnknownNameError

MODELS = Path(__file__).resolve().parent.parent / "models"


# ---- writing specs --------------------------------------------------------------------------
def _key(k: str) -> str:
    return json.dumps(k)


def _val(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_val(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_val(x)}" for k, x in v.items()) + " }"
    raise TypeError(v)


def dumps(spec: dict) -> str:
    """A minimal TOML writer: top-level scalars, then one [table] per top-level dict."""
    lines = [f"{_key(k)} = {_val(v)}" for k, v in spec.items() if not isinstance(v, dict)]
    for k, v in spec.items():
        if isinstance(v, dict):
            lines.append(f"\n[{_key(k)}]")
            lines += [f"{_key(kk)} = {_val(vv)}" for kk, vv in v.items()]
    return "\n".join(lines) + "\n"


def bundled_spec(name: str = "kink") -> dict:
    with open(MODELS / f"{name}.toml", "rb") as f:
        return tomllib.load(f)


def write_spec(tmp_path: Path, spec: dict, base: str = "kink", xml: str | None = None) -> Path:
    """Write ``spec`` as ``tmp_path/problem.toml`` beside a copy of ``base``.xml (or ``xml``)."""
    model = tmp_path / f"{base}.xml"
    if xml is None:
        shutil.copy(MODELS / f"{base}.xml", model)
    else:
        model.write_text(xml)
    spec = dict(spec)
    spec["model"] = model.name
    path = tmp_path / "problem.toml"
    path.write_text(dumps(spec))
    return path


def edited(base: str = "kink", **changes) -> dict:
    """The bundled spec with ``section__key=value`` changes (value None deletes)."""
    spec = copy.deepcopy(bundled_spec(base))
    for k, v in changes.items():
        parts = k.split("__")
        t = spec
        for p in parts[:-1]:
            t = t.setdefault(p, {})
        if v is None:
            t.pop(parts[-1], None)
        else:
            t[parts[-1]] = v
    return spec


def load_err(tmp_path: Path, spec: dict, base: str = "kink", xml: str | None = None,
             kind: type = ProblemError) -> ProblemError:
    path = write_spec(tmp_path, spec, base, xml)
    with pytest.raises(AomjError) as ei:
        aomj.load_problem(path)
    e = ei.value
    assert isinstance(e, kind), f"{type(e).__name__}: {e}"
    return e


# ---- the good ones --------------------------------------------------------------------------
def test_every_bundled_problem_loads():
    names = aomj.bundled_problems()
    assert {"kink", "pendulum", "bugtrap", "box", "dubins", "flappy", "double_integrator"} <= set(names)
    for n in names:
        p = aomj.load_problem(n)
        assert p.name == n
        assert p.space.in_bounds(p.start_state)
        assert np.isfinite(p.start_state).all()
        assert p.controls.min_steps >= 1 and p.controls.max_steps >= p.controls.min_steps
        assert p.nstate == mujoco.mj_stateSize(p.model, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        p.summary()


def test_copy_of_bundled_spec_loads_from_path(tmp_path):
    p = aomj.load_problem(write_spec(tmp_path, bundled_spec("kink")))
    ref = aomj.load_problem("kink")
    np.testing.assert_array_equal(p.start_state, ref.start_state)
    assert p.space.names == ref.space.names
    assert list(p.obstacle_geoms) == list(ref.obstacle_geoms)


def test_load_by_xml_path_finds_sidecar(tmp_path):
    write_spec(tmp_path, bundled_spec("kink"))
    (tmp_path / "problem.xml").write_text((MODELS / "kink.xml").read_text())
    assert aomj.load_problem(tmp_path / "problem.xml").name == "kink"


# ---- names and files --------------------------------------------------------------------------
def test_unknown_problem_name_lists_bundled():
    with pytest.raises(UnknownNameError) as ei:
        aomj.load_problem("no_such_problem")
    msg = str(ei.value)
    assert "no_such_problem" in msg and "kink" in msg and "pendulum" in msg


def test_missing_file(tmp_path):
    with pytest.raises(ProblemError) as ei:
        aomj.load_problem(tmp_path / "nope.toml")
    assert "nope.toml" in str(ei.value)


def test_missing_model_file(tmp_path):
    spec = bundled_spec()
    path = tmp_path / "p.toml"
    spec["model"] = "absent.xml"
    path.write_text(dumps(spec))
    with pytest.raises(ProblemError) as ei:
        aomj.load_problem(path)
    assert "absent.xml" in str(ei.value) and "[model]" in str(ei.value)


def test_malformed_toml(tmp_path):
    path = write_spec(tmp_path, bundled_spec())
    path.write_text(path.read_text() + "\n[goal\nradius = \n")
    with pytest.raises(ProblemError) as ei:
        aomj.load_problem(path)
    assert str(path) in str(ei.value) and "TOML" in str(ei.value)


def test_not_utf8_toml(tmp_path):
    path = write_spec(tmp_path, bundled_spec())
    path.write_bytes(b"name = \"\xff\xfe\"\n")
    with pytest.raises(ProblemError):
        aomj.load_problem(path)


def test_malformed_xml(tmp_path):
    xml = (MODELS / "kink.xml").read_text().replace("</worldbody>", "</worldbdy>")
    e = load_err(tmp_path, bundled_spec(), xml=xml)
    assert "kink.xml" in str(e) and "MuJoCo" in str(e)
    assert "worldb" in str(e)  # MuJoCo's own message comes through


def test_mjcf_mujoco_refuses(tmp_path):
    xml = (MODELS / "kink.xml").read_text().replace('joint="x" gear', 'joint="no_such_joint" gear')
    e = load_err(tmp_path, bundled_spec(), xml=xml)
    assert "kink.xml" in str(e) and "no_such_joint" in str(e)


def test_unknown_top_level_key(tmp_path):
    e = load_err(tmp_path, edited(colour="red"), kind=UnknownNameError)
    assert "colour" in str(e) and "goal" in str(e) and "problem.toml" in str(e)


def test_missing_goal_table(tmp_path):
    e = load_err(tmp_path, edited(goal=None))
    assert "[goal]" in str(e) and "problem.toml" in str(e)


def test_missing_model_key(tmp_path):
    spec = bundled_spec()
    path = tmp_path / "p.toml"
    path.write_text(dumps({k: v for k, v in spec.items() if k != "model"}))
    with pytest.raises(ProblemError) as ei:
        aomj.load_problem(path)
    assert "[model]" in str(ei.value)


# ---- names inside the model ---------------------------------------------------------------
def test_unknown_coordinate_lists_model_coordinates(tmp_path):
    e = load_err(tmp_path, edited(state__coordinates=["x", "z"]), kind=UnknownNameError)
    msg = str(e)
    assert "'z'" in msg and "state.coordinates[1]" in msg
    for c in ("x", "y", "x.vel", "y.vel"):
        assert c in e.valid
    assert "problem.toml" in msg


def test_unknown_coordinate_in_bounds(tmp_path):
    e = load_err(tmp_path, edited(state__bounds={"x": [0.0, 1.0], "y": [0.0, 1.0], "q": [0, 1]}),
                 kind=UnknownNameError)
    assert "'q'" in str(e) and "x.vel" in str(e)


def test_unknown_goal_coordinate(tmp_path):
    e = load_err(tmp_path, edited(goal__center={"x": 0.9, "x.vel": 0.0}), kind=UnknownNameError)
    assert "x.vel" in str(e) and "goal.center" in str(e) and e.valid == ["x", "y"]


def test_unknown_actuator(tmp_path):
    e = load_err(tmp_path, edited(controls__discrete={"vz": [1.0]}), kind=UnknownNameError)
    assert "'vz'" in str(e) and e.valid == ["vx", "vy"] and "controls.discrete" in str(e)


def test_unknown_site(tmp_path):
    spec = edited(goal={"type": "site", "site": "tip", "position": [0.9, 0.2, 0.0], "radius": 0.1},
                  heuristic=None)
    e = load_err(tmp_path, spec, kind=UnknownNameError)
    assert "site 'tip'" in str(e) and "goal.site" in str(e)


def test_unknown_geom_group(tmp_path):
    e = load_err(tmp_path, edited(obstacles__groups=[4]), kind=UnknownNameError)
    assert "geom group" in str(e) and "3" in e.valid and "obstacles.groups[0]" in str(e)


def test_unknown_body(tmp_path):
    e = load_err(tmp_path, edited(obstacles__bodies=["wall"]), kind=UnknownNameError)
    assert "'wall'" in str(e) and "robot" in e.valid


def test_unknown_geom_prefix(tmp_path):
    e = load_err(tmp_path, edited(obstacles__prefixes=["pillar"]), kind=UnknownNameError)
    assert "'pillar'" in str(e) and "obs1" in e.valid


def test_unknown_geom_name(tmp_path):
    e = load_err(tmp_path, edited(obstacles__names=["obs9"]), kind=UnknownNameError)
    assert "'obs9'" in str(e) and "obs1" in e.valid


def test_unknown_choice_lists_valid(tmp_path):
    e = load_err(tmp_path, edited(cost__type="energy"), kind=UnknownNameError)
    assert "path_length" in e.valid and "time" in e.valid
    e = load_err(tmp_path, edited(goal__type=3))
    assert "'ball'" in str(e) and "goal.type" in str(e)


def test_unknown_key_inside_table(tmp_path):
    e = load_err(tmp_path, edited(goal__radus=0.1), kind=UnknownNameError)
    assert "radus" in str(e) and "radius" in e.valid


# ---- states and values --------------------------------------------------------------------
def test_start_in_collision(tmp_path):
    # obs3 covers x in [0.3, 0.49], y in [0.21, 0.7]
    e = load_err(tmp_path, edited(start__qpos=[0.4, 0.4]))
    assert "collision" in str(e) and "[start]" in str(e) and "obs3" in str(e)


def test_start_out_of_bounds(tmp_path):
    e = load_err(tmp_path, edited(start__qpos=[1.5, 0.25]))
    assert "out of bounds" in str(e) and "x=1.5" in str(e)


def test_wrong_start_dimension(tmp_path):
    e = load_err(tmp_path, edited(start__qpos=[0.06, 0.25, 0.0]))
    assert "start.qpos" in str(e) and "expected 2" in str(e)
    e = load_err(tmp_path, edited(start__qvel=[0.0]))
    assert "start.qvel" in str(e)


def test_wrong_control_value_dimension(tmp_path):
    e = load_err(tmp_path, edited("pendulum", controls__values=[[-2.0, 1.0], [2.0, 0.0]]), base="pendulum")
    assert "controls.values[0]" in str(e) and "expected 1" in str(e)
    e = load_err(tmp_path, edited(controls__lower=[-1.0]))
    assert "controls.lower" in str(e)


def test_control_outside_ctrlrange(tmp_path):
    e = load_err(tmp_path, edited("pendulum", controls__values=[[-3.0], [3.0]]), base="pendulum")
    assert "ctrlrange" in str(e) and "controls.values" in str(e)
    e = load_err(tmp_path, edited(controls__upper=[1.0, 2.0]))
    assert "ctrlrange" in str(e)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("where", ["start__qpos", "state__bounds", "goal__radius", "controls__duration",
                                   "goal__center", "metric__cost_weight"])
def test_non_finite_numbers(tmp_path, where, bad):
    values = {
        "start__qpos": [bad, 0.25],
        "state__bounds": {"x": [0.0, bad], "y": [0.0, 1.0]},
        "goal__radius": bad,
        "controls__duration": [0.0, bad],
        "goal__center": {"x": bad, "y": 0.25},
        "metric__cost_weight": bad,
    }
    e = load_err(tmp_path, edited(**{where: values[where]}))
    assert "finite" in str(e) and "problem.toml" in str(e)


@pytest.mark.parametrize("rng", [[1.0, 0.0], [0.5, 0.5]])
def test_empty_or_inverted_bounds(tmp_path, rng):
    e = load_err(tmp_path, edited(state__bounds={"x": rng, "y": [0.0, 1.0]}))
    assert "state.bounds.x" in str(e) and ("inverted" in str(e) or "empty" in str(e))


def test_inverted_duration_and_goal_box(tmp_path):
    e = load_err(tmp_path, edited(controls__duration=[0.2, 0.1]))
    assert "controls.duration" in str(e)
    e = load_err(tmp_path, edited("pendulum", goal__upper={"hinge": 3.0, "hinge.vel": 0.5}), base="pendulum")
    assert "inverted" in str(e) and "hinge" in str(e)


def test_duration_shorter_than_timestep(tmp_path):
    e = load_err(tmp_path, edited(controls__duration=[0.0, 0.001]))
    assert "timestep" in str(e)


def test_goal_outside_bounds(tmp_path):
    e = load_err(tmp_path, edited(goal__center={"x": 1.5, "y": 0.25}, goal__radius=0.1))
    assert "outside the state bounds" in str(e) and "[goal]" in str(e)
    # a ball whose centre is outside but which reaches into the box is fine
    aomj.load_problem(write_spec(tmp_path, edited(goal__center={"x": 1.05, "y": 0.25}, goal__radius=0.1)))
    e = load_err(tmp_path, edited("pendulum", goal__lower={"hinge": 3.0, "hinge.vel": 11.0},
                                  goal__upper={"hinge": 3.2, "hinge.vel": 12.0}), base="pendulum")
    assert "hinge.vel" in str(e)


def test_negative_and_zero_values(tmp_path):
    assert "goal.radius" in str(load_err(tmp_path, edited(goal__radius=0.0)))
    assert "metric.weights.x" in str(load_err(tmp_path, edited(metric={"weights": {"x": -1.0}})))
    assert "controls.max_norm" in str(load_err(tmp_path, edited(controls__max_norm=-1.0)))
    assert "controls.samples" in str(load_err(tmp_path, edited(controls__samples=0)))


def test_coordinate_without_bound_samples_in_its_guessed_box(tmp_path):
    """A coordinate with no bound (neither a joint range nor an entry) is sampled in the box
    aomj.autoconfig guesses (a velocity: its speed bound), which bounds sampling only."""
    p = aomj.load_problem(write_spec(tmp_path, edited("pendulum", state__bounds={}), base="pendulum"))
    i = p.space.index("hinge.vel")
    speed = autoconfig.guess(p.model).coordinate("hinge.vel").upper
    assert speed > 0 and (p.space.lower[i], p.space.upper[i]) == (-speed, speed)
    assert p.guessed["state.bounds"] == {"hinge.vel": [-speed, speed]}
    assert p.space.columns[i] not in p.space.check_columns


# ---- callables ----------------------------------------------------------------------------
def test_callable_import_failures(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(tmp_path))
    (tmp_path / "broken_mod.py").write_text("raise RuntimeError('boom at import')\n")
    (tmp_path / "ok_mod.py").write_text("def f(x0, x1, u, dt):\n    return (x1 - x0)[..., 0]\n")
    for fn, needle in [("no_such_module_xyz:f", "no_such_module_xyz"), ("broken_mod:f", "boom at import"),
                       (".relative:f", "relative"), ("nomodule", "package.module:function")]:
        e = load_err(tmp_path, edited(cost={"type": "callable", "function": fn}))
        assert needle in str(e) and "cost.function" in str(e), str(e)
    e = load_err(tmp_path, edited(cost={"type": "callable", "function": "ok_mod:g"}), kind=UnknownNameError)
    assert "'g'" in str(e) and "f" in e.valid
    sys.modules.pop("ok_mod", None)
    sys.modules.pop("broken_mod", None)


# ---- wrong types (a small fuzz) -----------------------------------------------------------
WRONG = ["text", {"a": 1}, [1, "b"], True, 3, 2.5, [], [[1.0]], {"x": "y"}]
FIELDS = ["name", "description", "model", "start", "start__qpos", "state", "state__coordinates", "state__wrap",
          "state__bounds", "metric", "metric__weights", "metric__cost_weight", "goal", "goal__type",
          "goal__center", "goal__radius", "obstacles", "obstacles__groups", "obstacles__bodies",
          "obstacles__prefixes", "controls", "controls__type", "controls__max_norm", "controls__duration",
          "controls__discrete", "controls__lower", "controls__samples", "cost", "cost__type", "cost__coordinates",
          "heuristic", "heuristic__type", "heuristic__coordinates", "heuristic__scale", "heuristic__consistent",
          "view", "view__workspace"]


@pytest.mark.parametrize("fld", FIELDS)
def test_wrong_types_raise_aomj_errors(tmp_path, fld):
    good = aomj.load_problem("kink")
    for i, bad in enumerate(WRONG):
        d = tmp_path / str(i)
        d.mkdir()
        path = write_spec(d, edited(**{fld: bad}))
        try:
            p = aomj.load_problem(path)
        except AomjError as e:
            assert str(path) in str(e) or "kink.xml" in str(e), str(e)
        else:  # accepted: only where the value is legitimately valid
            assert p.nstate == good.nstate, (fld, bad)


def test_wrong_types_pendulum_discrete_and_box_goal(tmp_path):
    for fld in ["controls__values", "goal__lower", "goal__upper", "state__wrap"]:
        for i, bad in enumerate(WRONG + [[["a"]], [{"a": 1}]]):
            d = tmp_path / f"{fld}{i}"
            d.mkdir()
            path = write_spec(d, edited("pendulum", **{fld: bad}), base="pendulum")
            try:
                aomj.load_problem(path)
            except AomjError:
                pass


def test_sum_cost_terms_fuzz(tmp_path):
    for i, terms in enumerate([[1], [{}], [{"type": "time", "weight": "x"}], "time",
                               [{"type": "path_length", "coordinates": "x"}],
                               [{"type": "control_effort", "weights": [1.0]}]]):
        d = tmp_path / str(i)
        d.mkdir()
        e = load_err(d, edited(cost={"type": "sum", "terms": terms}))
        assert "cost" in str(e)


def test_joint_ranges_bound_and_free_hinges_wrap_by_default(tmp_path):
    """Without [state.bounds]/wrap: a limited slide is bounded by its range, a hinge without a
    range is an SO(2) angle (regression: numpy ints compared with `in` against the enums)."""
    xml = """<mujoco><option gravity="0 0 0"/><worldbody><body><geom type="sphere" size="0.05" mass="1"/>
      <joint name="s" type="slide" axis="1 0 0" range="-0.5 2"/>
      <body><joint name="h" type="hinge" axis="0 0 1"/>
        <geom type="sphere" size="0.05" mass="1"/></body></body></worldbody>
      <actuator><motor name="m" joint="s" ctrlrange="-1 1"/></actuator></mujoco>"""
    (tmp_path / "j.xml").write_text(xml)
    (tmp_path / "j.toml").write_text(
        'model = "j.xml"\n[state]\ncoordinates = ["s", "h"]\n'
        '[goal]\ntype = "ball"\ncenter = { s = 1.0 }\nradius = 0.1\n'
        '[controls]\nduration = [0.01, 0.1]\n[cost]\ntype = "time"\n')
    p = aomj.load_problem(tmp_path / "j.toml")
    assert p.space.lower.tolist() == [-0.5, -math.pi] and p.space.upper.tolist() == [2.0, math.pi]
    assert p.space.wrap.tolist() == [False, True]


def test_unit_norm_controls(tmp_path):
    """min_norm = max_norm: directions at unit speed, inside the box; bad combinations refused."""
    p = aomj.load_problem("kink")
    u = p.controls.sample(np.random.default_rng(0), 500)
    np.testing.assert_allclose(np.linalg.norm(u, axis=1), 1.0, atol=1e-12)
    assert (np.abs(u) <= 1.0).all()
    # the directions cover the circle (all four quadrants, evenly)
    ang = np.arctan2(u[:, 1], u[:, 0])
    counts = np.histogram(ang, bins=4, range=(-np.pi, np.pi))[0]
    assert counts.min() > 80
    spec = bundled_spec("kink")
    spec["controls"]["min_norm"] = 2.0
    err = load_err(tmp_path, spec)
    assert "min_norm" in str(err)


def test_collision_stage_is_skipped_only_where_no_geoms_can_touch():
    """Models in which no two geoms can collide get MuJoCo's contact stage disabled, which
    changes no number: rollouts equal those with it enabled, bit for bit."""
    from mujoco import rollout

    off = mujoco.mjtDisableBit.mjDSBL_CONTACT
    for name, skipped in [("dubins", True), ("pendulum", True), ("double_integrator", True), ("kink", False),
                          ("quadrotor", False), ("arm", False)]:
        assert bool(aomj.load_problem(name).model.opt.disableflags & off) == skipped, name
    for name in ("dubins", "double_integrator"):
        p = aomj.load_problem(name)
        with_contacts = copy.deepcopy(p.model)
        with_contacts.opt.disableflags &= ~int(off)
        rng = np.random.default_rng(0)
        x0 = np.tile(p.start_state, (16, 1))
        ctrl = np.repeat(p.controls.sample(rng, 16)[:, None], 40, axis=1)
        spec = mujoco.mjtState.mjSTATE_CTRL.value
        a = rollout.rollout(p.model, mujoco.MjData(p.model), x0, ctrl, control_spec=spec)
        b = rollout.rollout(with_contacts, mujoco.MjData(with_contacts), x0, ctrl, control_spec=spec)
        for u, v in zip(a, b):
            np.testing.assert_array_equal(u, v)


def test_heuristic_consistent_must_be_a_boolean(tmp_path):
    e = load_err(tmp_path, edited(heuristic__consistent="yes"))
    assert "heuristic.consistent" in str(e) and "true or false" in str(e), str(e)


# ---- cost.quantum: the spacing of path costs --------------------------------------------------
@pytest.mark.parametrize("bad, words", [(0, "positive"), (-0.005, "positive"), ("0.005", "number"),
                                        (True, "number")])
def test_cost_quantum_must_be_a_positive_number(tmp_path, bad, words):
    e = load_err(tmp_path, edited(cost__quantum=bad))
    assert "cost.quantum" in str(e) and words in str(e) and "problem.toml" in str(e), str(e)


def test_cost_quantum_is_declared_or_the_timestep_of_a_time_cost(tmp_path):
    assert aomj.load_problem("kink").cost_quantum == 0.005  # declared
    assert aomj.load_problem("pendulum").cost_quantum == aomj.load_problem("pendulum").dt == 0.01
    assert aomj.load_problem("double_integrator").cost_quantum == 0.05
    assert aomj.load_problem("flappy").cost_quantum is None  # a path length over a velocity too
    assert aomj.load_problem("arm").cost_quantum is None  # a sum
    assert aomj.load_problem("kink").summary()["cost_quantum"] == 0.005
    # undeclared, a path length is not known to be quantised; a terminal cost breaks a time cost's
    assert aomj.load_problem(write_spec(tmp_path, edited(cost__quantum=None))).cost_quantum is None


@pytest.mark.parametrize("name", ["kink", "box", "bugtrap", "pendulum", "dubins", "double_integrator"])
def test_cost_quantum_holds_on_a_plan(name):
    """What the quantum claims: each node's cost on a planned path, and the path's, is a whole
    multiple of it (to a small fraction of it: the bound sits 1 % of it below the best)."""
    p = aomj.load_problem(name)
    r = aomj.plan(p, "ao-rrt", iterations=3000, seed=1, nthread=1)
    assert r.solved
    k = np.append(r.trajectory.costs, r.cost) / p.cost_quantum
    assert np.abs(k - np.round(k)).max() < 1e-4, k


def test_the_summary_says_what_the_loader_guessed():
    """`aomj problems --json` shows the values a spec left to the loader: bugtrap states no
    metric weights and no w_c."""
    p = aomj.load_problem("bugtrap")
    assert p.summary()["guessed"] == p.guessed
    assert p.guessed == {"metric.weights": {"x": 1.0, "y": 1.0}, "metric.cost_weight": 1.0}


# ---- [planners]: the problem's own planner defaults ------------------------------------------
def test_planner_defaults_apply_under_the_callers_settings(tmp_path):
    path = write_spec(tmp_path, edited(planners={"ao-est": {"goal_bias": 0.05, "candidates": "6"}}))
    p = aomj.load_problem(path)
    assert p.planner_defaults == {"ao-est": {"goal_bias": 0.05, "candidates": "6"}}
    assert p.summary()["planner_defaults"] == p.planner_defaults
    def goal_bias(r):  # AO-EST's goal bias is a strategy (aomj.planners.strategies), RRT's a setting
        return {s["name"]: s.get("share") for s in r.settings["strategies"]}.get("goal_bias", 0.0)

    r = aomj.plan(p, "ao-est", iterations=40, seed=0, nthread=1)
    assert goal_bias(r) == 0.05 and r.settings["candidates"] == 6
    r = aomj.plan(p, "ao-est", iterations=40, seed=0, nthread=1, settings={"goal_bias": 0.2})
    assert goal_bias(r) == 0.2 and r.settings["candidates"] == 6
    # only the named planner: ao-rrt and the EST baseline keep their own defaults
    assert aomj.plan(p, "ao-rrt", iterations=40, seed=0, nthread=1).settings["goal_bias"] == 0.1
    assert goal_bias(aomj.plan(p, "m-est", iterations=40, seed=0, nthread=1)) == 0.0


def test_planner_defaults_unknown_planner_lists_registered(tmp_path):
    e = load_err(tmp_path, edited(planners={"ao-esst": {"goal_bias": 0.05}}), kind=UnknownNameError)
    assert e.field == "planners" and e.file.endswith("problem.toml")
    assert "ao-esst" in str(e) and "ao-est" in e.valid and "ao-rrt" in e.valid


@pytest.mark.parametrize("tbl, words", [
    ({"goal_bais": 0.05}, ["unknown setting 'goal_bais'", "goal_bias (float"]),
    ({"goal_bias": "high"}, ["'goal_bias'", "expects float", "'high'"]),
    ({"goal_bias": 1.5}, ["'goal_bias'", "[0, 1]"]),
    ({"candidates": 2.5}, ["'candidates'", "expects int"]),
])
def test_planner_defaults_bad_setting_names_the_field(tmp_path, tbl, words):
    e = load_err(tmp_path, edited(planners={"ao-est": tbl}))
    assert e.field == "planners.ao-est" and e.file.endswith("problem.toml")
    for w in words:
        assert w in str(e), str(e)


def test_planner_defaults_must_be_tables(tmp_path):
    e = load_err(tmp_path, edited(planners={"ao-est": 0.05}))
    assert e.field == "planners.ao-est" and "expected a table" in str(e)
    e = load_err(tmp_path, edited(planners=3))
    assert e.field == "planners" and "expected a table" in str(e)


# ---- state.wrap: only hinge angles wrap ------------------------------------------------------
@pytest.mark.parametrize("base, wrap, bad", [("pendulum", ["hinge", "hinge.vel"], "hinge.vel"),
                                             ("kink", ["x"], "x"), ("kink", ["y.vel"], "y.vel")])
def test_wrap_on_anything_but_a_hinge_angle_names_it(tmp_path, base, wrap, bad):
    e = load_err(tmp_path, edited(base, state__wrap=wrap), base=base)
    assert f"{bad!r} is not a hinge angle" in str(e) and "state.wrap" in str(e), str(e)
    assert ("hinge angles: hinge" if base == "pendulum" else "(none)") in str(e)


def test_wrap_on_a_hinge_angle_loads(tmp_path):
    p = aomj.load_problem(write_spec(tmp_path, edited("pendulum", state__wrap=["hinge"]), base="pendulum"))
    assert p.space.wrap.tolist() == [True, False]


def test_cost_weight_is_read_once_and_validated(tmp_path):
    p = aomj.load_problem(write_spec(tmp_path, edited(metric={"cost_weight": 0.25})))
    assert p.cost_weight == 0.25
    p.spec["metric"]["cost_weight"] = 7.0  # the raw spec is not read again
    assert p.cost_weight == 0.25
    assert aomj.load_problem("kink").cost_weight == 1.0
    assert "metric.cost_weight" in str(load_err(tmp_path, edited(metric={"cost_weight": -1.0})))
