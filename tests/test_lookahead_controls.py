"""lookahead_controls: a claimed EST candidate gets the control and duration of the
lowest-ranked of its trial rollouts (goal distance plus the reach term), only until the first
path; off by default; a push planned with it replays at the planner's cost."""

from __future__ import annotations

import numpy as np
import pytest

import aomj
from aomj.errors import SettingsError
from aomj.planners import base
from aomj.planners.strategies import EST_STRATEGIES, LookaheadControls
from aomj.propagate import Propagator, chunking_is_exact


def _spy(monkeypatch):
    """Record each trial batch (parents, controls, steps, ranks of its end states) and each
    extension (parents, controls, steps, bound)."""
    trials: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
    used: list[tuple[np.ndarray, np.ndarray, np.ndarray, float]] = []
    roll, extend = base.SearchContext.roll, base.SearchContext.extend
    rank = LookaheadControls.rank
    ranks: list[np.ndarray] = []

    def spy_rank(self, state, x, sites):
        ranks.append(rank(self, state, x, sites))
        return ranks[-1]

    def spy_roll(self, parents, controls, steps, **kw):
        # trials only rank: they may stop early (trial_chunks); they roll as extensions do
        assert kw == {"inexact_chunks": 4, "bound": np.inf, "truncate": False}
        cand = roll(self, parents, controls, steps, **kw)
        trials.append((np.asarray(parents).copy(), controls.copy(), steps.copy(), cand.ok.copy()))
        return cand

    def spy_extend(self, parents, bound, controls=None, steps=None, **kw):
        used.append((np.asarray(parents).copy(), None if controls is None else controls.copy(),
                     None if steps is None else steps.copy(), bound))
        return extend(self, parents, bound, controls, steps, **kw)

    monkeypatch.setattr(base.SearchContext, "roll", spy_roll)
    monkeypatch.setattr(base.SearchContext, "extend", spy_extend)
    monkeypatch.setattr(LookaheadControls, "rank", spy_rank)
    return trials, ranks, used


def test_each_candidate_gets_its_lowest_ranked_trial_until_the_first_path(nudge, monkeypatch):
    """share = 1, tries = 5, alone: before the first path every extension's control and duration
    is that of the lowest-ranked feasible trial from its own source (the first trial from a
    non-root source is its own control, perturbed), and trials really differ in rank; once a
    path bounds the cost, no trials and the planner's own draw."""
    trials, ranks, used = _spy(monkeypatch)
    r = aomj.plan(nudge, "ao-est", iterations=300, seed=1, nthread=1,
                  settings={"strategies": [{"name": "lookahead_controls", "share": 1.0, "tries": 5}]})
    assert r.solved
    k = 5
    before = [u for u in used if not np.isfinite(u[3])]
    after = [u for u in used if np.isfinite(u[3])]
    assert len(trials) == len(before) > 0 and after
    assert all(u[1] is None and u[2] is None for u in after)
    spread = 0
    it = iter(ranks)
    for (tp, tu, ts, tok), (src, u, st, _) in zip(trials, before):
        assert np.array_equal(tp, np.repeat(src, k))
        score = np.full(len(tp), np.inf)
        if tok.any():
            score[tok] = next(it)
        score = score.reshape(len(src), k)
        for i in range(len(src)):
            if np.isfinite(score[i]).any():
                j = i * k + int(np.argmin(score[i]))
                assert np.array_equal(u[i], tu[j]) and st[i] == ts[j]
                spread += np.ptp(score[i][np.isfinite(score[i])]) > 1e-6
    assert spread > len(before)  # the choice mattered: the trials' ranks differ


def test_a_seeded_push_with_it_solves_and_replays(nudge):
    """With goal_tournament's hill climb, a push planned with lookahead_controls replays to the
    goal at the planner's cost (same seed, same tree), on a seed that the hill climb alone
    leaves unsolved in the same iterations."""
    base_settings = {"goal_tournament.share": 0.5}
    settings = {**base_settings, "lookahead_controls.share": 1.0}
    r = aomj.plan(nudge, "ao-est", iterations=150, seed=2, nthread=1, settings=settings)
    assert r.solved
    rep = aomj.replay(nudge, r.trajectory)
    assert rep.reached_goal and rep.obstacle_contacts == 0 and rep.out_of_bounds == 0
    assert rep.cost == pytest.approx(r.cost, rel=1e-9, abs=1e-12)
    again = aomj.plan(nudge, "ao-est", iterations=150, seed=2, nthread=1, settings=settings)
    assert again.cost == r.cost and again.nodes == r.nodes
    assert not aomj.plan(nudge, "ao-est", iterations=150, seed=2, nthread=1, settings=base_settings).solved


