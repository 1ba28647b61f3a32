"""AO-RRT and AO-EST: seeded, small budgets; every answer is checked by replaying it."""

from __future__ import annotations

import numpy as np
import pytest

import aomj
from aomj.events import NewBest, NodesPruned
from aomj.errors import PlannerError, SettingsError

BUDGET = {("pendulum", "ao-rrt"): 6000, ("pendulum", "ao-est"): 3000,
          ("kink", "ao-rrt"): 1500, ("kink", "ao-est"): 6000}


def _assert_replays(p, r) -> None:
    """The result is solved, and its trajectory, replayed from the start through plain MuJoCo,
    reaches the goal without touching an obstacle or leaving the bounds, at the planner's cost."""
    assert r.solved
    rep = aomj.replay(p, r.trajectory)
    assert rep.reached_goal
    assert rep.obstacle_contacts == 0 and rep.out_of_bounds == 0
    assert rep.cost == pytest.approx(r.cost, rel=1e-9, abs=1e-12)


@pytest.fixture(scope="module")
def problems():
    return {n: aomj.load_problem(n) for n in ("pendulum", "kink")}


@pytest.mark.parametrize("name,planner", sorted(BUDGET))
def test_solves_and_replays(problems, name, planner):
    p = problems[name]
    pruned_uids: set[int] = set()
    best_uids: list[np.ndarray] = []

    def listen(ev):
        if isinstance(ev, NodesPruned):
            pruned_uids.update(ev.uids.tolist())
        elif isinstance(ev, NewBest):
            best_uids.append(ev.uids)
            # nothing on the new best path was pruned before it was found
            assert not pruned_uids.intersection(ev.uids.tolist())

    r = aomj.plan(p, planner, iterations=BUDGET[(name, planner)], seed=1, nthread=1, listeners=[listen])
    assert r.solved, (name, planner)
    _assert_replays(p, r)
    costs = [c for _, _, c in r.history]
    assert costs == sorted(costs, reverse=True) and len(set(costs)) == len(costs)
    assert r.cost == costs[-1]
    assert r.time_to_first == r.history[0][0]
    # the best path's nodes outlive every later pruning
    assert not pruned_uids.intersection(best_uids[-1].tolist())
    assert r.iterations == BUDGET[(name, planner)]
    assert r.rollout_steps > 0 and r.extensions >= r.iterations
    if p.obstacle_geoms.size:
        assert r.collided > 0  # kink: some candidates hit the walls and were rejected


def test_cost_falls_with_more_iterations(problems):
    p = problems["kink"]
    short = aomj.plan(p, "ao-rrt", iterations=400, seed=3, nthread=1)
    long = aomj.plan(p, "ao-rrt", iterations=10000, seed=3, nthread=1)
    assert long.cost <= short.cost
    assert long.cost < 1.0  # the first homotopy found is ~1.3; the corridor's optimum is 0.853


def _run(p, planner, seed, iterations):
    from aomj.events import ExtensionsAdded

    xs = []
    r = aomj.plan(p, planner, iterations=iterations, seed=seed,
                  listeners=[lambda ev: xs.append(ev.x.copy()) if isinstance(ev, ExtensionsAdded) else None])
    return r, np.concatenate(xs)


def test_same_seed_same_tree(problems):
    p = problems["pendulum"]
    a, ta = _run(p, "ao-rrt", 7, 800)
    b, tb = _run(p, "ao-rrt", 7, 800)
    c, tc = _run(p, "ao-rrt", 8, 800)
    np.testing.assert_array_equal(ta, tb)
    assert a.nodes == b.nodes and a.cost == b.cost
    assert [(i, x) for _, i, x in a.history] == [(i, x) for _, i, x in b.history]
    assert ta.shape != tc.shape or not np.array_equal(ta, tc)


def test_explicit_generator(problems):
    p = problems["kink"]
    a = aomj.plan(p, "ao-est", iterations=300, rng=np.random.default_rng(5))
    b = aomj.plan(p, "ao-est", iterations=300, rng=np.random.default_rng(5))
    assert a.nodes == b.nodes and a.cost == b.cost


