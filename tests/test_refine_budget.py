"""The adaptive refinement budget (aomj.planners.refine.RefineBudget, the AO-x
``refine_budget`` setting): a round runs while refinement's recent cost gain per extension is at
least the search's, within the floor and the cap; under the planner every round that ran past
the floor had the better rate, the budget is counted (same seed, same tree), and the plan
replays to the goal at its cost."""

from __future__ import annotations

import math

import numpy as np
import pytest

import aomj
from aomj.errors import SettingsError
from aomj.planners import ao
from aomj.planners.refine import RefineBudget, Refiner


def test_rates_are_gain_per_extension_over_the_recent_window():
    b = RefineBudget(share=1.0, floor=0.0, window=2)
    assert b.search_rate(100) == 0.0 and b.refine_rate() == math.inf
    b.search_improved(math.inf, 100)  # the first path: no gain, only a mark
    assert b.search_rate(300) == 0.0
    b.search_improved(0.3, 400)  # 0.3 over the 300 since the first path
    assert b.search_rate(400) == pytest.approx(0.3 / 300)
    assert b.search_rate(700) == pytest.approx(0.3 / 600)  # dry for 300 more
    b.search_improved(0.1, 500)
    b.search_improved(0.05, 900)  # the window keeps the last two
    assert b.search_rate(900) == pytest.approx(0.15 / 500)
    b.round_done(0.0, 50)
    b.round_done(0.02, 150)
    assert b.refine_rate() == pytest.approx(0.02 / 200)
    b.round_done(0.0, 100)
    assert b.refine_rate() == pytest.approx(0.02 / 250)


def test_a_round_runs_while_refinement_pays_more_per_extension_within_floor_and_cap():
    b = RefineBudget(share=0.5, floor=0.1, window=4)
    b.search_improved(math.inf, 0)
    b.search_improved(0.1, 1000)  # the search: 1e-4 a extension
    assert b.allows(1000, 0)  # no round yet: tried
    b.round_done(0.0, 100)  # a round that found nothing: rate 0
    assert b.allows(1000, 100)  # within the floor (100 <= 0.1 * 1100)
    assert not b.allows(1000, 200)  # past it, and worse than the search
    b.round_done(0.1, 100)  # now 0.1 / 200 = 5e-4 a extension
    assert b.allows(1000, 200)
    assert not b.allows(1000, 1001)  # never past the cap
    # the search going dry lowers its rate until refinement's failing rounds beat it
    for _ in range(4):
        b.round_done(0.0, 100)
    assert b.refine_rate() == 0.0 and not b.allows(1000, 200)
    b.search_improved(0.01, 2000)  # a new path from the search: one round on it, whatever the rates
    assert b.allows(2000, 300) and not b.allows(2000, 2001)
    b.round_done(0.0, 100)
    assert not b.allows(2000, 300)
    fixed = RefineBudget(share=0.5, floor=0.1, adaptive=False)
    fixed.round_done(0.0, 100)
    assert fixed.allows(1000, 200) and fixed.allows(1000, 1000) and not fixed.allows(1000, 1001)


