"""The strategies EST and RRT compose: the paper's planners are the empty list, each strategy does
what its docstring says (checked by spying on its draws), acts only when it declares, and every
plan still replays through plain MuJoCo at the planner's cost."""

from __future__ import annotations

from math import comb

import numpy as np
import pytest

import aomj
from aomj.errors import SettingsError
from aomj.planners import base
from aomj.planners.est import EST
from aomj.planners.rrt import RRT
from aomj.planners.strategies import (EST_STRATEGIES, RRT_STRATEGIES, CellControls, CostLevels, GoalBias, Informed,
                                      LowCostTargets, SplitEdges)
from aomj.planners.strategies.base import claims
from spies import spy_draws

PAPER_EST = {"strategies": [], "cell_power": 0, "min_grids": 1, "picks": 1, "cost_axis": "cost", "batch": 1,
             "quantum": False}


@pytest.fixture(scope="module")
def problems():
    return {n: aomj.load_problem(n) for n in ("pendulum", "kink")}


def _assert_replays(p, r) -> None:
    assert r.solved
    rep = aomj.replay(p, r.trajectory)
    assert rep.reached_goal and rep.obstacle_contacts == 0 and rep.out_of_bounds == 0
    assert rep.cost == pytest.approx(r.cost, rel=1e-9, abs=1e-12)


def _spy(monkeypatch, cls, name, record):
    """Wrap ``cls.name`` so that each call's (self, args, result) is appended to ``record``."""
    orig = getattr(cls, name)

    def spy(self, *a, **kw):
        out = orig(self, *a, **kw)
        record.append((self, a, out))
        return out

    monkeypatch.setattr(cls, name, spy)


# ---- the paper's planners ---------------------------------------------------------------------
def test_the_papers_est_is_the_empty_strategy_list(problems, monkeypatch):
    """strategies = [] with the paper's scalars is the paper's EST: C(n+1, 3) grids (one on
    kink), each iteration's 10 sources exactly one draw over occupied cells each (no ranking,
    none replaced), controls and durations drawn uniformly inside the rollout call, no node
    split off an edge, and at most one node kept an iteration, a feasible one."""
    p = problems["kink"]
    draws, extends, inserts = [], [], []
    _spy(monkeypatch, EST, "_draw_sources", draws)
    _spy(monkeypatch, base.SearchContext, "insert", inserts)
    extend = base.SearchContext.extend

    def spy_extend(self, parents, bound, controls=None, steps=None, truncate=False):
        extends.append((np.array(parents), controls, steps, len(draws)))
        return extend(self, parents, bound, controls, steps, truncate)

    def no_split(self, *a):
        raise AssertionError("the paper's EST splits no edge")

    monkeypatch.setattr(base.SearchContext, "extend", spy_extend)
    monkeypatch.setattr(base.SearchContext, "split", no_split)
    r = aomj.plan(p, "ao-est", iterations=1200, seed=1, nthread=1, settings=PAPER_EST)
    est = draws[0][0]
    assert est.strategies == [] and len(est.proj) == comb(p.space.dim + 1, 3) == 1
    assert len(extends) == len(draws) == r.iterations == 1200
    for (parents, controls, steps, n_draws), (_, (k,), drawn) in zip(extends, draws):
        assert k == 10 and controls is None and steps is None
        np.testing.assert_array_equal(parents, drawn)
    assert all(len(which) <= 1 and cand.ok[which].all() for _, (cand, which), _ in inserts)
    assert len(r.history) >= 2  # it bounded the cost and went on planning
    _assert_replays(p, r)