def test_epsilon_bounded_suboptimal_converges_with_heuristic(problems):
    # with a huge epsilon the next bound falls below the admissible h(start): provably done
    p = problems["kink"]
    r = aomj.plan(p, "ao-rrt", iterations=20000, seed=0, nthread=1, settings={"epsilon": 10.0})
    assert r.solved and r.stop_reason == "converged"
    assert len(r.history) == 1


@pytest.mark.parametrize("planner", ["ao-rrt", "ao-est"])
def test_the_bound_drops_a_cost_quantum_below_the_best(problems, planner):
    """Where every path costs a whole multiple of the problem's cost quantum q, each new best
    sets the bound 0.99 q below it, and the plan still replays at its cost; quantum = false is
    the paper's bound, the best cost itself."""
    from aomj.events import BoundChanged, NewBest, NodesPruned

    p = problems["kink"]
    q = p.cost_quantum
    for quantum, below in ((True, 0.99 * q), (False, 0.0)):
        evs: list = []
        r = aomj.plan(p, planner, iterations=1500, seed=2, nthread=1, listeners=[evs.append],
                      settings={"quantum": quantum})
        _assert_replays(p, r)
        bests = [e.cost for e in evs if isinstance(e, NewBest)]
        bounds = [e.bound for e in evs if isinstance(e, BoundChanged)]
        assert len(bests) > 2 and bounds == pytest.approx([b - below for b in bests], abs=1e-12)
        assert r.settings["quantum"] is quantum
        if quantum:
            assert any(isinstance(e, NodesPruned) for e in evs)


def test_on_improve_and_time_budget(problems):
    seen = []
    r = aomj.plan(problems["kink"], "ao-rrt", time_limit=0.5, seed=0, on_improve=lambda t, i, c: seen.append(c))
    assert r.stop_reason == "time" and 0.5 <= r.wall_time < 2.0
    assert seen == [c for _, _, c in r.history]


def test_settings_are_typed(problems):
    with pytest.raises(SettingsError, match="valid: .*goal_bias"):
        aomj.plan(problems["kink"], "ao-rrt", iterations=10, settings={"goal_bais": 0.2})
    with pytest.raises(SettingsError, match="expects int"):
        aomj.plan(problems["kink"], "ao-rrt", iterations=10, settings={"batch": "many"})
    with pytest.raises(SettingsError, match="in \\[0, 1\\]"):
        aomj.plan(problems["kink"], "ao-rrt", iterations=10, settings={"goal_bias": 2})
    r = aomj.plan(problems["kink"], "ao-est", iterations=10, settings={"grid_size": "0.05"})
    assert r.settings["grid_size"] == 0.05
    with pytest.raises(PlannerError, match="valid: .*ao-est"):
        aomj.plan(problems["kink"], "ao-xyz", iterations=10)
    with pytest.raises(PlannerError, match="budget"):
        aomj.plan(problems["kink"], "ao-rrt")


def test_sequential_and_batched_rrt_both_solve(problems):
    for batch in (1, 8):
        r = aomj.plan(problems["kink"], "ao-rrt", iterations=1200, seed=2, nthread=1, settings={"batch": batch})
        assert r.solved
        assert aomj.replay(problems["kink"], r.trajectory).reached_goal


def test_max_nodes_caps_the_tree_and_keeps_the_best_path(problems):
    p = problems["pendulum"]  # no heuristic: pruning alone lets the tree grow
    seen = []
    pruned: set[int] = set()
    best: list[np.ndarray] = []

    def listen(ev):
        from aomj.events import ExtensionsAdded

        if isinstance(ev, ExtensionsAdded):
            seen.append(len(ev.uids))
        elif isinstance(ev, NodesPruned):
            pruned.update(ev.uids.tolist())
        elif isinstance(ev, NewBest):
            best.append(ev.uids)

    r = aomj.plan(p, "ao-rrt", iterations=4000, seed=1, nthread=1, settings={"max_nodes": 400}, listeners=[listen])
    assert sum(seen) > 1000  # far more nodes were added than the cap allows
    assert r.nodes <= 400 + 4 * 10  # at most one batch over the cap
    if best:
        assert not pruned.intersection(best[-1].tolist())
        assert aomj.replay(p, r.trajectory).reached_goal
    with pytest.raises(SettingsError, match="max_nodes"):
        aomj.plan(p, "ao-rrt", iterations=10, settings={"max_nodes": 3})


