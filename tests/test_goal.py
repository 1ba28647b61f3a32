"""Goals on the model's entities, state goals by name, unions, intersections and callable goals:
each loads, refuses bad input with a clear error, and a seeded plan on a small model solves it
and replays through plain MuJoCo into the goal (tests/models/chase.xml: a ball chasing a cup
that drifts along x at 0.2 m/s; a pointer on the ball turns about z)."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

import aomj
from aomj.errors import ProblemError, UnknownNameError
from aomj.goal import AnyGoal, BallGoal, BoxGoal, PositionGoal, quat_angle, quat_yaw

MODELS = Path(__file__).resolve().parent / "models"
BASE = (MODELS / "chase.toml").read_text()
HEAD = BASE.split("[goal]")[0].replace('coordinates = ["x", "y", "x.vel", "y.vel"]',
                                       'coordinates = ["x", "y", "yaw", "x.vel", "y.vel", "yaw.vel"]')
HEAD = HEAD.replace('"y.vel" = [-1.5, 1.5]', '"y.vel" = [-1.5, 1.5]\n"yaw.vel" = [-20.0, 20.0]')
TAIL = "[controls]" + BASE.split("[controls]")[1]


def write(tmp_path: Path, goal: str, head: str = HEAD, tail: str = TAIL) -> Path:
    (tmp_path / "chase.xml").write_text((MODELS / "chase.xml").read_text())
    path = tmp_path / "p.toml"
    path.write_text(head + goal + "\n" + tail)
    return path


def load(tmp_path: Path, goal: str, **kw) -> aomj.Problem:
    return aomj.load_problem(write(tmp_path, goal, **kw))


def error(tmp_path: Path, goal: str, kind: type = ProblemError, **kw) -> ProblemError:
    with pytest.raises(ProblemError) as ei:
        load(tmp_path, goal, **kw)
    assert isinstance(ei.value, kind), f"{type(ei.value).__name__}: {ei.value}"
    assert "p.toml" in str(ei.value)
    return ei.value


def solve(p: aomj.Problem, planner: str = "ao-est", iterations: int = 600, seed: int = 0) -> aomj.Replay:
    """A seeded plan solves the problem and plain MuJoCo confirms it."""
    r = aomj.plan(p, planner, iterations=iterations, seed=seed, nthread=1)
    assert r.solved, (planner, iterations, seed)
    rep = aomj.replay(p, r.trajectory)
    assert rep.reached_goal and rep.obstacle_contacts == 0 and rep.out_of_bounds == 0
    assert abs(rep.cost - r.cost) <= 1e-9 * max(1.0, r.cost)
    return rep


def final_data(p: aomj.Problem, rep: aomj.Replay) -> mujoco.MjData:
    """MjData at the replay's last state (positions and velocities forwarded)."""
    d = mujoco.MjData(p.model)
    d.qpos[:] = rep.qpos[-1]
    mujoco.mj_forward(p.model, d)
    return d


# ---- entity position goals ----------------------------------------------------------------------
CHASE_GOAL = BASE.split("[goal]")[1].split("[controls]")[0]


def test_moving_target_and_relative_speed(tmp_path):
    """The cup drifts: the goal is where the cup is at the end, with the ball moving with it."""
    p = aomj.load_problem(MODELS / "chase.toml")
    assert isinstance(p.goal, PositionGoal) and p.goal.kind == "position"
    assert p.sites == ("body:ball", "body:cup", "body:ball.linvel", "body:cup.linvel")
    np.testing.assert_allclose(p.start_sites(), [0, 0, 0.05, 0.5, 0.5, 0.05, 0, 0, 0, 0.2, 0, 0], atol=1e-12)
    r = aomj.plan(p, "ao-est", iterations=600, seed=0, nthread=1)
    assert r.solved
    rep = aomj.replay(p, r.trajectory)
    assert rep.reached_goal and abs(rep.cost - r.cost) < 1e-9
    qpos = rep.qpos[-1]  # x, y, yaw, cup_x
    cup = np.array([0.5 + qpos[3], 0.5])
    assert np.linalg.norm(qpos[:2] - cup) <= 0.1
    assert qpos[3] > 0.1  # the cup moved more than the radius: its start position would not do
    full = rep.x[-1]
    assert abs(full[2] - 0.2) <= 0.2 and abs(full[3]) <= 0.2  # ball velocity within 0.2 of the cup's


