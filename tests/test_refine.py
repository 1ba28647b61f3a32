"""Path refinement (aomj.planners.refine, the AO-x ``refine`` setting): refined paths replay
through plain MuJoCo to the goal, touch no obstacle and cost what the refiner said; a round never
returns a costlier path; changed segments keep to the duration range and a finite control set;
``refine = false`` never runs it; a seed keeps its tree with it on."""

from __future__ import annotations


import numpy as np
import pytest

import aomj
from aomj.errors import SettingsError
from aomj.events import TreeDigest
from aomj.planners import ao
from aomj.planners.anytime import trajectory_from_rows
from aomj.planners.base import SearchContext
from aomj.planners.refine import Refiner, Shortcut
from aomj.propagate import Propagator
from aomj.tree import Tree

_PROBLEMS: dict[str, aomj.Problem] = {}


def problem(name: str) -> aomj.Problem:
    if name not in _PROBLEMS:
        _PROBLEMS[name] = aomj.load_problem(name)
    return _PROBLEMS[name]


def path_context(p: aomj.Problem, traj: aomj.Trajectory, seed: int):
    """A search context whose tree holds the trajectory's path alone (each segment rolled out
    again from its parent), and that path's rows."""
    prop = Propagator(p, 1)
    tree = Tree(p.start_state, p.start_x, p.start_sites(), p.model.nu)
    ctx = SearchContext(problem=p, propagator=prop, tree=tree, rng=np.random.default_rng(seed))
    row = 0
    for u, k in zip(traj.controls, traj.steps):
        ext = prop.propagate(tree.state[[row]], tree.cost[[row]], u[None], np.array([k]))
        assert ext.feasible[0]
        row = int(tree.add(np.array([row]), ext.state, ext.x, ext.cost, u[None], ext.steps, ext.sites)[0])
    return ctx, tree.path_to(row)


def total(p: aomj.Problem, tree: Tree, row: int) -> float:
    return float(tree.cost[row] + p.cost.phi(tree.x[[row]])[0])


@pytest.mark.parametrize("name, iterations", [("kink", 300), ("pendulum", 3000), ("double_integrator", 1500)])
def test_refined_paths_replay_to_the_goal_and_never_cost_more(name, iterations):
    p = problem(name)
    first = aomj.plan(p, "ao-rrt", iterations=iterations, seed=0, nthread=1, settings={"refine": False})
    assert first.solved
    ctx, path = path_context(p, first.trajectory, seed=1)
    tree = ctx.tree
    best = total(p, tree, int(path[-1]))
    assert best == pytest.approx(first.cost, abs=1e-9)
    refiner = Refiner(ctx, variants=32, noise=0.1)
    cs = p.controls
    improved = 0
    for _ in range(12):
        bound = best - 0.99 * (p.cost_quantum or 1e-6)
        rows = refiner.round(path, bound)
        if not len(rows):
            continue
        improved += 1
        new = tree.path_to(int(rows[-1]))
        cost = total(p, tree, int(rows[-1]))
        assert cost <= bound < best  # never costlier: only a path under the bound comes back
        # the new rows hang below a state of the old path, and the new path ends in the goal
        assert tree.parent[rows[0]] in path and list(new[-len(rows):]) == list(rows)
        traj = trajectory_from_rows(p, "ao-rrt", tree, new, cost, 0)
        check = aomj.replay(p, traj)
        assert check.reached_goal and check.obstacle_contacts == 0 and check.out_of_bounds == 0
        assert abs(check.cost - cost) <= 1e-9 * max(1.0, cost)
        # durations: whole timesteps within the range; the last segment may stop at the goal sooner
        steps = tree.steps[new[1:]]
        assert (steps[:-1] >= max(1, cs.min_steps)).all() and (steps <= cs.max_steps).all() and steps[-1] >= 1
        if cs.values is not None:  # a finite set stays finite
            u = tree.control[new[1:]]
            assert (u[:, None, :] == cs.values[None]).all(axis=2).any(axis=1).all()
        path, best = new, cost
    assert improved >= 1 and best < first.cost


