"""The README's worked examples run as written: the slider problem file and a user planner."""

from __future__ import annotations

import re
from pathlib import Path

import aomj

ROOT = Path(__file__).resolve().parent.parent


def test_readme_shows_the_slider_spec_verbatim():
    readme = (ROOT / "README.md").read_text()
    spec = (ROOT / "examples" / "slider.toml").read_text()
    block = re.search(r"```toml\n(.*?)```", readme, re.S).group(1)
    # the README shows the file without its first comment lines (how to run it)
    lines = spec.splitlines()
    while lines[0].startswith("#"):
        lines.pop(0)
    assert block.strip() == "\n".join(lines).strip()


def test_slider_example_plans_and_replays():
    problem = aomj.load_problem(ROOT / "examples" / "slider.toml")
    result = aomj.plan(problem, "ao-rrt", iterations=1500, seed=0)
    assert result.solved
    rep = aomj.replay(problem, result.trajectory)
    assert rep.reached_goal and rep.obstacle_contacts == 0
    assert abs(rep.cost - result.cost) < 1e-9
    # the block cannot do better than bang-bang at 1 m/s^2 with |v| <= 1 m/s over ~1 m
    assert result.cost >= 1.8


def _python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), re.S)


def test_readme_python_example_runs_as_written(tmp_path, monkeypatch):
    block = _python_blocks()[0]
    assert "aomj.plan(" in block and "aomj.replay(" in block
    monkeypatch.chdir(tmp_path)  # it saves pendulum.json in the working directory
    ns: dict = {}
    exec(compile(block, "README.md (Python)", "exec"), ns)  # its own asserts: goal reached, no contact, cost
    assert ns["result"].solved
    saved = aomj.Trajectory.load(tmp_path / "pendulum.json")
    assert abs(saved.cost - ns["result"].cost) < 1e-12


def test_user_feasible_planner_from_readme_runs_as_written():
    from aomj.planners import registry

    (block,) = [b for b in _python_blocks() if "register_feasible(" in b]
    ns: dict = {}
    try:
        exec(compile(block, "README.md (your own feasible planner)", "exec"), ns)
    finally:
        registry._REGISTRY.pop("ao-random", None)
    result = ns["result"]
    assert result.iterations == 2000
    assert result.nodes > 50
    hist = [c for _, _, c in result.history]
    assert hist == sorted(hist, reverse=True)