def test_position_goal_contains_and_distance():
    p = aomj.load_problem(MODELS / "chase.toml")
    g = p.goal
    f = np.zeros((5, 12))
    f[:, 3:6] = [0.5, 0.5, 0.05]
    f[0, 0:3] = [0.45, 0.5, -0.5]  # inside: z does not count
    f[1, 0:3] = [0.5, 0.75, 0.05]  # 0.25 away: 0.15 outside
    f[2, 0:3] = [0.5, 0.5, 0.05]
    f[2, 6:9] = [0.5, 0.0, 0.0]  # in place but 0.5 m/s against a cup at rest: 0.3 over
    f[3, 0:3] = [0.5, 0.5, 0.05]
    f[3, 6:9] = f[3, 9:12] = [0.3, 0.1, 0.0]  # moving with the cup: settled
    f[4, 0:3] = [0.5, 0.5, 0.05]
    f[4, 9:12] = [0.5, 0.0, 0.0]  # at rest while the cup moves on at 0.5 m/s: 0.3 over
    x = np.zeros((5, 4))
    np.testing.assert_array_equal(g.contains(x, f), [True, False, False, True, False])
    np.testing.assert_allclose(g.distance_to(x, f), [0.0, 0.15, 0.3, 0.0, 0.3], atol=1e-12)
    both = f[1].copy()
    both[6:9] = [0.6, 0.0, 0.0]  # 0.15 too far and 0.4 too fast: added in quadrature
    assert float(g.distance_to(x[:1], both[None])[0]) == pytest.approx(math.hypot(0.15, 0.4))


def test_site_goal_on_a_body_and_literal_target_is_a_site_goal(tmp_path):
    p = load(tmp_path, '[goal]\ntype = "position"\nentity = "site:tip"\ntarget = [0.6, 0.3, 0.05]\nradius = 0.05\n')
    assert p.goal.kind == "site" and p.sites == ("site:tip",)
    rep = solve(p)
    d = final_data(p, rep)
    assert np.linalg.norm(d.site("tip").xpos - [0.6, 0.3, 0.05]) <= 0.05


@pytest.mark.parametrize("key", ["yaw", "orientation"])
def test_yaw_and_orientation(tmp_path, key):
    cond = ('yaw = { target = "body:goal_marker", tolerance = 0.2 }' if key == "yaw" else
            'orientation = { target = [0.7071068, 0, 0, 0.7071068], tolerance = 0.2 }')
    p = load(tmp_path, '[goal]\ntype = "position"\nentity = "body:pointer"\ntarget = "body:goal_marker"\n'
                       f'radius = 0.1\naxes = ["x", "y"]\n{cond}\n')
    assert p.goal.kind == "position"
    rep = solve(p, iterations=900)
    d = final_data(p, rep)
    yaw = float(quat_yaw(d.body("pointer").xquat))
    assert abs(yaw - math.pi / 2) <= 0.2 + 1e-9
    assert np.linalg.norm(d.body("pointer").xpos[:2] - [0.5, 0.2]) <= 0.1


def test_quaternion_helpers():
    a = 0.7
    q = np.array([math.cos(a / 2), 0, 0, math.sin(a / 2)])
    assert float(quat_yaw(q)) == pytest.approx(a)
    assert float(quat_angle(q, np.array([1.0, 0, 0, 0]))) == pytest.approx(a)
    assert float(quat_angle(q, -q)) == pytest.approx(0.0, abs=1e-7)  # q and -q: the same rotation
    rng = np.random.default_rng(0)
    for _ in range(20):  # tilted frames: yaw is the heading of the frame's x axis
        q = rng.standard_normal(4)
        q /= np.linalg.norm(q)
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, q)
        assert float(quat_yaw(q)) == pytest.approx(math.atan2(R[3], R[0]), abs=1e-9)
        r = rng.standard_normal(4)
        r /= np.linalg.norm(r)
        dq = np.zeros(4)
        mujoco.mju_negQuat(dq, q)
        mujoco.mju_mulQuat(dq, dq, r)
        assert float(quat_angle(q, r)) == pytest.approx(2 * math.atan2(np.linalg.norm(dq[1:]), abs(dq[0])), abs=1e-7)


