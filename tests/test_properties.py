"""Property-based tests (hypothesis) of the planner's invariants.

* a tree node's cost is its parent's cost plus the edge cost: re-propagating each stored edge
  (control, steps) from the parent's physics state gives the node's state and cost;
* pruning (Tree.keep_closure + compact) keeps every ancestor of a kept node and the parent
  links consistent;
* NearestNeighbors answers exactly as brute force under inserts, resets and queries,
  periodic axes included;
* the best cost never increases, and MetaPlanner pruning never removes a node of the best path.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import aomj
from aomj import Propagator
from aomj.events import NewBest, NodesPruned
from aomj.nn import NearestNeighbors
from aomj.planners.ao import Budget, MetaPlanner
from aomj.planners.rrt import RRT
from aomj.settings import make_settings
from aomj.planners.est import EST
from aomj.tree import Tree

FAST = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
PLANS = settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])

_PROBLEMS: dict[str, aomj.Problem] = {}


def problem(name: str) -> aomj.Problem:
    if name not in _PROBLEMS:
        _PROBLEMS[name] = aomj.load_problem(name)
    return _PROBLEMS[name]


# ---- a real tree -----------------------------------------------------------------------------
_GROWN: list = []


class _KeepRRT(RRT):
    """RRT that leaves its search context where the test can read the tree afterwards."""

    def __init__(self, ctx, settings):
        _GROWN.append(ctx)
        super().__init__(ctx, settings)


class _KeepEST(EST):
    def __init__(self, ctx, settings):
        _GROWN.append(ctx)
        super().__init__(ctx, settings)


_KEEP = {"ao-rrt": _KeepRRT, "ao-est": _KeepEST}


def grow(name: str, planner: str, seed: int, iterations: int) -> tuple[aomj.PlanResult, Tree]:
    """Run the registered planner's meta-planner (its settings, pruning and all) around the
    tree-keeping subclass, without registering anything globally."""
    _GROWN.clear()
    info = aomj.get_planner(planner)
    runner = MetaPlanner(problem(name), planner, _KEEP[planner], make_settings(info.settings),
                         np.random.default_rng(seed), 1)
    res = runner.run(Budget(iterations=iterations), seed=seed)
    assert len(_GROWN) == 1
    return res, _GROWN[0].tree


@PLANS
@given(name=st.sampled_from(["kink", "pendulum", "double_integrator", "dubins"]),
       planner=st.sampled_from(["ao-rrt", "ao-est"]),
       seed=st.integers(0, 2**32 - 1))
def test_node_cost_is_parent_cost_plus_edge_cost(name, planner, seed):
    p = problem(name)
    res, t = grow(name, planner, seed, 120)
    n = t.n
    assert n > 1
    assert t.parent[0] == -1 and (t.parent[1:n] >= 0).all() and (t.parent[1:n] < np.arange(1, n)).all()
    rows = np.arange(1, n)
    par = t.parent[rows]
    with Propagator(p, nthread=1) as pr:
        ext = pr.propagate(t.state[par], t.cost[par], t.control[rows], t.steps[rows])
    assert ext.feasible.all()
    np.testing.assert_array_equal(ext.steps, t.steps[rows])
    np.testing.assert_allclose(ext.cost, t.cost[rows], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(ext.state, t.state[rows], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(ext.x, t.x[rows], rtol=1e-12, atol=1e-12)
    # costs only grow along edges (every bundled running cost is non-negative)
    assert (t.cost[rows] >= t.cost[par]).all()
    assert len(np.unique(t.uid[:n])) == n


# ---- pruning on random trees -----------------------------------------------------------------
@st.composite
def random_trees(draw):
    n = draw(st.integers(1, 80))
    parents = [-1] + [draw(st.integers(0, i - 1)) for i in range(1, n)]
    keep = draw(st.lists(st.booleans(), min_size=n, max_size=n))
    return np.array(parents), np.array(keep)


def _tree_from_parents(parents: np.ndarray) -> Tree:
    t = Tree(np.zeros(3), np.zeros(2), np.zeros(0), 1, capacity=4)
    for i in range(1, len(parents)):  # one at a time, so the capacity grows too
        t.add(parents[i:i + 1], np.full((1, 3), i), np.full((1, 2), i), np.array([float(i)]),
              np.full((1, 1), i), np.array([i]), np.zeros((1, 0)))
    return t


@FAST
@given(random_trees())
def test_prune_keeps_ancestors_and_parent_links(tree_keep):
    parents, keep = tree_keep
    t = _tree_from_parents(parents)
    n = t.n
    uid_parent = {int(t.uid[i]): (int(t.uid[parents[i]]) if i else -1) for i in range(n)}
    closed = t.keep_closure(keep)
    assert closed[0] and (closed | ~keep).all()  # kept stays kept
    for i in np.flatnonzero(closed):  # ancestor-closed
        if i:
            assert closed[parents[i]]
    # minimal: every added node is an ancestor of an originally kept node (or the root)
    needed = {0}
    for i in np.flatnonzero(keep):
        j = int(i)
        while j >= 0:
            needed.add(j)
            j = int(parents[j])
    assert set(np.flatnonzero(closed).tolist()) == needed
    before = {int(t.uid[i]): (t.state[i].copy(), t.cost[i], t.steps[i]) for i in range(n)}
    removed, remap = t.compact(closed)
    assert t.n == closed.sum()
    assert sorted(removed.tolist()) == sorted(int(u) for u, k in zip(before, closed) if not k)
    assert (remap[closed] == np.arange(t.n)).all() and (remap[~closed] == -1).all()
    assert t.parent[0] == -1
    for r in range(1, t.n):
        pr = int(t.parent[r])
        assert 0 <= pr < r
        assert int(t.uid[pr]) == uid_parent[int(t.uid[r])]
    for r in range(t.n):  # the rows' data moved with them
        st_, c, k = before[int(t.uid[r])]
        np.testing.assert_array_equal(t.state[r], st_)
        assert t.cost[r] == c and t.steps[r] == k
        assert t.path_to(r)[0] == 0
    # the tree still grows after compaction, with fresh uids
    rows = t.add(np.array([t.n - 1]), np.zeros((1, 3)), np.zeros((1, 2)), np.zeros(1), np.zeros((1, 1)),
                 np.ones(1, dtype=np.int64), np.zeros((1, 0)))
    assert t.uid[rows[0]] == len(parents) and t.parent[rows[0]] == t.n - 2


# ---- nearest neighbours --------------------------------------------------------------------
@st.composite
def nn_scripts(draw):
    dim = draw(st.integers(1, 4))
    period = np.array([draw(st.sampled_from([0.0, 0.0, 2 * np.pi, 1.5])) for _ in range(dim)])
    scale = draw(st.sampled_from([0.01, 1.0, 100.0]))
    ops = []
    for _ in range(draw(st.integers(1, 8))):
        kind = draw(st.sampled_from(["add", "add", "reset", "query"]))
        ops.append((kind, draw(st.integers(1, 90))))
    return dim, period, scale, ops, draw(st.integers(0, 2**32 - 1))


def _brute(points: np.ndarray, q: np.ndarray, period: np.ndarray) -> np.ndarray:
    d = q[:, None, :] - points[None, :, :]
    m = period > 0
    d[..., m] = (d[..., m] + period[m] / 2) % period[m] - period[m] / 2
    return np.sqrt((d**2).sum(axis=2))


@FAST
@given(nn_scripts(), st.sampled_from([0.0, 0.0, 0.3, 1.0]), st.sampled_from(["auto", "scan", "tree"]))
def test_nearest_neighbors_match_brute_force(script, eps, buffer):
    """Exact (eps = 0) or approximate: the answer's distance is the true distance to the
    point returned, and at most (1 + eps) times the nearest point's; whether the buffer of
    recent points is scanned or searched through its own KD-tree."""
    dim, period, scale, ops, seed = script
    rng = np.random.default_rng(seed)
    nn = NearestNeighbors(dim, period, min_buffer=8, eps=eps)
    if buffer != "auto":
        nn._buffer_tree_pays = lambda m, b: buffer == "tree"  # type: ignore[method-assign]
    pts = np.empty((0, dim))

    def sample(k):  # clustered data, and points anywhere (angles outside [0, period) too)
        c = rng.normal(0, scale, size=(1, dim))
        return np.where(rng.uniform(size=(k, 1)) < 0.5, c + rng.normal(0, scale * 0.05, (k, dim)),
                        rng.uniform(-3 * scale, 3 * scale, (k, dim)))

    for kind, k in ops + [("query", 50)]:
        if kind == "add":
            new = sample(k)
            nn.add(new)
            pts = np.concatenate([pts, new])
        elif kind == "reset":  # as after pruning: a subset of the old points plus some new ones
            pts = np.concatenate([pts[rng.uniform(size=len(pts)) < 0.5], sample(k % 5)])
            nn.reset(pts)
        if len(pts) == 0:
            continue
        # queries near the data and far outside it (the sampler's targets cover the bounds)
        q = np.concatenate([sample(k), rng.uniform(-50 * scale, 50 * scale, (k, dim))])
        i, d = nn.nearest(q)
        bf = _brute(pts, q, period)
        exact = bf.min(axis=1)
        np.testing.assert_allclose(d, bf[np.arange(len(q)), i], rtol=1e-9, atol=1e-12 * scale)
        if eps == 0:
            np.testing.assert_allclose(d, exact, rtol=1e-9, atol=1e-12 * scale)
        else:
            assert np.all(d <= (1 + eps) * exact * (1 + 1e-9) + 1e-12 * scale)
    assert len(nn) == len(pts)


@pytest.mark.parametrize("period", [[0.0] * 4, [0.0, 0.0, 2.5, 0.0]])
def test_approximate_nearest_neighbors_stay_within_their_factor(period):
    """A tree large enough for the approximate search to cut corners (20k points on a sheet, as
    a planner's nodes lie above the cost lower bound, and queries far off it, as its low-cost
    targets): every answer is within (1 + eps) of the nearest, its distance is the true one,
    and some answers are not the nearest, so the approximation is in use."""
    rng = np.random.default_rng(7)
    period = np.array(period)
    pts = rng.uniform(0, 2.5, size=(20000, 4))
    pts[:, 3] = 0.5 * pts[:, :2].sum(axis=1) + rng.uniform(0, 0.05, 20000)
    q = rng.uniform(0, 2.5, size=(400, 4))
    q[:, 3] = rng.uniform(0, 0.2, 400)
    nn = NearestNeighbors(4, period, eps=0.3)
    nn.reset(pts[:19000])
    nn.add(pts[19000:])
    i, d = nn.nearest(q)
    bf = np.stack([_brute(pts, q[k: k + 100], period) for k in range(0, 400, 100)]).reshape(400, -1)
    exact = bf.min(axis=1)
    np.testing.assert_allclose(d, bf[np.arange(len(q)), i], rtol=1e-9)
    assert np.all(d <= 1.3 * exact * (1 + 1e-9))
    assert (d > exact * (1 + 1e-9)).any()


@pytest.mark.parametrize("period", [[0.0, 0.0, 2.5, 0.0], [0.0] * 4, [2 * np.pi, 0.0, 0.0, 1.5]])
def test_buffer_scan_equals_direct_distances(period):
    """The buffer scan's matrix-product shortcut returns exactly the direct computation's
    nearest point and distance, near-duplicates and exact ties (first index) included."""
    rng = np.random.default_rng(4)
    nn = NearestNeighbors(4, np.array(period))
    buf = nn._wrap(rng.uniform(0, 3, size=(700, 4)))
    buf = np.concatenate([buf, buf[:40] + 1e-15, buf[:40]])
    q = np.concatenate([nn._wrap(rng.uniform(-1, 4, size=(64, 4))), buf[:30], buf[:5] + 1e-16])
    d2 = nn._sqdist(q[:, None, :], buf[None, :, :])
    j0 = np.argmin(d2, axis=1)
    j, d = nn._scan(q, buf)
    np.testing.assert_array_equal(j, j0)
    np.testing.assert_array_equal(d, np.sqrt(d2[np.arange(len(q)), j0]))


@pytest.mark.parametrize("period", [[0.0] * 4, [0.0, 0.0, 2.5, 0.0], [2 * np.pi, 0.0, 0.0, 1.5]])
@pytest.mark.parametrize("eps", [0.0, 0.3])
def test_buffer_tree_answers_as_the_scan_does(period, eps):
    """A buffer searched through its own KD-tree (as `nearest` does for large batches) gives the
    scan's answers where the search is exact, and stays within (1 + eps) where it is not; with
    points in the KD-tree and in the buffer, so that both parts (and their indices) count."""
    rng = np.random.default_rng(11)
    period = np.array(period)
    pts = rng.uniform(-1, 4, size=(3000, 4))
    q = np.concatenate([rng.uniform(-1, 4, size=(300, 4)), pts[2500:2600] + 1e-3, pts[:50] + 1e-3])
    bf = _brute(pts, q, period)
    exact = bf.min(axis=1)
    answers = {}
    for mode in ("scan", "tree"):
        nn = NearestNeighbors(4, period, min_buffer=1000, eps=eps)
        nn._buffer_tree_pays = lambda m, b, mode=mode: mode == "tree"  # type: ignore[method-assign]
        nn.reset(pts[:2200])
        nn.add(pts[2200:])
        assert nn._nkd == 2200 and len(nn) == 3000  # 800 points in the buffer
        i, d = nn.nearest(q)
        np.testing.assert_allclose(d, bf[np.arange(len(q)), i], rtol=1e-9)
        assert np.all(d <= (1 + eps) * exact * (1 + 1e-9))
        assert (i >= 2200).sum() > 100  # the buffer holds many of the answers
        answers[mode] = i, d
    if eps == 0:
        np.testing.assert_array_equal(answers["tree"][0], answers["scan"][0])
        np.testing.assert_allclose(answers["tree"][1], answers["scan"][1], rtol=1e-12)


def test_nearest_neighbors_tiny_negative_angle():
    """np.mod(-1e-17, 2 pi) == 2 pi: such an angle used to crash the KD-tree rebuild."""
    nn = NearestNeighbors(2, np.array([2 * np.pi, 0.0]))
    nn.reset(np.array([[-1e-17, 0.0], [1.0, 1.0]]))
    nn.add(np.array([[-1e-300, 5.0]] * 70))  # and through add's rebuild
    i, d = nn.nearest(np.array([[0.0, 0.0], [-1e-17, 0.0], [2 * np.pi, 0.0]]))
    np.testing.assert_array_equal(i, [0, 0, 0])
    np.testing.assert_allclose(d, 0.0, atol=1e-15)


# ---- the meta-planner ------------------------------------------------------------------------
# pairs that find (and improve) solutions within a few hundred iterations
SOLVES_FAST = [("kink", "ao-rrt"), ("box", "ao-rrt"), ("dubins", "ao-rrt"), ("double_integrator", "ao-est"),
               ("dubins", "ao-est")]


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=st.sampled_from(SOLVES_FAST), seed=st.integers(0, 2**32 - 1))
def test_best_cost_never_increases_and_best_path_is_never_pruned(case, seed):
    name, planner = case
    live: set[int] = {0}
    best_uids: np.ndarray | None = None
    best_costs: list[float] = []
    violations: list[str] = []

    def listen(ev):
        nonlocal best_uids
        from aomj.events import ExtensionsAdded

        if isinstance(ev, ExtensionsAdded):
            assert set(ev.parent_uids.tolist()) <= live
            live.update(ev.uids.tolist())
        elif isinstance(ev, NewBest):
            assert set(ev.uids.tolist()) <= live
            best_uids = ev.uids
            best_costs.append(ev.cost)
        elif isinstance(ev, NodesPruned):
            gone = set(ev.uids.tolist())
            if best_uids is not None and gone & set(best_uids.tolist()):
                violations.append(f"pruned best-path uids {sorted(gone & set(best_uids.tolist()))}")
            assert gone <= live
            live.difference_update(gone)

    res = aomj.plan(problem(name), planner, iterations=300, seed=seed,
                    nthread=1, listeners=[listen])
    assert not violations
    costs = [c for _, _, c in res.history]
    assert costs == best_costs
    assert all(b < a for a, b in zip(costs, costs[1:]))  # strictly decreasing
    assert [i for _, i, _ in res.history] == sorted(i for _, i, _ in res.history)
    if res.solved:
        assert res.cost == costs[-1] == res.trajectory.cost
        assert res.nodes == len(live)


def test_nearest_neighbors_buffer_stays_small():
    """The brute-force buffer is O(sqrt n), not a fraction of n (which made queries O(n))."""
    rng = np.random.default_rng(0)
    nn = NearestNeighbors(3, np.array([2 * np.pi, 0.0, 0.0]))
    nn.reset(rng.uniform(0, 6, (20000, 3)))
    worst = 0
    for _ in range(3000):
        nn.add(rng.uniform(0, 6, (4, 3)))
        worst = max(worst, len(nn) - nn._nkd)
    assert worst <= 16 * np.sqrt(len(nn)) + 4
    i, d = nn.nearest(nn.points[-5:])
    np.testing.assert_array_equal(i, np.arange(len(nn) - 5, len(nn)))