def test_the_papers_rrt_is_the_empty_strategy_list(problems, monkeypatch):
    """strategies = [] is the paper's RRT: target states uniform in the box (or the goal, for
    goal_bias), target costs uniform in [0, cbar]; neither strategy is ever asked."""
    p = problems["kink"]

    def never(self, *a):
        raise AssertionError("a strategy acted")

    monkeypatch.setattr(Informed, "sample", never)
    monkeypatch.setattr(LowCostTargets, "propose", never)
    targets = []
    _spy(monkeypatch, RRT, "_targets", targets)
    r = aomj.plan(p, "ao-rrt", iterations=3000, seed=3, nthread=1, settings={"strategies": "none", "quantum": False})
    assert targets[0][0].strategies == [] and r.settings["strategies"] == []
    g = p.cost.from_start(p.start_x)
    bounded = [(x, c, b) for (rrt, (m, b), (x, c, _)) in targets if np.isfinite(b)]
    assert len(bounded) > 20
    x = np.concatenate([x for x, _, _ in bounded])
    c = np.concatenate([c / b for _, c, b in bounded])
    assert ((x >= p.space.lower) & (x <= p.space.upper)).all()
    # uniform over [0, cbar]: about half the costs in the upper half, many above g(x)
    assert 0.45 < (c > 0.5).mean() < 0.55 and (c.max() <= 1.0)
    assert (np.concatenate([cc for _, cc, _ in bounded]) > g(x)).mean() > 0.2
    _assert_replays(p, r)


def test_registered_defaults_and_the_baselines_are_the_papers():
    """AO-EST runs the tournament and goal bias until the first path, AO-RRT low-cost targets;
    the M-x baselines run
    the paper's planners (no strategies; for EST also the paper's sampling settings)."""
    def strategies(name):
        d = {s["name"]: s for s in aomj.get_planner(name).describe()["settings"]}
        return d, [t["name"] for t in d["strategies"]["default"]]

    d, names = strategies("ao-est")
    assert names == ["tournament", "goal_bias"] and d["tournament.size"]["default"] == 4 and d["picks"]["default"] == 5
    assert d["strategies"]["default"][1] == {"name": "goal_bias", "share": 0.05, "until_first": True}
    assert strategies("ao-rrt")[1] == ["low_cost_targets"]
    for name in ("m-rrt", "m-rrt-prune"):
        assert strategies(name)[1] == []
    for name in ("m-est", "m-est-prune"):
        d, names = strategies(name)
        assert names == [] and (d["cell_power"]["default"], d["min_grids"]["default"], d["picks"]["default"],
                                d["cost_axis"]["default"]) == (0.0, 1, 1, "cost")
    info = aomj.get_planner("ao-est").describe()
    assert [s["name"] for s in info["strategies"]] == list(EST_STRATEGIES)
    split = next(s for s in info["strategies"] if s["name"] == "split_edges")
    assert split["stage"] == "start" and split["when"] == "bounded" and "paper" in split["help"]
    assert [s["name"] for s in aomj.get_planner("ao-rrt").describe()["strategies"]] == list(RRT_STRATEGIES)


def test_claims_layer_later_strategies_over_earlier_ones():
    """Each strategy claims a candidate with its share; a later claim replaces an earlier one,
    so the last strategy keeps its whole share and the first loses what the later ones take."""
    rng = np.random.default_rng(0)
    owner = claims(rng, [0.5, 0.2], 200_000)
    share = np.bincount(owner + 1, minlength=3) / len(owner)
    np.testing.assert_allclose(share, [0.5 * 0.8, 0.5 * 0.8, 0.2], atol=0.005)
    assert claims(rng, [], 10) is None


# ---- EST's strategies -------------------------------------------------------------------------
def test_tournament_keeps_the_lowest_f_source_once_bounded(problems, monkeypatch):
    """tournament = 3: once a path bounds the cost, each candidate's source is the draw with the
    lowest c + h(x) of its 3 draws over occupied cells (before, one draw); the plan replays."""
    p = problems["kink"]
    drawn, used = spy_draws(monkeypatch, lambda ctx: ctx.f(np.arange(ctx.tree.n)))
    r = aomj.plan(p, "ao-est", iterations=2000, seed=1, nthread=1,
                  settings={"tournament": 3, "cost_levels": 0, "split_edges": "off", "goal_bias": "off"})
    assert len(drawn) == len(used) > 0
    bounded = 0
    for d, (src, f, bound) in zip(drawn, used):
        if not np.isfinite(bound):  # before the first path: the plain draw
            np.testing.assert_array_equal(d, src)
            continue
        bounded += 1
        groups = d.reshape(len(src), 3)
        assert np.isin(src, groups).all()
        np.testing.assert_array_equal(f[src], f[groups].min(axis=1))
    assert 0 < bounded < len(used)
    _assert_replays(p, r)
    with pytest.raises(SettingsError, match="tournament"):
        aomj.plan(p, "ao-est", iterations=10, settings={"tournament": 0})