@pytest.mark.parametrize("goal, kind, words", [
    ('entity = "body:bal"\ntarget = "body:cup"\nradius = 0.1', UnknownNameError, ["body 'bal'", "ball", "cup", "pointer"]),
    ('entity = "body:ball"\ntarget = "geom:cupp"\nradius = 0.1', UnknownNameError, ["geom 'cupp'", "goal_marker"]),
    ('entity = "tipp"\ntarget = [0, 0, 0]\nradius = 0.1', UnknownNameError, ["site 'tipp'", "tip"]),
    ('entity = "joint:x"\ntarget = [0, 0, 0]\nradius = 0.1', ProblemError, ["goal.entity", "body:NAME"]),
    ('entity = "body:ball"\ntarget = "body:ball"\nradius = 0.1', ProblemError, ["goal.target", "own entity"]),
    ('entity = "body:ball"\ntarget = [0, 0]\nradius = 0.1', ProblemError, ["goal.target", "expected 3"]),
    ('entity = "body:ball"\ntarget = 3\nradius = 0.1', ProblemError, ["goal.target", "[x, y, z]"]),
    ('entity = "body:ball"\ntarget = "body:cup"\nradius = 0', ProblemError, ["goal.radius", "> 0"]),
    ('entity = "body:ball"\ntarget = "body:cup"\nradius = 0.1\naxes = ["x", "w"]', UnknownNameError,
     ["goal.axes[1]", "'w'", "z"]),
    ('entity = "body:ball"\ntarget = "body:cup"\nradius = 0.1\naxes = []', ProblemError, ["goal.axes"]),
    ('entity = "body:ball"\ntarget = "body:cup"\nradius = 0.1\nmax_speed = -1', ProblemError, ["goal.max_speed"]),
    ('entity = "body:ball"\ntarget = "body:cup"\nradius = 0.1\nyaw = { target = 1.0, tolerance = 4.0 }',
     ProblemError, ["goal.yaw.tolerance", "pi"]),
    ('entity = "body:ball"\ntarget = "body:cup"\nradius = 0.1\nyaw = { target = 1.0 }', ProblemError,
     ["goal.yaw.tolerance", "missing"]),
    ('entity = "body:ball"\ntarget = "body:cup"\nradius = 0.1\norientation = { target = [0, 0, 0, 0], tolerance = 0.1 }',
     ProblemError, ["goal.orientation.target", "zero"]),
    ('entity = "body:ball"\ntarget = "body:cup"\nradius = 0.1\norientation = { target = "body:nope", tolerance = 0.1 }',
     UnknownNameError, ["body 'nope'", "goal.orientation.target"]),
    ('entity = "body:ball"\ntarget = "body:cup"\nradius = 0.1\nspeed = 1', UnknownNameError, ["'speed'", "max_speed"]),
])
def test_position_goal_errors(tmp_path, goal, kind, words):
    e = error(tmp_path, f'[goal]\ntype = "position"\n{goal}\n', kind)
    for w in words:
        assert w in str(e), str(e)
    if kind is UnknownNameError and "'bal'" in str(e):
        assert e.valid == ["ball", "cup", "goal_marker", "pointer", "world"]


def test_heuristic_on_the_goal_entity(tmp_path):
    """A straight-line heuristic over a fixed-target entity goal: admissible distances, and
    refused for a moving target or another entity."""
    goal = '[goal]\ntype = "position"\nentity = "body:ball"\ntarget = [0.6, 0.3, 0.05]\nradius = 0.05\n'
    h = '[heuristic]\ntype = "straight_line"\nentity = "body:ball"\n'
    tail = TAIL.replace("[cost]", h + "[cost]")
    p = load(tmp_path, goal, tail=tail)
    f = np.array([[0.0, 0.3, 0.05], [0.6, 0.3, 0.05]])
    np.testing.assert_allclose(p.cost.h(np.zeros((2, 6)), f), [0.55, 0.0], atol=1e-12)
    e = error(tmp_path, goal, tail=tail.replace('entity = "body:ball"\n', 'entity = "site:tip"\n'))
    assert "heuristic.entity" in str(e)
    e = error(tmp_path, CHASE_GOAL.join(["[goal]", ""]), tail=tail)
    assert "fixed target" in str(e)