@pytest.mark.parametrize("planner", ["ao-est", "ao-rrt"])
def test_truncated_extensions_replay_exactly(problems, planner):
    """truncate=true keeps the valid prefix of colliding extensions (counted as truncated, and
    feasible): the plan still replays with no contact and costs what the planner said."""
    p = problems["kink"]
    r = aomj.plan(p, planner, iterations=3000, seed=1, nthread=1, settings={"truncate": True})
    assert r.solved and r.truncated > 0 and r.to_json()["truncated"] == r.truncated
    _assert_replays(p, r)
    assert aomj.plan(p, planner, iterations=300, seed=1, nthread=1).truncated == 0  # off by default


def test_race_picks_draws_without_replacement_by_weight():
    """picks > 1: each iteration's winners are drawn without replacement with probability
    proportional to the weights (inclusion frequencies match the exact sequential draw), never
    an infeasible candidate; a row with fewer feasible candidates than picks keeps them all, and
    a row that reached the goal keeps only its cheapest goal candidate."""
    from itertools import permutations

    from aomj.planners.est import race_picks

    rng = np.random.default_rng(0)
    w1 = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    ok1 = np.array([True, True, True, True, False])  # the heaviest one is infeasible
    m, n, k = 40000, len(w1), 2
    ok, w = np.tile(ok1, (m, 1)), np.tile(w1, (m, 1))
    none = np.zeros((m, n), dtype=bool)
    idx = race_picks(rng, ok, w, none, np.zeros((m, n)), k)
    assert len(idx) == k * m
    rows, cols = np.divmod(idx, n)
    np.testing.assert_array_equal(np.bincount(rows, minlength=m), np.full(m, k))  # two distinct a row
    assert len(np.unique(idx)) == len(idx) and ok1[cols].all()
    # exact inclusion probabilities of k draws in a row, each proportional to the remaining weights
    live = np.flatnonzero(ok1)
    incl = np.zeros(n)
    for seq in permutations(live.tolist(), k):
        p_seq, left = 1.0, w1[live].sum()
        for j in seq:
            p_seq *= w1[j] / left
            left -= w1[j]
        incl[list(seq)] += p_seq
    freq = np.bincount(cols, minlength=n) / m
    np.testing.assert_allclose(freq, incl, atol=4 * np.sqrt(0.25 / m))
    assert freq[3] > freq[0] * 2  # the weights matter (4 against 1)
    # few feasible candidates: all kept; a goal row: its cheapest goal candidate alone
    ok2 = np.array([[True, False, False, False, False], [True, True, True, True, True], [False] * 5])
    goal = np.array([[False] * 5, [False, True, False, True, False], [False] * 5])
    cost = np.array([[0.0] * 5, [0.0, 0.7, 0.1, 0.5, 0.2], [0.0] * 5])
    got = race_picks(rng, ok2, np.ones((3, 5)), goal, cost, 3)
    np.testing.assert_array_equal(got, [0, 5 + 3])