def test_cost_levels_draw_the_lowest_f_near_a_cost_level(problems, monkeypatch):
    """cost_levels with share 1: once a path bounds the cost, every source is drawn by cost
    level, the lowest c + h(x) of 2 * window + 1 nodes adjacent in cost order; before, none is."""
    p = problems["kink"]
    calls, used = [], []
    propose, extend = CostLevels.propose, base.SearchContext.extend

    def spy(self, k):
        rows = propose(self, k)
        calls.append((rows, self._order.copy(), self.ctx.f(np.arange(self.ctx.tree.n))))
        return rows

    def spy_extend(self, parents, bound, *a, **kw):
        used.append((np.asarray(parents).copy(), bound))
        return extend(self, parents, bound, *a, **kw)

    monkeypatch.setattr(CostLevels, "propose", spy)
    monkeypatch.setattr(base.SearchContext, "extend", spy_extend)
    w = 3
    r = aomj.plan(p, "ao-est", iterations=2000, seed=1, nthread=1,
                  settings={"cost_levels": {"share": 1.0, "window": w}, "split_edges": 0})
    bounded = [src for src, bound in used if np.isfinite(bound)]
    assert len(calls) == len(bounded) > 0 and len(bounded) < len(used)
    for (rows, order, f), src in zip(calls, bounded):
        np.testing.assert_array_equal(rows, src)
        pos = np.argsort(order)  # row -> its place in the cost order
        for row in rows.tolist():
            at = pos[row]
            assert any(f[row] == f[order[max(s, 0): s + 2 * w + 1]].min() for s in range(at - 2 * w, at + 1))
    _assert_replays(p, r)
    with pytest.raises(SettingsError, match="cost_levels"):
        aomj.plan(p, "ao-est", iterations=10, settings={"cost_levels": 1.5})
    with pytest.raises(SettingsError, match="window"):
        aomj.plan(p, "ao-est", iterations=10, settings={"cost_levels.window": -1})


def test_goal_bias_source_is_the_node_nearest_the_goal(problems, monkeypatch):
    """goal_bias extends the node nearest the goal: the incremental answer (only new rows are
    measured) equals the whole tree's first nearest at every call, across pruning, and about
    its share of the sources is that node."""
    nearest = GoalBias.nearest
    calls = []

    def check(self):
        got = nearest(self)
        t = self.ctx.tree
        assert got == int(np.argmin(self.ctx.goal_distance(t.x[: t.n], t.sites[: t.n])))
        calls.append(t.n)
        return got

    monkeypatch.setattr(GoalBias, "nearest", check)
    r = aomj.plan(problems["pendulum"], "ao-est", iterations=3000, seed=0, nthread=1)
    assert r.settings["strategies"][-1] == {"name": "goal_bias", "share": 0.05, "until_first": False}  # the pendulum's own
    assert r.solved and r.pruned > 0 and len(calls) > 100


@pytest.mark.parametrize("until_first", [False, True])
def test_goal_bias_until_first_stops_at_the_first_path(problems, monkeypatch, until_first):
    """With until_first, goal_bias proposes sources only before the first path (the iteration
    that found it included); without, after it too."""
    its = []
    propose = GoalBias.propose

    def spy(self, k):
        its.append(self.ctx.iteration)  # the iteration its planner call started at
        return propose(self, k)

    monkeypatch.setattr(GoalBias, "propose", spy)
    r = aomj.plan(problems["pendulum"], "ao-est", iterations=1500, seed=0, nthread=1,
                  settings={"goal_bias.until_first": until_first})
    _assert_replays(problems["pendulum"], r)
    first = r.history[0][1]
    assert its and min(its) <= first
    assert (max(its) <= first) == until_first