class BudgetSpy:
    """Records, for every round the planner ran, the rates and shares the budget saw then."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch) -> None:
        self.rounds: list[tuple[float, float, float, float, bool, bool]] = []
        self.improved = 0
        round_ = Refiner.round
        spy = self

        def wrapped(refiner: Refiner, path: np.ndarray, bound: float) -> np.ndarray:
            planner = spy.planner
            b = planner.refine_budget
            search = planner._search_extensions()
            ref = refiner.extensions
            spy.rounds.append((b.refine_rate(), b.search_rate(search), ref / max(1, search + ref), b.floor,
                               b._fresh, planner.refine_due > 0))
            rows = round_(refiner, path, bound)
            spy.improved += bool(len(rows))
            return rows

        setup = ao.MetaPlanner.setup

        def keep(planner: ao.MetaPlanner) -> None:
            setup(planner)
            spy.planner = planner

        monkeypatch.setattr(Refiner, "round", wrapped)
        monkeypatch.setattr(ao.MetaPlanner, "setup", keep)


def test_a_wait_holds_every_round_until_the_search_spent_that_multiple_of_its_first_path():
    b = RefineBudget(share=0.5, floor=0.5, wait=8.0)
    assert not b.allows(100, 0)  # no path yet
    b.search_improved(math.inf, 500)  # the first path after 500 of the search's extensions
    assert not b.allows(500, 0) and not b.allows(3999, 0)  # a new path, but the wait holds it
    assert b.allows(4000, 0)
    assert RefineBudget(share=0.5, floor=0.5).allows(0, 0)  # without a wait: the first round at once


def test_under_the_planner_a_wait_leaves_the_tree_unrefined_until_it_ends(monkeypatch):
    """kink's file waits 8x its first path's extensions: no round runs before that."""
    seen: list[tuple[int, int]] = []
    real = ao.MetaPlanner._refine

    def spy(self):
        seen.append((self._search_extensions(), self.refine_budget._first))
        return real(self)

    monkeypatch.setattr(ao.MetaPlanner, "_refine", spy)
    r = aomj.plan("kink", "ao-rrt", iterations=1500, seed=2, nthread=1)
    assert r.settings["refine_wait"] == 8 and r.solved and seen
    assert all(ext >= 8 * first for ext, first in seen)


def test_under_the_planner_rounds_past_the_floor_have_the_better_rate_and_a_seed_keeps_its_tree(monkeypatch):
    p = aomj.load_problem("pendulum")
    spy = BudgetSpy(monkeypatch)
    # the budget's own floor and patience, and the local changes alone (the pendulum's file
    # raises both, repairs every round and drops a phase in half of them)
    on = {"refine": True, "refine_floor": 0.05, "refine_patience": 4, "refine_repair": 0.0, "refine_drop": 0.0}
    a = aomj.plan(p, "ao-rrt", iterations=4000, seed=0, nthread=1, settings=on)
    assert a.settings["refine_budget"] == "adaptive"
    past = [r for r in spy.rounds if r[2] > r[3] and not r[4]]  # a new path's first round runs whatever the rates
    assert spy.improved > 0 and past  # rounds ran, found cheaper paths, and some ran on their rate
    assert all(rr >= sr for rr, sr, *_ in past)
    assert all(due for *_, due in spy.rounds)
    n = len(spy.rounds)
    b = aomj.plan(p, "ao-rrt", iterations=4000, seed=0, nthread=1, settings=on)
    assert len(spy.rounds) == 2 * n and b.cost == a.cost
    assert [(i, c) for _, i, c in a.history] == [(i, c) for _, i, c in b.history]
    check = aomj.replay(p, a.trajectory)
    assert check.reached_goal and check.obstacle_contacts == 0 and abs(check.cost - a.cost) <= 1e-9


def test_the_adaptive_budget_runs_fewer_rounds_than_the_share_where_they_do_not_pay(monkeypatch):
    """On kink most rounds of local changes past the first find nothing: the adaptive budget
    stops them at the floor, where the fixed share runs them up to it (the budget's own floor,
    no taut rounds: kink's file raises the one and turns on the other)."""
    p = aomj.load_problem("kink")
    spy = BudgetSpy(monkeypatch)
    settings = {"refine": True, "refine_patience": 50, "refine_share": 0.5, "refine_floor": 0.05, "refine_taut": 0.0}
    aomj.plan(p, "ao-rrt", iterations=1500, seed=0, nthread=1, settings=settings)
    adaptive = len(spy.rounds)
    aomj.plan(p, "ao-rrt", iterations=1500, seed=0, nthread=1, settings=dict(settings, refine_budget="share"))
    fixed = len(spy.rounds) - adaptive
    assert 0 < adaptive < fixed


def test_a_bad_budget_is_one_clear_error_naming_the_choices():
    with pytest.raises(SettingsError, match=r"refine_budget.*'adaptive', 'share'"):
        aomj.plan("kink", "ao-rrt", iterations=1, seed=0, settings={"refine": True, "refine_budget": "greedy"})
    with pytest.raises(SettingsError, match="refine_floor"):
        aomj.plan("kink", "ao-rrt", iterations=1, seed=0, settings={"refine": True, "refine_floor": 2.0})


def test_the_problem_files_turn_refinement_on_where_it_pays():
    """The pendulum's, the double integrator's and dubins' files for AO-RRT, the pendulum's and
    the double integrator's for AO-EST too, kink's and box's for both (with taut rounds);
    elsewhere off."""
    on = {(n, pl): aomj.plan(n, pl, iterations=1, seed=0, nthread=1).settings["refine"]
          for n in ("pendulum", "double_integrator", "dubins", "kink", "box", "bugtrap")
          for pl in ("ao-rrt", "ao-est")}
    assert on == {("pendulum", "ao-rrt"): True, ("pendulum", "ao-est"): True,
                  ("double_integrator", "ao-rrt"): True, ("double_integrator", "ao-est"): True,
                  ("dubins", "ao-rrt"): True, ("dubins", "ao-est"): False,
                  ("kink", "ao-rrt"): True, ("kink", "ao-est"): True,
                  ("box", "ao-rrt"): True, ("box", "ao-est"): True,
                  ("bugtrap", "ao-rrt"): False, ("bugtrap", "ao-est"): False}


def test_refine_pairs_gives_both_runs_the_same_charged_extensions():
    """scripts/refine_pairs.py: a run stops once its charged extensions reach the budget (one
    call past it at most), off charges refinement nothing, and a seed gives the same cost."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parent.parent / "scripts" / "refine_pairs.py"
    spec = importlib.util.spec_from_file_location("refine_pairs", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    p = aomj.load_problem("double_integrator")
    seen: list[int] = []
    charged = mod.charged

    def spy(runner):
        n = charged(runner)
        seen.append(n)
        return n

    mod.charged = spy
    off = mod.run(p, "ao-rrt", 0, 3000, {"refine": "false"})
    assert off[1] == 0.0 and off[2] == 0 and 3000 <= seen[-1] < 3000 + 256
    on = mod.run(p, "ao-rrt", 0, 3000, {"refine": "true", "refine_share": "0.25"})
    assert on[2] > 0 and 0 < on[1] <= 0.5 and seen[-2] >= 3000
    assert mod.run(p, "ao-rrt", 0, 3000, {"refine": "true", "refine_share": "0.25"})[:4] == on[:4]
