"""The README's worked examples run as written: the slider problem file and a user planner."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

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


def test_user_feasible_planner_from_readme():
    from dataclasses import dataclass

    from aomj.planners import FeasiblePlanner, register_feasible

    @dataclass
    class RandomTreeSettings:
        candidates: int = 4

    class RandomTree(FeasiblePlanner):
        Settings = RandomTreeSettings

        def iterate(self, bound):
            ctx = self.ctx
            src = ctx.rng.integers(len(ctx.tree), size=self.settings.candidates)
            cand = ctx.extend(src, bound)
            return ctx.insert(cand, np.flatnonzero(cand.ok)[:1])

    register_feasible("ao-random-test", RandomTree, "AO-x over a random tree")
    result = aomj.plan(aomj.load_problem(ROOT / "examples" / "slider.toml"), "ao-random-test",
                       iterations=800, seed=0)
    assert result.nodes > 50
    assert result.iterations == 800
    hist = [c for _, _, c in result.history]
    assert hist == sorted(hist, reverse=True)