def test_est_picks_keeps_several_candidates_an_iteration(problems, monkeypatch):
    """picks = 3: an iteration keeps up to three of its feasible, under-bound candidates, and
    sometimes more than one; the plan replays exactly; picks must be positive."""
    from aomj.planners import base
    from aomj.planners.est import ESTSettings

    p = problems["kink"]
    candidates = ESTSettings().candidates  # an iteration's candidates are consecutive
    kept: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []  # (iteration of each kept one, ok of all, kept)
    insert = base.SearchContext.insert

    def spy_insert(self, cand, which):
        kept.append((np.asarray(which) // candidates, cand.ok.copy(), np.asarray(which).copy()))
        return insert(self, cand, which)

    monkeypatch.setattr(base.SearchContext, "insert", spy_insert)
    r = aomj.plan(p, "ao-est", iterations=1600, seed=3, nthread=1, settings={"picks": 3, "split_edges": 0.0})
    per_iteration = np.concatenate([np.bincount(it) for it, _, _ in kept if len(it)])
    assert per_iteration.max() == 3 and (per_iteration > 1).mean() > 0.2
    for _, ok, which in kept:
        assert ok[which].all() and len(np.unique(which)) == len(which)
    assert r.nodes + r.pruned > r.iterations + 1  # more nodes than iterations: one pick each could not do that
    _assert_replays(p, r)
    with pytest.raises(SettingsError, match="picks"):
        aomj.plan(p, "ao-est", iterations=10, settings={"picks": 0})


def test_est_recounts_in_slices_give_the_same_tree(problems, monkeypatch):
    """A large tree's cells are keyed in slices of rows (to bound the recount's memory): with
    slices of 7 rows every recount and insertion is sliced, and the tree is the same."""
    from aomj.planners import est

    def run():
        return aomj.plan(problems["kink"], "ao-est", iterations=800, seed=2, nthread=1)

    whole = run()
    monkeypatch.setattr(est, "_KEY_ROWS", 7)
    sliced = run()
    assert whole.solved and len(whole.history) > 1 and whole.pruned > 0
    assert [h[1:] for h in whole.history] == [h[1:] for h in sliced.history]
    assert (whole.nodes, whole.pruned, whole.rollout_steps) == (sliced.nodes, sliced.pruned, sliced.rollout_steps)


def test_est_cost_axis_f_is_the_cost_axis_where_h_is_zero(problems, monkeypatch):
    """cost_axis = "f" counts cells over (x, c + h) scaled from the root's c + h to the bound:
    with h = 0 that is the paper's (x, c / bound), so the two give the same tree."""
    from aomj.planners import base

    monkeypatch.setattr(base.SearchContext, "heuristic", lambda self, x, sites: np.zeros(len(x)))
    runs = [aomj.plan(problems["kink"], "ao-est", iterations=1200, seed=4, nthread=1, settings={"cost_axis": a})
            for a in ("cost", "f")]
    assert runs[0].solved and len(runs[0].history) > 1
    assert [h[1:] for h in runs[0].history] == [h[1:] for h in runs[1].history]
    assert (runs[0].nodes, runs[0].pruned) == (runs[1].nodes, runs[1].pruned)


def test_est_cost_axis_f_scales_c_plus_h_into_the_unit_interval(problems):
    """Under a bound, every node kept has root's c + h <= c + h <= bound (the heuristic is
    consistent), so its cost coordinate lies in [0, 1], but for the best path's own nodes (kept
    whatever their c + h, which the cost quantum puts up to 0.99 q above the bound); the plan
    differs from the paper's axis and replays exactly; an unknown axis is refused with the valid
    ones listed."""
    p = problems["kink"]
    est, r = _est_and_result(p, iterations=1600, seed=3, settings={"cost_axis": "f"})
    t = est.ctx.tree
    f = est.ctx.f(np.arange(t.n))
    assert est._f_axis and np.isfinite(est.cscale) and est._f_root == f[0]
    z = (f - f[0]) / (est.cscale - f[0])
    above = z > 1 + 1e-9
    assert above.sum() <= len(r.trajectory.steps) and (f[above] <= r.cost + 1e-9).all()
    assert z.min() >= -1e-9 and z[~above].max() - z.min() > 0.5
    _assert_replays(p, r)
    paper = aomj.plan(p, "ao-est", iterations=1600, seed=3, nthread=1, settings={"cost_axis": "cost"})
    assert (paper.nodes, paper.pruned, [h[1:] for h in paper.history]) != (r.nodes, r.pruned, [h[1:] for h in r.history])
    with pytest.raises(SettingsError, match="'cost', 'f'"):
        aomj.plan(p, "ao-est", iterations=10, settings={"cost_axis": "c+h"})


def _cell_table(est) -> dict[int, tuple[int, int, list[int]]]:
    """key -> (grid, count, sorted member rows) of an EST's density grids, after checking that
    the ids are numbered densely from 1 and each cell's count is its number of members."""
    table = {}
    assert sorted(est.cell.values()) == list(range(1, est._ncell))
    assert est.cnt[0] == 0 and not est.cnt[est._ncell:].any()
    for key, cid in est.cell.items():
        m = int(est.cnt[cid])
        assert m == len(est.members[cid]) >= 1
        table[key] = (int(est.grid_of[cid]), m, sorted(est.members[cid]))
    return table


def _grid_cells(est, g: int) -> list[int]:
    """The ids of grid g's cells."""
    return np.flatnonzero(est.grid_of[: est._ncell] == g).tolist()


def test_est_cell_counts_stay_exact_as_the_tree_grows_and_is_pruned(problems, monkeypatch):
    """The incremental cell counts, grids and members equal a recount from the tree after
    every batch, across new best paths (pruning, a new cost scale)."""
    import copy

    from aomj.planners.est import EST

    iterate = EST.iterate
    checked = []

    def spy(self, bound):
        rows = iterate(self, bound)
        if len(checked) % 25 == 0:
            fresh = copy.copy(self)
            fresh._rebuild()
            assert _cell_table(self) == _cell_table(fresh)
        checked.append(len(rows))
        return rows

    monkeypatch.setattr(EST, "iterate", spy)
    r = aomj.plan(problems["kink"], "ao-est", iterations=3000, seed=3, nthread=1)
    assert r.solved and len(r.history) >= 3 and r.pruned > 0 and len(checked) * r.settings["batch"] >= 3000


def _est_after(problem, **plan_kwargs):
    """The EST planner object of an AO-EST run, after the run."""
    return _est_and_result(problem, **plan_kwargs)[0]


def _est_and_result(problem, **plan_kwargs):
    """The EST planner object of an AO-EST run, after the run, and the run's result."""
    from aomj.planners.est import EST

    got = {}
    tree_changed = EST.tree_changed

    def grab(self):
        got["est"] = self
        tree_changed(self)

    mp = pytest.MonkeyPatch()
    mp.setattr(EST, "tree_changed", grab)
    try:
        result = aomj.plan(problem, "ao-est", nthread=1, **plan_kwargs)
    finally:
        mp.undo()
    return got["est"], result


@pytest.mark.parametrize("power", [0.0, 1.0, 2.0])
def test_est_draws_cells_in_proportion_to_a_power_of_their_count(problems, power):
    """A source's cell is drawn with probability proportional to N(cell)^-cell_power, then a
    uniform node of it: over one grid (so each node is in one cell), the cell frequencies of
    100k draws match that distribution and not the other powers'; nodes within a cell are
    drawn alike."""
    est = _est_after(problems["kink"], iterations=1500, seed=5, settings={"cell_power": power, "grids": 1})
    cells = _grid_cells(est, 0)
    assert len(cells) == est._ncell - 1  # one grid: every cell is its
    counts = est.cnt[cells].astype(float)
    assert counts.max() >= 5  # the powers give clearly different distributions
    of_node = np.empty(est.ctx.tree.n, dtype=np.int64)
    for i, c in enumerate(cells):
        of_node[est.members[c]] = i
    draws = est._draw_sources(100_000)
    freq = np.bincount(of_node[draws], minlength=len(cells)) / len(draws)

    def tv(p):
        w = counts ** -p
        return 0.5 * np.abs(freq - w / w.sum()).sum()

    assert tv(power) < 0.03
    for other in {0.0, 1.0, 2.0} - {power}:
        assert tv(other) > 3 * tv(power)
    # within a cell, uniform over its nodes: the multi-node cell drawn most often per node
    per_node = np.bincount(of_node[draws], minlength=len(cells)) / counts
    i = int(np.argmax(np.where(counts >= 3, per_node, -1)))
    obs = np.bincount(draws[of_node[draws] == i], minlength=est.ctx.tree.n)[est.members[cells[i]]]
    assert obs.mean() >= 30
    chi2, df = ((obs - obs.mean()) ** 2 / obs.mean()).sum(), len(obs) - 1
    assert chi2 < df + 5 * np.sqrt(2 * df)


def test_est_draws_over_several_grids_follow_the_mixture_of_their_distributions(problems):
    """With several grids, a source is a uniformly chosen grid's draw: node i's probability is
    the mean over grids g of N_g(cell)^-p / sum_cells N_g^-p / N_g(cell). 200k draws fit it
    (chi-square over nodes); grids' own distributions differ, so a draw that lands in the
    wrong grid's stretch of the running sum would not."""
    est = _est_after(problems["kink"], iterations=1500, seed=4, settings={"grids": 4, "cell_power": 1.0})
    n = est.ctx.tree.n
    expect = np.zeros(n)
    per_grid = []
    for g in range(4):
        p_g = np.zeros(n)
        cells = _grid_cells(est, g)
        w = est.cnt[cells].astype(float) ** -1.0
        for c, wc in zip(cells, w / w.sum()):
            p_g[np.asarray(est.members[c])] = wc / est.cnt[c]
        assert abs(p_g.sum() - 1) < 1e-9
        per_grid.append(p_g)
        expect += p_g / 4
    draws = est._draw_sources(200_000)
    obs = np.bincount(draws, minlength=n)

    def chi2(p):
        e = p * len(draws)
        return ((obs - e) ** 2 / e).sum()

    df = n - 1
    assert chi2(expect) < df + 5 * np.sqrt(2 * df)
    assert all(chi2(0.5 * p_g + 0.5 * expect) > df + 20 * np.sqrt(2 * df) for p_g in per_grid)


def test_est_cell_power_is_validated(problems):
    with pytest.raises(SettingsError, match="cell_power"):
        aomj.plan(problems["kink"], "ao-est", iterations=10, settings={"cell_power": -1.0})
    # weights that underflow to 0 (2^-2000) still draw occupied cells
    r = aomj.plan(problems["kink"], "ao-est", iterations=400, seed=0, nthread=1, settings={"cell_power": 2000.0})
    assert r.nodes > 50


def test_est_keys_of_different_grids_never_coincide(problems):
    """With more grids than the old 64-key stride, each grid still counts only its own cells."""
    est = _est_after(problems["kink"], iterations=200, seed=2, settings={"grids": 70, "picks": 1})
    assert not est._stale  # no path yet: the tables are those of this tree (a new path defers the recount)
    t = est.ctx.tree
    keys = est._keys(t.x[: t.n], t.cost[: t.n], t.sites[: t.n])
    assert (keys % 70 == np.arange(70)).all()
    per_grid = [len(set(keys[:, g].tolist())) for g in range(70)]
    assert len(set(keys.ravel().tolist())) == sum(per_grid)
    _cell_table(est)
    assert all(len(_grid_cells(est, g)) == per_grid[g] for g in range(70))


def test_rrt_goal_bias_over_features_extends_the_node_nearest_the_goal(monkeypatch):
    """A site goal has no states to draw: until the first path, each goal-biased RRT iteration
    extends the tree's node nearest the goal and keeps its candidate that ends nearest it. With
    every iteration biased (goal_bias 1) every parent is that node and the kept end is the
    nearest of its candidates; a box goal (the pendulum's) keeps drawing targets in it; with the
    default share the plan solves and replays."""
    from aomj.planners import base
    arm = aomj.load_problem("arm")
    assert arm.goal.kind == "site" and len(arm.goal.state_columns) == 0
    seen: list[tuple[np.ndarray, int, float]] = []
    kept: list[tuple[float, float]] = []
    extend, insert = base.SearchContext.extend, base.SearchContext.insert

    def spy_extend(self, parents, bound, *a, **kw):
        t = self.tree
        d = self.goal_distance(t.x[: t.n], t.sites[: t.n])
        seen.append((np.asarray(parents).copy(), int(np.argmin(d)), bound))
        return extend(self, parents, bound, *a, **kw)

    def spy_insert(self, cand, which):
        if np.isinf(seen[-1][2]) and len(which):
            d = self.goal_distance(cand.ext.x, cand.ext.sites)
            d[~cand.ok] = np.inf
            kept.append((float(d[which].min()), float(d.min())))
        return insert(self, cand, which)

    monkeypatch.setattr(base.SearchContext, "extend", spy_extend)
    monkeypatch.setattr(base.SearchContext, "insert", spy_insert)
    aomj.plan(arm, "ao-rrt", iterations=60, seed=0, nthread=1, settings={"goal_bias": 1.0})
    unbounded = [(par, near) for par, near, b in seen if np.isinf(b)]
    assert len(unbounded) > 3
    assert all((par == near).all() for par, near in unbounded)
    assert kept and all(k == pytest.approx(best) for k, best in kept)
    del seen[:]
    aomj.plan(aomj.load_problem("pendulum"), "ao-rrt", iterations=64, seed=0, nthread=1, settings={"goal_bias": 1.0})
    assert any(len(np.unique(par)) > 1 for par, _, b in seen if np.isinf(b))
    monkeypatch.setattr(base.SearchContext, "extend", extend)
    monkeypatch.setattr(base.SearchContext, "insert", insert)
    _assert_replays(arm, aomj.plan(arm, "ao-rrt", iterations=600, seed=0, nthread=1))