def test_reuse_control_perturbs_the_sources_own_control(problems, monkeypatch):
    """reuse_control with share 1: every candidate from a non-root source takes that source's
    control plus a little noise (so near it, and still a unit direction on kink)."""
    p = problems["kink"]
    seen = []
    extend = base.SearchContext.extend

    def spy_extend(self, parents, bound, controls=None, *a, **kw):
        parents = np.asarray(parents)
        assert controls is not None
        seen.append((self.tree.control[parents].copy(), self.tree.parent[parents] >= 0, controls.copy()))
        return extend(self, parents, bound, controls, *a, **kw)

    monkeypatch.setattr(base.SearchContext, "extend", spy_extend)
    noise = 0.01
    aomj.plan(p, "ao-est", iterations=400, seed=4, nthread=1,
              settings={"strategies": [{"name": "reuse_control", "share": 1.0, "noise": noise}]})
    own = np.concatenate([c[m] for c, m, _ in seen])
    used = np.concatenate([u[m] for _, m, u in seen])
    assert len(own) > 1000
    np.testing.assert_allclose(np.linalg.norm(used, axis=1), 1.0, atol=1e-12)
    step = np.linalg.norm(used - own, axis=1)
    assert step.max() < 6 * noise * 2 * np.sqrt(2) and step.mean() > noise / 2
    for bad, word in (({"reuse_control": 1.5}, "reuse_control"), ({"reuse_control.noise": -0.1}, "noise")):
        with pytest.raises(SettingsError, match=word):
            aomj.plan(p, "ao-est", iterations=10, settings=bad)


def test_cell_controls_take_a_direction_that_left_the_sources_cell(problems, monkeypatch):
    """cell_controls with share 1: once a path bounds the cost (and only then), every candidate
    whose source's state cell has edges leaving it takes one of those edges' controls plus a
    little noise."""
    p = problems["kink"]
    noise = 0.01
    checked = [0, 0]  # candidates with an edge to copy, and those without
    original = CellControls.propose

    def spy(self, src, claimed, controls):
        assert np.isfinite(bounds[-1]) and len(claimed) == len(src)  # never before the first path
        original(self, src, claimed, controls)
        t = self.ctx.tree
        edges = np.arange(1, t.n)
        from_cell = self._cells(t.x[t.parent[edges]])  # computed afresh from the tree
        for key, u in zip(self._cells(t.x[src]).tolist(), controls):
            pool = edges[from_cell == key]
            if len(pool) == 0:
                checked[1] += 1
                continue
            checked[0] += 1
            assert np.linalg.norm(t.control[pool] - u, axis=1).min() < 6 * noise * 2 * np.sqrt(2)

    bounds: list[float] = []
    iterate = EST.iterate

    def spy_iterate(self, bound):
        bounds.append(bound)
        return iterate(self, bound)

    monkeypatch.setattr(CellControls, "propose", spy)
    monkeypatch.setattr(EST, "iterate", spy_iterate)
    r = aomj.plan(p, "ao-est", iterations=2000, seed=2, nthread=1,
                  settings={"cell_controls": {"share": 1.0, "noise": noise}, "reuse_control": "off",
                            "split_edges": "off"})
    assert checked[0] > checked[1] > 0 and not np.isfinite(bounds[0])
    _assert_replays(p, r)
    for bad, word in (({"cell_controls": -0.5}, "cell_controls"), ({"cell_controls.cell": 0.0}, "cell")):
        with pytest.raises(SettingsError, match=word):
            aomj.plan(p, "ao-est", iterations=10, settings=bad)