# ---- state goals, unions, intersections -------------------------------------------------------------
STATE = '[goal]\ntype = "state"\ntarget = { x = 0.5, "x.vel" = 0.0 }\ntolerance = { x = 0.05, "x.vel" = 0.1 }\n'


def test_state_goal_by_name(tmp_path):
    p = load(tmp_path, STATE)
    assert isinstance(p.goal, BoxGoal)
    np.testing.assert_array_equal(p.goal.half, [0.05, 0.1])
    rep = solve(p)
    x = rep.x[-1]
    assert abs(x[0] - 0.5) <= 0.05 and abs(x[3]) <= 0.1
    one = load(tmp_path, '[goal]\ntype = "state"\ntarget = { yaw = 3.1 }\ntolerance = 0.1\n')
    assert one.goal.contains(np.array([0, 0, -3.1, 0, 0, 0.0]))  # 0.08 apart across the seam
    rng = np.random.default_rng(0)
    assert p.goal.contains(p.goal.sample(rng, 100, p.space.lower, p.space.upper)).all()


@pytest.mark.parametrize("goal, kind, words", [
    ('target = { x = 0.5, z = 0.0 }\ntolerance = 0.1', UnknownNameError, ["'z'", "goal.target", "yaw.vel"]),
    ('target = { x = 0.5, "x.vel" = 0.0 }\ntolerance = { x = 0.1 }', ProblemError, ["goal.tolerance", "x.vel"]),
    ('target = { x = 0.5 }\ntolerance = 0', ProblemError, ["goal.tolerance", "> 0"]),
    ('target = { x = 0.5 }\ntolerance = { x = -1.0 }', ProblemError, ["goal.tolerance.x", "> 0"]),
    ('target = { x = 0.5 }', ProblemError, ["goal.tolerance", "missing"]),
    ('target = { x = 5.0 }\ntolerance = 0.1', ProblemError, ["outside the state bounds", "'x'"]),
])
def test_state_goal_errors(tmp_path, goal, kind, words):
    e = error(tmp_path, f'[goal]\ntype = "state"\n{goal}\n', kind)
    for w in words:
        assert w in str(e), str(e)


ANY = ('[goal]\ntype = "any"\n[[goal.of]]\ntype = "state"\ntarget = { x = 0.6 }\ntolerance = 0.05\n'
       '[[goal.of]]\ntype = "state"\ntarget = { x = -0.15 }\ntolerance = 0.05\n')


def test_union_of_goals(tmp_path):
    p = load(tmp_path, ANY)
    assert isinstance(p.goal, AnyGoal) and p.goal.kind == "any"
    x = np.zeros((4, 6))
    x[:, 0] = [0.6, -0.15, 0.2, 0.66]
    np.testing.assert_array_equal(p.goal.contains(x, np.zeros((4, 0))), [True, True, False, False])
    np.testing.assert_allclose(p.goal.distance_to(x, np.zeros((4, 0))), [0, 0, 0.3, 0.01], atol=1e-12)
    s = p.goal.sample(np.random.default_rng(1), 200, p.space.lower, p.space.upper)
    inside = p.goal.contains(s, np.zeros((200, 0)))
    assert inside.all() and 50 < (s[:, 0] > 0.2).sum() < 150  # both parts drawn
    rep = solve(p, "ao-rrt", iterations=300)
    assert min(abs(rep.x[-1, 0] - 0.6), abs(rep.x[-1, 0] + 0.15)) <= 0.05


