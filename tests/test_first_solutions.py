"""First solutions on the swing-ups and the quadrotor: the problem files' AO-EST tables (the
bundled acrobot's and cartpole's energy_tournament, the quadrotor's lookahead_controls, the
inverted double pendulum's goal_tournament under energy_tournament) find a path that replays
to the goal at the planner's cost, sooner than the same seed without them; and
scripts/first_solution.py holds an iteration budget."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

import aomj

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "scripts"))

import first_solution  # noqa: E402

IDP = ROOT / "acceptance" / "tasks" / "gym_inverted_double_pendulum_swingup.toml"
IDP_MODEL = ROOT / "acceptance" / ".cache" / "gymnasium" / "assets" / "inverted_double_pendulum.xml"


def _first(problem: aomj.Problem, seed: int, iterations: int, settings: dict | None = None) -> aomj.PlanResult:
    found: list[int] = []
    return aomj.plan(problem, "ao-est", iterations=iterations, seed=seed, nthread=1, settings=settings or {},
                     on_improve=lambda t, i, c: found.append(i), stop=lambda: bool(found))


def _assert_replays(p: aomj.Problem, r: aomj.PlanResult) -> None:
    assert r.solved and r.trajectory is not None
    rep = aomj.replay(p, r.trajectory)
    assert rep.reached_goal and rep.obstacle_contacts == 0 and rep.out_of_bounds == 0
    assert rep.cost == pytest.approx(r.cost, rel=1e-9, abs=1e-12)


def _names(r: aomj.PlanResult) -> list[str]:
    return [s["name"] for s in r.settings["strategies"]]


@pytest.mark.parametrize("name, seed, budget", [("cartpole", 1, 80), ("acrobot", 0, 160)])
def test_the_swing_up_files_rank_by_energy_and_find_a_path_early(name, seed, budget):
    """The file turns energy_tournament on for AO-EST; its first path comes within the budget
    and replays; the planner's defaults alone, on the same seed, have none by then."""
    p = aomj.load_problem(name)
    r = _first(p, seed, budget)
    assert "energy_tournament" in _names(r)
    _assert_replays(p, r)
    off = _first(p, seed, budget, {"energy_tournament": "off"})
    assert "energy_tournament" not in _names(off) and not off.solved


def test_the_quadrotors_file_looks_ahead_and_flies_through_the_window_early():
    p = aomj.load_problem("quadrotor")
    r = _first(p, 4, 400)
    assert "lookahead_controls" in _names(r)
    assert next(s for s in r.settings["strategies"] if s["name"] == "lookahead_controls")["share"] == 0.25
    _assert_replays(p, r)
    assert not _first(p, 4, 400, {"lookahead_controls": "off"}).solved


@pytest.mark.skipif(not IDP_MODEL.is_file(), reason="public models not fetched (python acceptance/fetch.py)")
def test_the_inverted_double_pendulums_file_ranks_by_goal_distance_under_energy():
    """Both poles up: the file's goal_tournament under energy_tournament finds a path within 200
    iterations and it replays; energy_tournament alone, the same seed, has none by then."""
    p = aomj.load_problem(IDP)
    r = _first(p, 1, 200)
    assert {"goal_tournament", "energy_tournament"} <= set(_names(r))
    _assert_replays(p, r)
    alone = _first(p, 1, 200, {"goal_tournament": "off"})
    assert "goal_tournament" not in _names(alone) and "energy_tournament" in _names(alone)
    assert not alone.solved


def test_first_solution_holds_an_iteration_budget(tmp_path, capsys):
    """--iterations ends a run there (unsolved here), whatever --time allows; without it the
    same run goes on to its replay-verified first path."""
    out = tmp_path / "runs.jsonl"
    first_solution.main(["--problems", "pendulum", "--planners", "ao-est", "--seeds", "1", "--time", "20",
                         "--iterations", "16", "--variant", "off:", "--json", str(out)])
    rec = json.loads(out.read_text())
    assert rec["iterations"] == 16 and not rec["solved"]
    assert "| pendulum | ao-est | off | 0/1 |" in capsys.readouterr().out
    first_solution.main(["--problems", "pendulum", "--planners", "ao-est", "--seeds", "1", "--time", "20",
                         "--variant", "off:", "--json", str(out)])
    rec = json.loads(out.read_text())
    assert rec["verified"] and rec["iteration"] > 16 and rec["iterations"] == rec["iteration"]
    assert rec["steps"] == rec["rollout_steps"] > 0 and rec["extensions"] >= rec["iterations"]
    assert f"| {rec['steps']:.4g} |" in capsys.readouterr().out.splitlines()[-1]
