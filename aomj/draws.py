"""Where AO-RRT's nearest-node draws go: a small seeded AO-RRT tree and the Voronoi mass of its nodes.

AO-RRT extends the node nearest a uniform random state. Where some coordinates' sampling boxes
are far wider than the tree reaches (a guessed speed box around a damped joint), nearly every
random state is nearest to the few nodes at the tree's edge in those coordinates, and the search
keeps extending them. :func:`measure` grows a tree of a few hundred AO-RRT iterations with the
problem's own planner settings (through :func:`aomj.plan`, reading its events), draws uniform
targets in the box and finds each one's nearest node under the state metric (the metric AO-RRT
uses before its first path), and reports how much of the box the most-drawn 1 % of the nodes
take, which coordinates carry the target-to-nearest distance and how much of each velocity box
the tree reaches. :meth:`Draws.concentrated` says when that looks like a tree AO-RRT cannot grow.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from aomj.errors import AomjError
from aomj.events import Event, ExtensionsAdded, NodesPruned
from aomj.problem import Problem

#: AO-RRT iterations of the probe tree
ITERATIONS = 500
#: uniform targets whose nearest node is counted
TARGETS = 1000
#: the most-drawn nodes: this share of the tree
TOP = 0.01
#: the most-drawn 1 % of the nodes taking this share of the targets or more is concentrated
CONCENTRATED = 0.5
#: a velocity coordinate whose tree range is under this share of its box is unreached
UNREACHED = 0.1
#: an unreached coordinate is named when it carries this share of the squared distance or more
HEAVY = 0.05
#: the unreached coordinates together carrying this share of the squared distance or more
VELOCITY_HEAVY = 0.5
#: the suggested speed bound, as a multiple of the fastest speed the tree reached
BOUND_MARGIN = 2.0
#: the suffixes of velocity coordinates
SPEEDS = (".vel", ".vx", ".vy", ".vz", ".wx", ".wy", ".wz")


@dataclass
class Draws:
    """How AO-RRT's nearest-node draws spread over a small tree.

    Attributes:
        iterations: AO-RRT iterations that grew the tree.
        nodes: its nodes (at the end: a solved plan prunes).
        solved: the tree reached the goal.
        targets: uniform targets drawn.
        top_share: the share of the targets whose nearest node is among the most-drawn 1 % of
            the nodes (at least one node).
        distance_share: per coordinate, its share of the squared target-to-nearest distance.
        velocity_share: the velocity coordinates' share of it, together.
        reach: per velocity coordinate, the tree's range over its sampling box's width.
        reached: per velocity coordinate, the lowest and highest value in the tree.
        box: per velocity coordinate, its sampling box.
    """

    iterations: int
    nodes: int
    solved: bool
    targets: int
    top_share: float
    distance_share: dict[str, float] = field(default_factory=dict)
    velocity_share: float = 0.0
    reach: dict[str, float] = field(default_factory=dict)
    reached: dict[str, tuple[float, float]] = field(default_factory=dict)
    box: dict[str, tuple[float, float]] = field(default_factory=dict)

    def unreached(self) -> list[str]:
        """Velocity coordinates the tree reaches under ``UNREACHED`` of the box of, carrying at
        least ``HEAVY`` of the squared distance each; the heaviest first."""
        names = [k for k, r in self.reach.items() if r < UNREACHED and self.distance_share.get(k, 0.0) >= HEAVY]
        return sorted(names, key=lambda k: -self.distance_share[k])

    def concentrated(self) -> bool:
        """The tree did not reach the goal, its most-drawn 1 % of nodes take ``CONCENTRATED`` of
        the targets or more, and unreached velocity boxes carry ``VELOCITY_HEAVY`` of the distance."""
        heavy = sum(self.distance_share[k] for k in self.unreached())
        return not self.solved and self.top_share >= CONCENTRATED and heavy >= VELOCITY_HEAVY

    def suggested_bounds(self) -> dict[str, float]:
        """Per unreached coordinate, ``BOUND_MARGIN`` times the fastest speed the tree reached."""
        out = {}
        for k in self.unreached():
            lo, hi = self.reached[k]
            out[k] = float(f"{BOUND_MARGIN * max(abs(lo), abs(hi), 1e-9):.2g}")
        return out

    def to_json(self) -> dict[str, Any]:
        return {"iterations": self.iterations, "nodes": self.nodes, "solved": self.solved,
                "targets": self.targets, "top_share": self.top_share, "velocity_share": self.velocity_share,
                "distance_share": dict(self.distance_share), "velocity_reach": dict(self.reach),
                "velocity_reached": {k: list(v) for k, v in self.reached.items()},
                "concentrated": self.concentrated(), "unreached": self.unreached(),
                "suggested_bounds": self.suggested_bounds()}


def tree_states(problem: Problem, rng: np.random.Generator, iterations: int = ITERATIONS,
                nthread: int | None = 1) -> tuple[np.ndarray, bool]:
    """The planning states of the nodes of an AO-RRT tree grown ``iterations`` iterations from
    the start with the problem's settings, and whether it reached the goal."""
    from aomj.plan import plan

    xs: dict[int, np.ndarray] = {0: np.asarray(problem.start_x, dtype=float)}

    def listen(e: Event) -> None:
        if isinstance(e, ExtensionsAdded):
            for u, x in zip(e.uids.tolist(), e.x):
                xs[int(u)] = x
        elif isinstance(e, NodesPruned):
            for u in e.uids.tolist():
                xs.pop(int(u), None)

    r = plan(problem, "ao-rrt", iterations=iterations, rng=rng, nthread=nthread, listeners=[listen])
    return np.array(list(xs.values())), bool(r.solved)


