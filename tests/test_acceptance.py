"""The acceptance suite's specs (acceptance/tasks): every name they give exists in its model
and every spec loads, when the public models have been fetched (``python acceptance/fetch.py``;
skipped otherwise). A spec in a problem-file form the installed loader does not read yet is
skipped with the forms it needs. The runner's table is checked on records made up here."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

import aomj

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "acceptance"))

import run as acceptance_run  # noqa: E402
import specs  # noqa: E402

TASKS = specs.task_paths()
FETCHED = all(specs.model_path(p, specs.read(p)).is_file() for p in TASKS)
needs_models = pytest.mark.skipif(not FETCHED, reason="public models not fetched (python acceptance/fetch.py)")

REQUIRED = {"gym_pusher", "dmc_ball_in_cup", "gym_reacher", "dmc_acrobot_swingup", "dmc_cartpole_swingup",
            "dmc_finger_turn_hard", "dmc_point_mass", "dmc_manipulator_bring_ball"}


def test_the_suite_has_its_tasks():
    names = {p.stem for p in TASKS}
    assert len(names) >= 10 and REQUIRED <= names
    for p in TASKS:
        spec = specs.read(p)  # every spec is TOML
        assert spec["name"] == p.stem and spec["model"].startswith("../.cache/")


@needs_models
@pytest.mark.parametrize("path", TASKS, ids=lambda p: p.stem)
def test_every_name_exists_in_its_model(path):
    assert specs.check_names(path) == []


@needs_models
@pytest.mark.parametrize("path", TASKS, ids=lambda p: p.stem)
def test_every_spec_loads(path):
    forms = specs.new_forms(specs.read(path))
    try:
        problem = aomj.load_problem(path)
    except aomj.ProblemError as e:
        if forms:
            pytest.skip(f"needs {', '.join(forms)} ({e})")
        raise
    assert problem.name == path.stem
    assert not problem.goal.contains(problem.start_x, problem.start_sites())


@needs_models
def test_the_names_check_finds_a_wrong_name(tmp_path):
    src = ROOT / "acceptance" / "tasks" / "gym_pusher.toml"
    text = src.read_text().replace('"body:goal"', '"body:gaol"').replace('names = ["table"]', 'names = ["tabel"]')
    text = text.replace('model = "../.cache/', f'model = "{ROOT}/acceptance/.cache/')
    bad_spec = tmp_path / "gym_pusher.toml"
    bad_spec.write_text(text)
    bad = specs.check_names(bad_spec)
    assert len(bad) == 2
    assert "goal.target: no body 'gaol'" in bad[0] and "goal" in bad[0].split("valid:")[1]
    assert "obstacles.pairs[0].b.names: no geom 'tabel'" in bad[1] and "table" in bad[1]


def test_new_forms_are_told_apart():
    assert specs.new_forms({"goal": {"type": "box"}, "start": {"qpos": [0.0]}}) == []
    assert specs.new_forms({"goal": {"type": "any", "of": [{"type": "state"}]}, "start": {"qpos": {"a": 1.0}},
                            "obstacles": {"pairs": []}, "cost": {"entity": "body:b"}}) == [
        "goal.type = 'any'", "goal.of[0].type = 'state'", "[start] by name", "obstacles.pairs", "cost.entity"]


def test_table_counts_only_verified_runs():
    def rec(seed, verified, solved=True, first=1.0, c10=2.0, c60=1.5):
        return {"task": "t", "planner": "ao-rrt", "seed": seed, "time": 60.0, "solved": solved, "verified": verified,
                "time_to_first": first if solved else None,
                "cost_at": {"10": c10 if solved else None, "60": c60 if solved else None}}

    records = [rec(0, True, first=1.0, c10=3.0, c60=2.0), rec(1, True, first=3.0, c10=None, c60=1.0),
               rec(2, False), rec(3, False, solved=False),
               {"task": "u", "error": "u.toml: [goal.type] unknown type 'position'"}]
    md = acceptance_run.table(records, [10.0, 60.0])
    row = next(line for line in md.splitlines() if line.startswith("| t |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[2] == "2/4 (1 solved but NOT verified)"
    assert cells[3] == "2"  # the median of 1 and 3
    assert cells[4] == "3 (1/4)" and cells[5] == "1.5 (2/4)"
    assert "| u | - | does not load: u.toml: [goal.type] unknown type 'position'" in md
    json.dumps(records)