def test_intersection_of_an_entity_goal_and_a_state_goal(tmp_path):
    """The ball over the moving cup, and the pointer turned to 1 rad (a state goal by name)."""
    goal = ('[goal]\ntype = "all"\n[[goal.of]]\n' + CHASE_GOAL.replace("max_speed = 0.2", "").strip() +
            '\n[[goal.of]]\ntype = "state"\ntarget = { yaw = 1.0 }\ntolerance = 0.2\n')
    p = load(tmp_path, goal)
    assert p.goal.kind == "all" and list(p.goal.state_columns) == [2]
    rep = solve(p, iterations=900)
    assert abs(rep.x[-1, 2] - 1.0) <= 0.2
    qpos = rep.qpos[-1]
    assert np.linalg.norm(qpos[:2] - [0.5 + qpos[3], 0.5]) <= 0.1


def test_union_errors_name_the_part(tmp_path):
    e = error(tmp_path, '[goal]\ntype = "any"\n[[goal.of]]\ntype = "state"\ntarget = { x = 0.6 }\ntolerance = 0.05\n'
                        '[[goal.of]]\ntype = "position"\nentity = "body:cupp"\ntarget = [0, 0, 0]\nradius = 0.1\n',
              UnknownNameError)
    assert e.field == "goal.of[1].entity" and "cup" in e.valid
    e = error(tmp_path, '[goal]\ntype = "all"\nof = []\n')
    assert "goal.of" in str(e) and "non-empty" in str(e)
    e = error(tmp_path, '[goal]\ntype = "any"\n[[goal.of]]\ntype = "state"\ntarget = { x = 9.0 }\ntolerance = 0.05\n')
    assert "goal.of[0]" in str(e) and "outside the state bounds" in str(e)


# ---- callable goals ----------------------------------------------------------------------------------
GOAL_MODULE = '''
import numpy as np

def past_half(x, features):
    """The ball's centre past x = 0.5 and y above 0.3 (features: the ball's position)."""
    return (features[:, 0] > 0.5) & (features[:, 1] > 0.3)

def how_far(x, features):
    return np.hypot(np.maximum(0.5 - features[:, 0], 0.0), np.maximum(0.3 - features[:, 1], 0.0))

def wrong_shape(x, features):
    return np.zeros((len(x), 2), dtype=bool)
'''
CALLABLE = ('[goal]\ntype = "callable"\nfunction = "aomj_test_goals:past_half"\n'
            'distance = "aomj_test_goals:how_far"\nentities = ["body:ball"]\n')


@pytest.fixture
def goal_module(tmp_path, monkeypatch):
    mod = tmp_path / "mods"
    mod.mkdir()
    (mod / "aomj_test_goals.py").write_text(GOAL_MODULE)
    monkeypatch.syspath_prepend(str(mod))
    yield
    sys.modules.pop("aomj_test_goals", None)


def test_callable_goal(tmp_path, goal_module):
    p = load(tmp_path, CALLABLE)
    assert p.goal.kind == "callable" and p.sites == ("body:ball",)
    f = np.array([[0.6, 0.4, 0.05], [0.2, 0.4, 0.05]])
    np.testing.assert_array_equal(p.goal.contains(np.zeros((2, 6)), f), [True, False])
    np.testing.assert_allclose(p.goal.distance_to(np.zeros((2, 6)), f), [0.0, 0.3])
    rep = solve(p)
    assert rep.qpos[-1, 0] > 0.5 and rep.qpos[-1, 1] > 0.3
    # without a distance: 0 inside, 1 outside
    p = load(tmp_path, CALLABLE.replace('distance = "aomj_test_goals:how_far"\n', ""))
    np.testing.assert_array_equal(p.goal.distance_to(np.zeros((2, 6)), f), [0.0, 1.0])


def test_callable_goal_errors(tmp_path, goal_module):
    e = error(tmp_path, CALLABLE.replace("past_half", "pass_half"), UnknownNameError)
    assert e.field == "goal.function" and "past_half" in e.valid and "how_far" in e.valid
    e = error(tmp_path, CALLABLE.replace('["body:ball"]', '["body:bal"]'), UnknownNameError)
    assert e.field == "goal.entities[0]" and "ball" in e.valid
    p = load(tmp_path, CALLABLE.replace("past_half", "wrong_shape"))
    with pytest.raises(ProblemError) as ei:
        aomj.plan(p, "ao-rrt", iterations=5, seed=0, nthread=1)
    assert "aomj_test_goals:wrong_shape" in str(ei.value) and "shape" in str(ei.value)