def test_off_by_default_and_bad_settings_are_refused():
    names = list(EST_STRATEGIES)
    assert "lookahead_controls" in names and names.index("lookahead_controls") > names.index("energy_tournament")
    r = aomj.plan("pendulum", "ao-est", iterations=5, seed=0, nthread=1)
    assert all(s["name"] != "lookahead_controls" for s in r.settings["strategies"])
    with pytest.raises(SettingsError, match="tries"):
        aomj.plan("pendulum", "ao-est", iterations=5, settings={"lookahead_controls.tries": 0})
    with pytest.raises(SettingsError, match="unbounded"):
        aomj.plan("pendulum", "ao-est", iterations=5, settings={"lookahead_controls.when": "never"})


def test_trials_stop_early_even_where_cutting_a_rollout_is_inexact(shove):
    """On the shove toy (the box may touch the table, so a cut rollout is not exact), rollouts cut
    into 4 parts as trials are stop soon after they hit the table: far fewer MuJoCo steps than
    whole rollouts, the same verdicts, and nearly the same end states where feasible."""
    p = shove
    assert not chunking_is_exact(p.model, p.obstacle_geoms, p.obstacle_pairs)
    rng = np.random.default_rng(0)
    B = 64
    u = p.controls.sample(rng, B)
    u[: B // 2, 2] = -1.0  # half of them press the finger down onto the table
    steps = np.full(B, 30)
    states, costs = np.repeat(p.start_state[None], B, axis=0), np.zeros(B)
    with Propagator(p, nthread=1) as prop:
        whole = prop.propagate(states, costs, u, steps)
        cut = prop.propagate(states, costs, u, steps, inexact_chunks=4)
    assert whole.collided[: B // 2].all() and whole.feasible[B // 2:].mean() > 0.5
    np.testing.assert_array_equal(cut.feasible, whole.feasible)
    assert cut.rollout_steps < 0.8 * whole.rollout_steps
    ok = whole.feasible
    np.testing.assert_allclose(cut.x[ok], whole.x[ok], atol=1e-3)


def test_winning_trials_are_not_rolled_out_again_where_trials_are_exact(nudge, monkeypatch):
    """Whole trials (the nudge's rollouts cannot be cut exactly) roll as the extension would, so
    the planner's extension takes the winner's outcome instead of rolling it again: the same
    tree as rolling it again, fewer rollouts, and the push replays bit for bit. Trials cut into
    parts where cutting is inexact are never offered."""
    settings = {"goal_tournament.share": 0.5, "lookahead_controls.share": 1.0, "lookahead_controls.trial_chunks": 1}
    a = aomj.plan(nudge, "ao-est", iterations=150, seed=2, nthread=1, settings=settings)
    offered: list[int] = []
    monkeypatch.setattr(base.SearchContext, "preroll", lambda self, parents, *args: offered.append(len(parents)))
    b = aomj.plan(nudge, "ao-est", iterations=150, seed=2, nthread=1, settings=settings)
    assert a.solved and b.solved and sum(offered) > 0
    assert (a.cost, a.nodes, a.pruned, a.iterations) == (b.cost, b.nodes, b.pruned, b.iterations)
    np.testing.assert_array_equal(a.trajectory.controls, b.trajectory.controls)
    np.testing.assert_array_equal(a.trajectory.states, b.trajectory.states)
    assert a.extensions == b.extensions - sum(offered) and a.rollout_steps < b.rollout_steps
    rep = aomj.replay(nudge, a.trajectory)
    assert rep.reached_goal and rep.obstacle_contacts == 0 and rep.final_error == 0.0
    assert rep.cost == pytest.approx(a.cost, rel=1e-9, abs=1e-12)
    offered.clear()
    aomj.plan(nudge, "ao-est", iterations=40, seed=2, nthread=1, settings={**settings, "lookahead_controls.trial_chunks": 4})
    assert not offered