def nearest(problem: Problem, targets: np.ndarray, nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each target's nearest node under the state metric (exact), and the per-coordinate difference
    target - nearest."""
    sp = problem.space
    n, dim = nodes.shape
    best = np.empty(len(targets), dtype=np.int64)
    diff = np.empty_like(targets)
    chunk = max(1, 4_000_000 // max(1, n * dim))
    for a in range(0, len(targets), chunk):
        d = sp.difference(targets[a : a + chunk, None, :], nodes[None])
        d2 = np.einsum("tni,i,tni->tn", d, sp.weights, d)
        i = np.argmin(d2, axis=1)
        best[a : a + chunk] = i
        diff[a : a + chunk] = d[np.arange(len(i)), i]
    return best, diff


def measure(problem: Problem, rng: np.random.Generator, iterations: int = ITERATIONS,
            targets: int = TARGETS, nthread: int | None = 1) -> Draws | None:
    """Grow the probe tree and measure where the draws go (see the module docstring); None where
    the problem cannot be planned with AO-RRT (the planner's error)."""
    p = problem
    sp = p.space
    try:
        nodes, solved = tree_states(p, rng, iterations, nthread)
    except AomjError:
        return None
    t = sp.sample(rng, targets)
    best, diff = nearest(p, t, nodes)
    counts = np.sort(np.bincount(best, minlength=len(nodes)))[::-1]
    top = float(counts[: max(1, math.ceil(TOP * len(nodes)))].sum() / targets)
    contrib = (diff**2 * sp.weights).mean(axis=0)
    total = float(contrib.sum())
    share = contrib / total if total > 0 else np.zeros(sp.dim)
    speeds = [i for i, k in enumerate(sp.names) if k.endswith(SPEEDS)]
    lo, hi = nodes.min(axis=0), nodes.max(axis=0)
    width = sp.upper - sp.lower
    return Draws(iterations, len(nodes), solved, targets, top,
                 {k: float(s) for k, s in zip(sp.names, share)}, float(share[speeds].sum()),
                 {sp.names[i]: float((hi[i] - lo[i]) / width[i]) for i in speeds},
                 {sp.names[i]: (float(lo[i]), float(hi[i])) for i in speeds},
                 {sp.names[i]: (float(sp.lower[i]), float(sp.upper[i])) for i in speeds})