# ---- path length over a body or a geom -----------------------------------------------------------------
def test_path_length_over_a_body_and_a_geom(tmp_path):
    goal = '[goal]\ntype = "state"\ntarget = { x = 0.5, y = 0.3 }\ntolerance = 0.05\n'
    for entity in ("body:ball", "geom:pointer"):
        tail = TAIL.replace('type = "time"', f'type = "path_length"\nentity = "{entity}"')
        p = load(tmp_path, goal, tail=tail)
        assert p.cost.description == f"path length over {entity.replace(':', ' ')}"
        rep = solve(p)
        if entity == "body:ball":  # the ball's frame moves exactly with the slides
            length = np.linalg.norm(np.diff(rep.qpos[:, :2], axis=0), axis=1).sum()
            assert rep.cost == pytest.approx(length, rel=1e-9)
    e = error(tmp_path, goal, UnknownNameError, tail=TAIL.replace('type = "time"', 'type = "path_length"\nentity = "geom:nope"'))
    assert e.field == "cost.entity" and "pointer" in e.valid


# ---- what the planners see -----------------------------------------------------------------------
@pytest.mark.parametrize("name", ["kink", "pendulum", "arm", "quadrotor"])
def test_distance_to_is_the_search_contexts_goal_distance(name):
    """Goal.distance_to gives, on the goal types that existed before it, exactly the numbers
    SearchContext.goal_distance computes from Goal.distance (so switching to it changes no tree)."""
    p = aomj.load_problem(name)
    rng = np.random.default_rng(0)
    x = p.space.sample(rng, 50)
    sites = rng.uniform(-1, 1, (50, p.nfeatures))
    g = p.goal
    v = sites if g.kind == "site" else x
    legacy = g.distance(v, np.arange(3 if g.kind == "site" else len(g.columns)))
    np.testing.assert_array_equal(g.distance_to(x, sites), legacy)
    assert (g.distance_to(x, sites) > 0).any()


def test_entity_goals_sample_uniformly_in_the_box(tmp_path):
    """An entity goal says nothing about the planning coordinates it is reached at: RRT's goal
    bias draws uniform targets for it."""
    p = aomj.load_problem(MODELS / "chase.toml")
    lo, hi = p.space.lower, p.space.upper
    a = p.goal.sample(np.random.default_rng(3), 400, lo, hi)
    b = p.space.sample(np.random.default_rng(3), 400)
    np.testing.assert_array_equal(a, b)


def test_residuals():
    """A ball's and a box's residual are offsets in units of their size (wrapped angles the
    short way), the edge mode only what lies past that share of the way to the boundary; any
    other goal's is its distance as one row."""
    ball = BallGoal(columns=np.array([0, 1]), center=np.array([1.0, 2.0]), radius=0.5,
                    weights=np.array([1.0, 4.0]))
    x = np.array([[1.0, 2.0], [1.5, 2.0], [1.0, 2.25], [2.0, 2.0]])
    r = ball.residual(x, np.zeros((4, 0)))
    assert np.linalg.norm(r, axis=1) == pytest.approx([0.0, 1.0, 1.0, 2.0])
    edge = ball.residual(x, np.zeros((4, 0)), edge=0.8)
    assert edge[:, 0] == pytest.approx([0.0, 0.2, 0.2, 1.2])
    box = BoxGoal(columns=np.array([0]), center=np.array([0.0]), half=np.array([2.0]),
                  wrap=np.array([True]))
    y = np.array([[1.0], [-3.0], [2 * np.pi + 0.5]])
    assert box.residual(y, np.zeros((3, 0)))[:, 0] == pytest.approx([0.5, -1.5, 0.25])
    assert box.residual(y, np.zeros((3, 0)), edge=0.5)[:, 0] == pytest.approx([0.0, -1.0, 0.0])
    any_goal = AnyGoal(parts=(box, BoxGoal(columns=np.array([0]), center=np.array([10.0]), half=np.array([1.0]))))
    assert any_goal.residual(y, np.zeros((3, 0))) == pytest.approx(any_goal.distance_to(y, np.zeros((3, 0)))[:, None])