@pytest.mark.parametrize("name", ["kink", "pendulum", "double_integrator"])
def test_every_drawn_change_keeps_to_the_duration_range_and_the_control_set(name):
    """The changes themselves (before any rollout): changed segments' steps inside
    [min_steps, max_steps], controls inside the control set."""
    p = problem(name)
    cs = p.controls
    ctx = SearchContext(problem=p, propagator=None, tree=Tree(p.start_state, p.start_x, p.start_sites(), p.model.nu),
                        rng=np.random.default_rng(3))  # type: ignore[arg-type]
    rng = np.random.default_rng(4)
    refiner = Refiner(ctx, variants=1, noise=0.5)
    drawn = 0
    for _ in range(400):
        K = int(rng.integers(1, 12))
        u = cs.sample(rng, K)
        k = cs.sample_steps(rng, K)
        v = refiner._draw(u, k)
        if v is None or isinstance(v, Shortcut):  # a shortcut's controls need the path's states: below
            continue
        drawn += 1
        a, b, cu, ck = v
        assert 0 <= a < b <= K
        ck = np.asarray(ck, dtype=np.int64)
        assert ((ck >= max(1, cs.min_steps)) & (ck <= cs.max_steps)).all(), (a, b, k, ck)
        for c in cu:
            if cs.values is not None:
                assert (cs.values == c).all(axis=1).any(), c
            else:
                assert ((c >= cs.lower - 1e-12) & (c <= cs.upper + 1e-12)).all(), c
                n = float(np.linalg.norm(c))
                if cs.max_norm is not None:
                    assert n <= cs.max_norm + 1e-9
                if cs.min_norm is not None:
                    assert n >= cs.min_norm - 1e-9
    assert drawn > 100


def digest(name: str, planner: str, iterations: int, seed: int, **settings) -> tuple[aomj.PlanResult, str]:
    d = TreeDigest()
    res = aomj.plan(problem(name), planner, iterations=iterations, seed=seed, nthread=1, settings=settings,
                    listeners=[d])
    return res, d.h.hexdigest()