def test_split_edges_start_candidates_inside_their_sources_edge(problems, monkeypatch):
    """split_edges with share 0.5: once a path bounds the cost (and only then), about half the
    candidates start at a new node inside their source's incoming edge: it has the source's
    parent and control and fewer steps, its state is that edge's own state at that step
    (simulated again here with plain mj_step), and the replaced sources are the new rows."""
    import mujoco

    p = problems["kink"]
    calls = []
    split = []
    orig = SplitEdges.propose

    def spy(self, src, claimed, bound):
        t = self.ctx.tree
        n0 = t.n
        out = orig(self, src, claimed, bound)
        rep = np.flatnonzero(out != src)
        assert sorted(out[rep].tolist()) == list(range(n0, t.n)) and np.isin(rep, claimed).all()
        for r, s0 in zip(out[rep], src[rep]):
            assert t.parent[r] == t.parent[s0] and (t.control[r] == t.control[s0]).all()
            assert 1 <= t.steps[r] < t.steps[s0]
            split.append((t.state[t.parent[r]].copy(), t.control[r].copy(), int(t.steps[r]), t.state[r].copy()))
        calls.append((bound, len(src), len(rep)))
        return out

    monkeypatch.setattr(SplitEdges, "propose", spy)
    r = aomj.plan(p, "ao-est", iterations=600, seed=3, nthread=1, settings={"split_edges": 0.5})
    _assert_replays(p, r)
    assert calls and all(np.isfinite(b) for b, _, _ in calls)
    share = sum(k for _, _, k in calls) / sum(n for _, n, _ in calls)
    assert 0.3 < share < 0.55, share  # sources with an edge of 2+ steps, all of them on kink
    m, d = p.model, mujoco.MjData(p.model)
    full = mujoco.mjtState.mjSTATE_FULLPHYSICS
    for parent_state, u, k, state in split[:: max(1, len(split) // 25)]:
        mujoco.mj_setState(m, d, parent_state, full)
        d.ctrl[:] = u
        for _ in range(k):
            mujoco.mj_step(m, d)
        got = np.empty(mujoco.mj_stateSize(m, full))
        mujoco.mj_getState(m, d, got, full)
        np.testing.assert_allclose(got, state, rtol=0, atol=1e-12)
    with pytest.raises(SettingsError, match="split_edges"):
        aomj.plan(p, "ao-est", iterations=10, settings={"split_edges": 1.5})


# ---- RRT's strategies -------------------------------------------------------------------------
def test_rrt_shapes_its_targets_by_the_cost_bound(problems, monkeypatch):
    """Once a path bounds the cost: informed targets lie where g(x) + h(x) < cbar (g: the
    straight-line bound on the cost from the start), far more often than uniform ones; with
    low_cost_targets' share 1 every target's cost is at most g of its state; the baselines draw
    uniformly. The plans replay."""
    from aomj.nn import NearestNeighbors

    p = problems["kink"]
    g = p.cost.from_start(np.array([0.06, 0.25]))
    seen: list[tuple[np.ndarray, float]] = []
    sample = Informed.sample
    queries: list[tuple[np.ndarray, int]] = []
    nearest = NearestNeighbors.nearest

    def spy_informed(self, m, bound):
        x = sample(self, m, bound)
        seen.append((x, bound))
        return x

    def spy_nearest(self, q):
        queries.append((np.array(q, copy=True), self.dim))
        return nearest(self, q)

    def inside(x, bound):
        return g(x) + p.cost.h(x, np.zeros((len(x), 0))) < bound

    monkeypatch.setattr(Informed, "sample", spy_informed)
    r = aomj.plan(p, "ao-rrt", iterations=6000, seed=3, nthread=1, settings={"informed": True})
    assert r.solved
    rng = np.random.default_rng(0)
    tight = [(x, b) for x, b in seen if inside(p.space.sample(rng, 400), b).mean() < 0.6]
    assert len(tight) > 20
    assert np.mean(np.concatenate([inside(x, b) for x, b in tight])) > 0.9
    seen.clear()
    r0 = aomj.plan(p, "ao-rrt", iterations=3000, seed=3, nthread=1)  # informed is opt-in
    assert r0.solved and not seen
    rb = aomj.plan(p, "m-rrt-prune", iterations=3000, seed=3, nthread=1)
    assert rb.solved and not seen and rb.settings["strategies"] == []

    monkeypatch.setattr(NearestNeighbors, "nearest", spy_nearest)
    r1 = aomj.plan(p, "ao-rrt", iterations=3000, seed=3, nthread=1, settings={"low_cost_targets": 1.0})
    assert r1.solved
    low = 0
    for q, dim in queries:
        if dim != 3 or q[:, -1].max() == 0:  # state space only: before the first path
            continue
        low += len(q)
        # kink's metric weights are 1 and w_c = 1: the query is (x, y, c) itself
        assert (q[:, -1] <= g(q[:, :2]) + 1e-12).all()
    assert low > 1000
    for res in (r, r0, r1):
        _assert_replays(p, res)
    with pytest.raises(SettingsError, match="low_cost_targets"):
        aomj.plan(p, "ao-rrt", iterations=10, settings={"low_cost_targets": 1.5})


# ---- strategies as data in a problem file -----------------------------------------------------
def test_kink_composes_its_strategies_in_its_file(problems):
    """kink's [planners.ao-est.*] tables add four strategies to the planner's tournament, in
    the planner's order; plan(settings=...) and strategies = "none" override them."""
    r = aomj.plan(problems["kink"], "ao-est", iterations=16, seed=0, nthread=1)
    assert [s["name"] for s in r.settings["strategies"]] == ["tournament", "cost_levels", "goal_bias", "reuse_control",
                                                            "cell_controls", "split_edges"]
    r = aomj.plan(problems["kink"], "ao-est", iterations=16, seed=0, nthread=1,
                  settings={"split_edges.share": 0.5, "cost_levels": "off"})
    assert {s["name"]: s for s in r.settings["strategies"]}["split_edges"]["share"] == 0.5
    assert "cost_levels" not in {s["name"] for s in r.settings["strategies"]}
    r = aomj.plan(problems["kink"], "ao-est", iterations=16, seed=0, nthread=1, settings={"strategies": "none"})
    assert r.settings["strategies"] == []


def test_a_problem_files_strategy_list_loads_plans_and_its_errors_name_the_field(tmp_path):
    """``strategies = [...]`` in [planners.ao-est] replaces the planner's list; an unknown
    strategy or strategy setting is refused when the file loads, naming the file and the table
    and listing the valid ones."""
    import shutil
    from pathlib import Path

    from aomj.errors import ProblemError

    models = Path(aomj.__file__).resolve().parent.parent / "models"
    shutil.copy(models / "kink.xml", tmp_path / "kink.xml")
    text = (models / "kink.toml").read_text()
    spec = text[: text.index("[planners.")]

    def load(tables: str) -> aomj.Problem:
        (tmp_path / "kink.toml").write_text(spec + tables)
        return aomj.load_problem(tmp_path / "kink.toml")

    p = load('[planners.ao-est]\nstrategies = [{ name = "split_edges", share = 0.5 }, "tournament"]\n')
    r = aomj.plan(p, "ao-est", iterations=1200, seed=1, nthread=1)
    assert r.settings["strategies"] == [{"name": "tournament", "size": 4}, {"name": "split_edges", "share": 0.5}]
    _assert_replays(p, r)
    with pytest.raises(ProblemError) as e:
        load('[planners.ao-est]\nstrategies = ["split_edge"]\n')
    assert "kink.toml" in str(e.value) and e.value.field == "planners.ao-est"
    assert "unknown strategy 'split_edge'" in str(e.value) and "split_edges" in str(e.value)
    with pytest.raises(ProblemError) as e:
        load('[planners.ao-est.split_edges]\nshares = 0.5\n')
    assert "unknown setting 'shares' of strategy 'split_edges'" in str(e.value) and "share (float" in str(e.value)
