"""Cost terms, heuristics, goals, the state space metric and control sampling, in isolation."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import aomj
from aomj.cost import (CallableCost, CallableHeuristic, ControlEffortCost, Cost, PathLengthCost, Steps,
                       SumCost, TimeCost)
from aomj.errors import ProblemError
from aomj.goal import BallGoal, BoxGoal
from aomj.space import wrap_angle


def steps_of(x: np.ndarray, u: np.ndarray, dt: float = 0.01) -> Steps:
    """Steps along paths ``x (B, T + 1, n)``."""
    B = x.shape[0]
    return Steps(x[:, :-1], x[:, 1:], np.zeros((B, x.shape[1] - 1, 0)), np.zeros((B, x.shape[1] - 1, 0)), u, dt)


def test_time_cost_cumulative_is_exact():
    x = np.zeros((3, 101, 2))
    run = TimeCost().cumulative(steps_of(x, np.zeros((3, 1)), dt=0.01))
    np.testing.assert_array_equal(run[1], 0.01 * np.arange(1, 101))
    assert run[0, 29] == 0.3  # cumsum of 0.01 thirty times is 0.30000000000000004
    assert np.cumsum(np.full(30, 0.01))[-1] != 0.3


def test_path_length_wraps_angles():
    x = np.array([[[3.1, 0.0], [-3.1, 0.0], [-3.0, 0.1]]])
    c = PathLengthCost(np.array([0, 1]), np.array([True, False]))
    per = c(steps_of(x, np.zeros((1, 1))))
    np.testing.assert_allclose(per[0], [2 * math.pi - 6.2, math.hypot(0.1, 0.1)], atol=1e-12)
    no_wrap = PathLengthCost(np.array([0]), np.array([False]))(steps_of(x, np.zeros((1, 1))))
    assert no_wrap[0, 0] == pytest.approx(6.2)


def test_control_effort_and_sum():
    x = np.zeros((2, 5, 1))
    u = np.array([[1.0, 2.0], [0.0, -3.0]])
    eff = ControlEffortCost(np.array([1.0, 0.5]))(steps_of(x, u, dt=0.1))
    np.testing.assert_allclose(eff, [[0.1 * (1 + 2)] * 4, [0.1 * 4.5] * 4])
    s = SumCost([TimeCost(), ControlEffortCost(np.array([1.0, 0.5]))], [2.0, 10.0])
    np.testing.assert_allclose(s(steps_of(x, u, dt=0.1)), 0.2 + 10 * eff)
    np.testing.assert_allclose(s.cumulative(steps_of(x, u, dt=0.1)), np.cumsum(0.2 + 10 * eff, axis=1))
    assert "time" in s.description and "control effort" in s.description


def test_callable_cost_errors_are_problem_errors():
    x = np.zeros((2, 4, 1))

    def raises(x0, x1, u, dt):
        raise ZeroDivisionError("nope")

    with pytest.raises(ProblemError, match="mod:raises.*ZeroDivisionError"):
        CallableCost(raises, "mod:raises")(steps_of(x, np.zeros((2, 1))))
    with pytest.raises(ProblemError, match="shape"):
        CallableCost(lambda *a: np.zeros(6), "mod:flat")(steps_of(x, np.zeros((2, 1))))
    ok = CallableCost(lambda x0, x1, u, dt: x1[..., 0] - x0[..., 0], "mod:ok")(steps_of(x, np.zeros((2, 1))))
    assert ok.shape == (2, 3)
    h = CallableHeuristic(lambda x: x[:, :1], "mod:h")
    assert h(np.ones((5, 2)), np.zeros((5, 0))).shape == (5,)
    with pytest.raises(ProblemError):
        CallableHeuristic(lambda x: np.zeros(3), "mod:bad")(np.ones((5, 2)), np.zeros((5, 0)))
    c = Cost(TimeCost(), terminal=lambda x: x[:, 0] ** 2, terminal_path="mod:phi")
    np.testing.assert_array_equal(c.phi(np.array([[2.0, 0.0], [3.0, 1.0]])), [4.0, 9.0])
    assert np.all(Cost(TimeCost()).phi(np.ones((3, 2))) == 0)


def test_terminal_cost_from_spec(tmp_path, monkeypatch):
    (tmp_path / "phi_mod.py").write_text("def phi(x):\n    return 10.0 * x[:, 0]\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    sys.modules.pop("phi_mod", None)
    text = open(aomj.load_problem("kink").spec_path).read()
    (tmp_path / "kink.xml").write_text(open(aomj.load_problem("kink").model_path).read())
    (tmp_path / "k.toml").write_text(text.replace('type = "path_length"\n', 'type = "path_length"\nterminal = "phi_mod:phi"\n'))
    p = aomj.load_problem(tmp_path / "k.toml")
    np.testing.assert_allclose(p.cost.phi(np.array([[0.5, 0.5]])), [5.0])
    assert "phi_mod:phi" in p.cost.description
    sys.modules.pop("phi_mod", None)


# ---- goals and heuristics ------------------------------------------------------------------
def test_pendulum_goal_wraps():
    p = aomj.load_problem("pendulum")
    g = p.goal
    assert g.contains(np.array([math.pi, 0.0]))
    assert g.contains(np.array([-math.pi + 0.05, 0.0]))  # the same as pi + 0.05
    assert not g.contains(np.array([-math.pi + 0.2, 0.0]))
    assert not g.contains(np.array([math.pi, 0.6]))


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-2, 2), min_size=3, max_size=3), st.lists(st.floats(-1, 1), min_size=3, max_size=3),
       st.sampled_from(["box", "ball"]))
def test_goal_distance_is_a_lower_bound(x, off, kind):
    """Admissibility of the straight-line heuristic: no point of the region is nearer than
    Goal.distance, and points inside the region have distance 0."""
    cols = np.array([0, 1, 2])
    center = np.array([0.3, -0.2, 0.5])
    if kind == "box":
        g = BoxGoal(cols, center, half=np.array([0.2, 0.1, 0.3]), wrap=np.zeros(3, bool))
        inside = center + 0.999 * np.asarray(off) * g.half
    else:
        w = np.array([1.0, 4.0, 0.25])
        g = BallGoal(cols, center, radius=0.3, weights=w, wrap=np.zeros(3, bool))
        o = np.asarray(off)
        n = math.sqrt(float(np.sum(w * o * o)))
        inside = center + (o / n * 0.299 if n > 1e-9 else 0 * o)
    assert g.contains(inside[None])[0]
    x = np.asarray(x)
    sub = np.array([0, 1, 2])
    h = float(g.distance(x[None], sub)[0])
    assert h <= np.linalg.norm(x - inside) + 1e-9
    assert float(g.distance(inside[None], sub)[0]) <= 1e-9


def test_kink_heuristic_is_distance_to_goal_ball():
    p = aomj.load_problem("kink")
    x = np.array([[0.06, 0.25], [0.94, 0.25], [0.94, 0.9]])
    np.testing.assert_allclose(p.cost.h(x, np.zeros((3, 0))), [0.78, 0.0, 0.55], atol=1e-12)


def test_goal_samples_lie_in_goal():
    rng = np.random.default_rng(0)
    for name in ("pendulum", "kink", "double_integrator", "dubins"):
        p = aomj.load_problem(name)
        x = p.goal.sample(rng, 200, p.space.lower, p.space.upper)
        assert p.goal.contains(x).all(), name
        assert ((x >= p.space.lower - 1e-12) & (x <= p.space.upper + 1e-12)).all()


# ---- state space and controls --------------------------------------------------------------
def test_space_wraps_and_measures():
    p = aomj.load_problem("dubins")
    sp = p.space
    a = np.array([0.5, 0.5, 3.1])
    b = np.array([0.5, 0.5, -3.1])
    assert sp.distance(a, b) == pytest.approx(math.sqrt(sp.weights[2]) * (2 * math.pi - 6.2))
    np.testing.assert_allclose(wrap_angle(np.array([math.pi, -math.pi, 3 * math.pi])), [-math.pi] * 3)
    s = p.start_state.copy()
    s[sp.columns[2]] = 7.0
    assert -math.pi <= sp.project(s)[2] < math.pi
    assert sp.in_bounds(s)  # wrapped angles are not bounded
    s[sp.columns[0]] = 1.5
    assert not sp.in_bounds(s)


def test_control_sampling_respects_the_control_set():
    rng = np.random.default_rng(0)
    kink = aomj.load_problem("kink").controls
    u = kink.sample(rng, 2000)
    assert (np.linalg.norm(u, axis=1) <= 1.0 + 1e-12).all() and (np.abs(u) <= 1).all()
    dub = aomj.load_problem("dubins").controls
    u = dub.sample(rng, 500)
    assert set(np.unique(u[:, 0])) == {-1.0, 1.0}
    assert (np.abs(u[:, 1]) <= math.pi).all() and len(np.unique(u[:, 1])) > 100
    pend = aomj.load_problem("pendulum").controls
    assert set(pend.sample(rng, 300)[:, 0]) == {-2.0, 0.0, 2.0}
    k = pend.sample_steps(rng, 1000)
    assert k.min() == pend.min_steps and k.max() == pend.max_steps


def test_control_perturbation_stays_near_and_inside_the_control_set():
    """perturb moves continuous actuators by noise times their range, back onto the set: unit
    directions stay unit and within about 4 sigma of the original, box controls stay in the
    box, discrete actuators and finite sets keep their values, and noise 0 changes nothing."""
    rng = np.random.default_rng(3)
    kink = aomj.load_problem("kink").controls  # |u| = 1 in [-1, 1]^2
    u = kink.sample(rng, 2000)
    v = kink.perturb(rng, u, 0.05)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 1.0, atol=1e-12)
    step = np.linalg.norm(v - u, axis=1)
    assert step.max() < 4 * 0.05 * 2 * math.sqrt(2) and step.mean() > 0.02
    np.testing.assert_allclose(kink.perturb(rng, u, 0.0), u, atol=1e-12)
    dub = aomj.load_problem("dubins").controls  # speed in {-1, 1}, steering in [-pi, pi]
    u = dub.sample(rng, 500)
    v = dub.perturb(rng, u, 0.5)
    np.testing.assert_array_equal(v[:, 0], u[:, 0])
    assert (np.abs(v[:, 1]) <= math.pi).all() and (v[:, 1] != u[:, 1]).mean() > 0.9
    pend = aomj.load_problem("pendulum").controls  # a finite set
    u = pend.sample(rng, 100)
    np.testing.assert_array_equal(pend.perturb(rng, u, 1.0), u)


def test_from_start_is_the_straight_line_bound_from_the_start():
    kink = aomj.load_problem("kink")
    g = kink.cost.from_start(np.array([0.06, 0.25]))
    x = np.array([[0.06, 0.25], [0.36, 0.65], [0.94, 0.25]])
    np.testing.assert_allclose(g(x), [0.0, 0.5, 0.88], atol=1e-12)
    di = aomj.load_problem("double_integrator")  # scale 1/sqrt(2) over the positions only
    gd = di.cost.from_start(np.array([0.0, 0.0, 0.3, -0.2]))
    np.testing.assert_allclose(gd(np.array([[0.3, 0.4, 1.0, 1.0]])), [0.5 / math.sqrt(2)], atol=1e-12)
    assert aomj.load_problem("pendulum").cost.from_start(np.zeros(2)) is None  # a callable heuristic
    # over an angle, the shorter way round
    from aomj.cost import StraightLineHeuristic
    goal = BoxGoal(np.array([0]), np.array([math.pi]), half=np.array([0.1]), wrap=np.array([True]))
    ga = StraightLineHeuristic(goal, np.array([0]), 2.0, False, "a").from_start(np.array([3.0]))
    np.testing.assert_allclose(ga(np.array([[-3.0], [2.0]])), [2.0 * (2 * math.pi - 6.0), 2.0], atol=1e-12)


@pytest.mark.parametrize("name", ["kink", "dubins", "double_integrator"])
def test_from_start_never_exceeds_the_cost_of_reaching_a_state(name):
    """g(x) <= the accumulated cost at the end of every segment of a plan (whose cost replay
    through plain MuJoCo confirms)."""
    p = aomj.load_problem(name)
    r = aomj.plan(p, "ao-rrt", iterations=3000, seed=2, nthread=1)
    assert r.solved
    tr = r.trajectory
    assert aomj.replay(p, tr).cost == pytest.approx(r.cost, rel=1e-9, abs=1e-12)
    g = p.cost.from_start(p.space.project(tr.start_state[None])[0])
    x = p.space.project(tr.states)
    assert (g(x) <= tr.costs + 1e-9).all()
    assert g(x[-1:])[0] > 0.2 * tr.costs[-1]  # not vacuous: a real share of the cost (dubins: 0.26)


def test_quantum_is_declared_or_a_plain_time_costs_timestep():
    """Only a time cost with no terminal cost is known to come in whole timesteps; a declared
    quantum is taken as it is."""
    assert Cost(TimeCost()).quantum(0.02) == 0.02
    assert Cost(TimeCost(), terminal=lambda x: x[:, 0]).quantum(0.02) is None
    assert Cost(SumCost([TimeCost()], [2.0])).quantum(0.02) is None
    assert Cost(PathLengthCost(np.array([0]), np.array([False]))).quantum(0.02) is None
    assert Cost(PathLengthCost(np.array([0]), np.array([False])), declared_quantum=0.005).quantum(0.02) == 0.005