class Spy:
    """Counts refinement rounds and the ones that found a cheaper path."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch) -> None:
        self.rounds = self.improved = 0
        round_ = Refiner.round

        def spy(refiner: Refiner, path: np.ndarray, bound: float) -> np.ndarray:
            rows = round_(refiner, path, bound)
            self.rounds += 1
            self.improved += bool(len(rows))
            return rows

        monkeypatch.setattr(Refiner, "round", spy)


@pytest.mark.parametrize("planner", ["ao-rrt", "ao-est"])
def test_refine_off_never_runs_and_grows_the_tree_of_the_feature_absent(planner, monkeypatch):
    """Off, no refiner exists (so nothing of it draws or rolls out); the run is the one of a
    meta-planner without the feature, whatever the refinement scalars say."""
    _, plain = digest("kink", planner, 600, 0, refine=False)

    def absent(*a, **kw):
        raise AssertionError("refine = false built a refiner")

    monkeypatch.setattr(ao, "Refiner", absent)
    _, again = digest("kink", planner, 600, 0, refine=False, refine_share=1.0, refine_variants=5,
                      refine_patience=100, refine_noise=0.5, refine_repair=1.0)
    assert again == plain


def test_refinement_under_the_planner_same_seed_same_tree_and_replayed(monkeypatch):
    spy = Spy(monkeypatch)
    on = {"refine": True, "refine_share": 0.5, "refine_patience": 10}
    a, da = digest("pendulum", "ao-rrt", 2500, 0, **on)
    assert spy.rounds > 0 and spy.improved > 0  # it ran, and found cheaper paths
    b, db = digest("pendulum", "ao-rrt", 2500, 0, **on)
    assert da == db and a.cost == b.cost
    assert [(i, c) for _, i, c in a.history] == [(i, c) for _, i, c in b.history]
    _, off = digest("pendulum", "ao-rrt", 2500, 0, refine=False)
    assert off != da
    costs = [c for _, _, c in a.history]
    assert all(x > y for x, y in zip(costs, costs[1:]))
    check = aomj.replay(problem("pendulum"), a.trajectory)
    assert check.reached_goal and check.obstacle_contacts == 0 and abs(check.cost - a.cost) <= 1e-9


def refiners_made(monkeypatch) -> list[Refiner]:
    """The Refiners a plan makes, as it makes them."""
    seen: list[Refiner] = []
    init = Refiner.__init__

    def keep(self, *a, **kw):
        init(self, *a, **kw)
        seen.append(self)

    monkeypatch.setattr(Refiner, "__init__", keep)
    return seen


def test_refinement_keeps_to_its_share(monkeypatch):
    """The rounds' charged rollouts stay within refine_share of the run's extensions (one
    round's worth over at most: the check comes before a round)."""
    seen = refiners_made(monkeypatch)
    res, _ = digest("kink", "ao-rrt", 600, 0, refine=True, refine_share=0.1, refine_patience=1000, refine_taut=0.0,
                    refine_wait=0.0)
    (r,) = seen
    assert r.rounds > 0
    # a round rolls out at most the path's segments, a split's, a shortcut's pieces and the
    # batch of its ends
    levels = int(res.trajectory.steps.size) + 8
    assert r.extensions <= 0.1 * res.extensions + levels * r.variants


def test_refine_with_restart_is_ignored():
    """M-x restarts from an empty tree after each path: nothing to refine, and nothing changes."""
    _, on = digest("kink", "m-rrt", 400, 1, refine=True)
    _, off = digest("kink", "m-rrt", 400, 1)
    assert on == off


@pytest.mark.parametrize("setting, value", [("refine_share", 1.5), ("refine_variants", 0), ("refine_patience", -1),
                                            ("refine_noise", -0.1), ("refine_repair", 1.5)])
def test_bad_refinement_settings_are_one_clear_error(setting, value):
    with pytest.raises(SettingsError, match=setting):
        aomj.plan(problem("kink"), "ao-rrt", iterations=1, seed=0, settings={"refine": True, setting: value})


def test_a_shortcut_runs_straight_between_states_of_the_path_and_lands_on_the_last():
    """A shortcut's ends and through states are states the path passes through (moved by the
    nudge, if any); its steered pieces, each within the duration range, run from where it
    leaves the path to exactly where it rejoins it (within half a step where the last leg is
    one piece); the path's other segments are kept as they were."""
    p = problem("kink")
    first = aomj.plan(p, "ao-rrt", iterations=300, seed=0, nthread=1, settings={"refine": False})
    ctx, path = path_context(p, first.trajectory, seed=2)
    t = ctx.tree
    refiner = Refiner(ctx, variants=1, noise=0.1)
    assert "shortcut" in refiner.kinds
    refiner.kinds = ("shortcut",)
    u, k = t.control[path[1:]], t.steps[path[1:]]
    cs = p.controls
    lo, hi = cs.min_steps, cs.max_steps
    cuts = [c for c in (refiner._draw(u, k) for _ in range(90)) if c is not None]
    assert {bool(c.through) for c in cuts} == {True, False} and any(c.nudge > 0 for c in cuts)
    ends = refiner._shortcut_ends(path, u, k, cuts)
    checked = exact = 0
    for sc, pts in zip(cuts, ends):
        assert len(pts) == 2 + len(sc.through)
        on = [(sc.i, sc.s)] + ([] if sc.nudge else list(sc.through)) + [(sc.j, sc.r)]
        for (seg, s), x in zip(on, pts if not sc.nudge else [pts[0], pts[-1]]):
            want = t.x[path[seg]] + (t.x[path[seg + 1]] - t.x[path[seg]]) * s / k[seg]
            assert np.allclose(x, want, atol=1e-9)
        v = refiner._shortcut(sc, u, k, pts)
        if v is None:
            continue
        a, b, cu, ck = v
        assert (a, b) == (sc.i, sc.j + 1)
        lead = 1 if sc.s else 0
        tail = 1 if sc.r < k[sc.j] else 0
        pieces = slice(lead, len(ck) - tail)
        assert all(lo <= n <= hi for n in ck[pieces])
        if lead:
            assert (cu[0] == u[sc.i]).all() and ck[0] == sc.s
        if tail:
            assert (cu[-1] == u[sc.j]).all() and ck[-1] == k[sc.j] - sc.r
        moved = sum(np.asarray(c) * n * p.dt for c, n in zip(cu[pieces], ck[pieces]))
        miss = np.linalg.norm(pts[0] + moved - pts[-1])
        assert miss <= 0.5 * p.dt + 1e-9
        if not sc.through and np.linalg.norm(pts[-1] - pts[0]) >= 2 * lo * p.dt:  # a bent pair lands
            assert miss <= 1e-9
            exact += 1
        checked += 1
    assert checked >= 20 and exact >= 5


def test_shortcuts_alone_shorten_a_path_that_replays_to_the_goal():
    p = problem("box")
    first = aomj.plan(p, "ao-rrt", iterations=200, seed=1, nthread=1, settings={"refine": False})
    ctx, path = path_context(p, first.trajectory, seed=3)
    tree = ctx.tree
    best = total(p, tree, int(path[-1]))
    refiner = Refiner(ctx, variants=32, noise=0.1)
    refiner.kinds = ("shortcut",)
    wins, path, best = rounds(p, tree, refiner, path, best, 6)
    assert wins >= 2 and refiner.won["shortcut"] == wins and best < first.cost - 0.02
    check = aomj.replay(p, trajectory_from_rows(p, "ao-rrt", tree, path, best, 0))
    assert check.reached_goal and check.obstacle_contacts == 0 and abs(check.cost - best) <= 1e-9


def rounds(p, tree, refiner, path, best, n):
    """``n`` refinement rounds, each under the best cost so far less one quantum: (rounds won,
    the final path, its cost)."""
    wins = 0
    for _ in range(n):
        rows = refiner.round(path, best - 0.99 * p.cost_quantum)
        if len(rows):
            wins += 1
            path = tree.path_to(int(rows[-1]))
            best = total(p, tree, int(rows[-1]))
    return wins, path, best


def test_scale_runs_a_suffix_faster_with_its_controls_scaled_up():
    """``scale``: from one node to the goal every segment loses the same share of its steps
    (at least one step in all), each control scaled up by old / new steps or its square and put
    back into the box; on the double integrator rounds of scale alone find a cheaper path that
    replays to the goal at its cost."""
    p = problem("double_integrator")
    first = aomj.plan(p, "ao-rrt", iterations=1500, seed=0, nthread=1, settings={"refine": False})
    ctx, path = path_context(p, first.trajectory, seed=5)
    t = ctx.tree
    refiner = Refiner(ctx, variants=32, noise=0.1)
    refiner.kinds = ("scale",)
    u, k = t.control[path[1:]], t.steps[path[1:]]
    cs = p.controls
    seen = 0
    for _ in range(60):
        v = refiner._draw(u, k)
        if v is None:
            continue
        a, b, cu, ck = v
        assert b == len(k) and sum(ck) < k[a:].sum()
        f = k[a:] / np.asarray(ck)
        for c, old, fi in zip(cu, u[a:], f):
            assert ((c >= cs.lower - 1e-12) & (c <= cs.upper + 1e-12)).all()
            assert np.allclose(c, np.clip(old * fi, cs.lower, cs.upper)) or \
                np.allclose(c, np.clip(old * fi * fi, cs.lower, cs.upper))
        seen += 1
    assert seen >= 40
    best = total(p, t, int(path[-1]))
    wins, path, best = rounds(p, t, refiner, path, best, 6)
    assert wins >= 1 and refiner.won["scale"] == wins and best < first.cost
    check = aomj.replay(p, trajectory_from_rows(p, "ao-rrt", t, path, best, 0))
    assert check.reached_goal and check.out_of_bounds == 0 and abs(check.cost - best) <= 1e-9


@pytest.mark.parametrize("name, iterations, seed", [("double_integrator", 1500, 1), ("dubins", 1500, 0),
                                                     ("kink", 600, 0)])
def test_repair_rounds_shorten_a_path_that_replays_to_the_goal(name, iterations, seed):
    """``repair``: rounds that drop timesteps and aim the shorter suffix back into the goal by
    Gauss-Newton shooting find a cheaper path that replays through plain MuJoCo to the goal,
    in bounds, at the cost the refiner said; a discrete actuator keeps its values (dubins'
    drive), and the changed segments keep to the control box and the duration range."""
    p = problem(name)
    first = aomj.plan(p, "ao-rrt", iterations=iterations, seed=seed, nthread=1, settings={"refine": False})
    ctx, path = path_context(p, first.trajectory, seed=7)
    t = ctx.tree
    refiner = Refiner(ctx, variants=32, noise=0.1, repair=1.0)
    best = total(p, t, int(path[-1]))
    wins, path, best = rounds(p, t, refiner, path, best, 8)
    assert wins >= 2 and refiner.won["repair"] == wins and refiner.drawn["repair"] >= 8 - 1
    assert sum(refiner.drawn[k] for k in refiner.kinds) == 0  # every round was a repair round
    assert best < first.cost - 1.5 * (p.cost_quantum or 0.0)
    check = aomj.replay(p, trajectory_from_rows(p, "ao-rrt", t, path, best, 0))
    assert check.reached_goal and check.out_of_bounds == 0 and check.obstacle_contacts == 0
    assert abs(check.cost - best) <= 1e-9
    cs = p.controls
    u, k = t.control[path[1:]], t.steps[path[1:]]
    assert ((u >= cs.lower - 1e-12) & (u <= cs.upper + 1e-12)).all()
    assert (k[:-1] >= max(1, cs.min_steps)).all() and (k <= cs.max_steps).all()
    for i, vals in enumerate(cs.discrete):
        if vals is not None:
            assert np.isin(u[:, i], vals).all()
    if cs.max_norm is not None:  # kink's controls stay on the unit circle
        n = np.linalg.norm(u, axis=1)
        assert (n <= cs.max_norm + 1e-9).all() and (n >= (cs.min_norm or 0.0) - 1e-9).all()


def test_repair_reaches_the_double_integrators_whole_step_optimum():
    """From a 1.25-s first path, repair rounds alone reach 18 steps (0.90 s), the optimum
    scripts/bench_ao.py's QP computes, and the path accelerates at the control bound to the
    speed bound as the QP's does."""
    p = problem("double_integrator")
    first = aomj.plan(p, "ao-rrt", iterations=1500, seed=1, nthread=1, settings={"refine": False})
    assert first.cost == pytest.approx(1.25, abs=1e-9)
    ctx, path = path_context(p, first.trajectory, seed=0)
    t = ctx.tree
    refiner = Refiner(ctx, variants=32, noise=0.1, repair=1.0)
    _, path, best = rounds(p, t, refiner, path, total(p, t, int(path[-1])), 20)
    assert best == pytest.approx(0.90, abs=1e-9)
    vx = t.x[path[1:], 2]
    assert vx.max() == pytest.approx(1.0, abs=1e-5) and t.control[path[1], 0] == pytest.approx(5.0)
    check = aomj.replay(p, trajectory_from_rows(p, "ao-rrt", t, path, best, 0))
    assert check.reached_goal and check.out_of_bounds == 0 and abs(check.cost - best) <= 1e-9


def test_retime_rounds_shorten_a_finite_set_path_that_replays_to_the_goal():
    """The pendulum's torques are a finite set: a repair round moves the phases' switching
    times instead (its controls stay the path's own values, each phase cut into segments
    within the duration range), and rounds of it alone find a path several steps shorter that
    replays to the goal at its cost."""
    p = problem("pendulum")
    first = aomj.plan(p, "ao-rrt", iterations=3000, seed=0, nthread=1, settings={"refine": False})
    ctx, path = path_context(p, first.trajectory, seed=1)
    t = ctx.tree
    refiner = Refiner(ctx, variants=32, noise=0.1, repair=1.0)
    assert not refiner.repair_controls
    old_values = {tuple(c) for c in t.control[path[1:]]}
    wins, path, best = rounds(p, t, refiner, path, total(p, t, int(path[-1])), 12)
    assert wins >= 3 and refiner.won["repair"] == wins and best < first.cost - 5 * p.dt + 1e-9
    u, k = t.control[path[1:]], t.steps[path[1:]]
    assert {tuple(c) for c in u} <= old_values
    assert (k[:-1] >= max(1, p.controls.min_steps)).all() and (k <= p.controls.max_steps).all()
    check = aomj.replay(p, trajectory_from_rows(p, "ao-rrt", t, path, best, 0))
    assert check.reached_goal and check.out_of_bounds == 0 and abs(check.cost - best) <= 1e-9


def test_repair_under_the_planner_same_seed_same_tree(monkeypatch):
    spy = Spy(monkeypatch)
    on = {"refine": True, "refine_repair": 1.0}
    a, da = digest("double_integrator", "ao-rrt", 1500, 0, **on)
    assert spy.improved > 0
    b, db = digest("double_integrator", "ao-rrt", 1500, 0, **on)
    assert da == db and a.cost == b.cost
    _, plain = digest("double_integrator", "ao-rrt", 1500, 0, refine=True, refine_repair=0.0)
    assert plain != da
    check = aomj.replay(problem("double_integrator"), a.trajectory)
    assert check.reached_goal and check.out_of_bounds == 0 and abs(check.cost - a.cost) <= 1e-9


def test_the_pendulums_file_retimes_its_ao_est_paths(monkeypatch):
    """The pendulum's file turns refinement on for AO-EST as for AO-RRT: with no settings given,
    its rounds run under the planner, every one a retime (a finite set), and the path they leave
    replays to the goal at the planner's cost."""
    p = problem("pendulum")
    assert p.planner_defaults["ao-est"]["refine"] is True
    spy = Spy(monkeypatch)
    seen = refiners_made(monkeypatch)
    res = aomj.plan(p, "ao-est", iterations=500, seed=0, nthread=1)
    (r,) = seen
    assert spy.improved > 0 and r.won["repair"] == spy.improved == r.improvements
    assert sum(r.drawn.values()) == r.drawn["repair"]
    check = aomj.replay(p, res.trajectory)
    assert check.reached_goal and check.out_of_bounds == 0 and abs(check.cost - res.cost) <= 1e-9
