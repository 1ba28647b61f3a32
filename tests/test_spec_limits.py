"""Soft joint limits: a range MuJoCo enforces bounds sampling, not feasibility, so an arm that
starts at its limit extends freely (tests/models/limit_arm.xml: the shoulder starts at 0, the
lower end of its range [0, 2.5]); an explicit bound, or a range MuJoCo does not enforce, is a
feasibility bound as before."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import aomj

MODELS = Path(__file__).resolve().parent / "models"
SPEC = (MODELS / "limit_arm.toml").read_text()


def variant(tmp_path: Path, spec: str = SPEC, xml_edit: tuple[str, str] = ("", "")) -> aomj.Problem:
    (tmp_path / "limit_arm.xml").write_text((MODELS / "limit_arm.xml").read_text().replace(*xml_edit))
    (tmp_path / "p.toml").write_text(spec)
    return aomj.load_problem(tmp_path / "p.toml")


def extend_from_start(p: aomj.Problem, n: int = 256):
    rng = np.random.default_rng(0)
    with aomj.Propagator(p, nthread=1) as prop:
        return prop.propagate(np.tile(p.start_state, (n, 1)), np.zeros(n), p.controls.sample(rng, n),
                              p.controls.sample_steps(rng, n), record=True)


def test_an_arm_at_its_limit_extends_freely():
    p = aomj.load_problem(MODELS / "limit_arm.toml")
    np.testing.assert_array_equal(p.space.lower[:2], [0.0, -2.5])  # the sampling box is the range
    np.testing.assert_array_equal(p.space.upper[:2], [2.5, 2.5])
    ext = extend_from_start(p)
    assert ext.feasible.all()
    assert ext.path[:, :, 0].min() < 0.0  # MuJoCo's soft limit let the shoulder past 0
    assert ext.path[:, :, 0].min() > -0.05  # and held it near the range


def test_an_explicit_bound_is_a_feasibility_bound(tmp_path):
    p = variant(tmp_path, SPEC.replace('"shoulder.vel" = [-10.0, 10.0]', 'shoulder = [0.0, 2.5]\n"shoulder.vel" = [-10.0, 10.0]'))
    ext = extend_from_start(p)
    assert ext.out_of_bounds.mean() > 0.2  # pushed into the limit, past the bound


def test_a_range_mujoco_does_not_enforce_is_a_feasibility_bound(tmp_path):
    p = variant(tmp_path, xml_edit=('integrator="implicitfast"/>', 'integrator="implicitfast"><flag limit="disable"/></option>'))
    ext = extend_from_start(p)
    assert ext.out_of_bounds.mean() > 0.2 and ext.path[:, :, 0].min() < -0.1


@pytest.mark.parametrize("planner", ["ao-rrt", "ao-est"])
def test_plan_from_the_limit_replays(planner):
    p = aomj.load_problem(MODELS / "limit_arm.toml")
    r = aomj.plan(p, planner, iterations=800, seed=0, nthread=1)
    assert r.solved
    rep = aomj.replay(p, r.trajectory)
    assert rep.reached_goal and rep.out_of_bounds == 0 and abs(rep.cost - r.cost) < 1e-9
