"""The result of a planning run: solved, best cost and trajectory, the improvement history,
and counters for benchmarks."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from aomj.trajectory import Trajectory


@dataclass
class PlanResult:
    """What :func:`aomj.plan` returns.

    Attributes:
        solved: a path to the goal was found; ``cost`` its cost (inf if not), ``trajectory`` it.
        history: every improvement as (wall seconds, iteration, best cost), non-increasing.
        time_to_first: wall seconds to the first solution (None if unsolved).
        iterations, nodes, pruned, rollout_steps, extensions, feasible: counters (nodes: final
            tree size; extensions: candidate rollouts; feasible: those without collision etc.).
        collided, out_of_bounds, diverged: why candidate extensions were infeasible.
        truncated: candidates cut at their last valid state (the ``truncate`` setting).
        out_of_bounds_by_coordinate: per coordinate, the out-of-bounds candidates whose first
            state outside the bounds is outside them there (most first; one state can be out in
            several coordinates).
        wall_time, physics_time: seconds in total and inside ``mujoco.rollout`` calls.
        propagate_time: seconds in the propagator (rollouts plus their vectorised checks).
        stop_reason: "time", "iterations", "converged", "interrupted" (Ctrl-C, or ``stop``
            returned True) or "listener failed" (a listener or on_improve raised;
            :class:`aomj.errors.ListenerError` carries this result).
        settings: the planner settings used, as plain data (``strategies``: a table per
            strategy, with its name and settings).
        workers: a plan over several worker processes (:mod:`aomj.parallel`): per worker its
            solved, cost, time_to_first, iterations, nodes, pruned and stop_reason (the
            counters above are then sums over the workers); empty for one search.
        closest: how far outside the goal region the tree's state nearest to it lies
            (:meth:`aomj.goal.Goal.distance_to`, 0 inside), measured when the plan ends unsolved;
            None when solved or not measured.
    """

    problem: str
    planner: str
    seed: int | None
    solved: bool
    cost: float
    trajectory: Trajectory | None
    history: list[tuple[float, int, float]]
    time_to_first: float | None
    iterations: int
    nodes: int
    pruned: int
    rollout_steps: int
    extensions: int
    feasible: int
    collided: int
    out_of_bounds: int
    diverged: int
    wall_time: float
    physics_time: float
    stop_reason: str
    propagate_time: float = 0.0
    truncated: int = 0
    settings: dict[str, Any] = field(default_factory=dict)
    out_of_bounds_by_coordinate: dict[str, int] = field(default_factory=dict)
    workers: list[dict[str, Any]] = field(default_factory=list)
    closest: float | None = None

    def cost_at(self, t: float) -> float:
        """Best cost reached by wall time ``t`` (inf before the first solution)."""
        c = math.inf
        for tt, _, cc in self.history:
            if tt <= t:
                c = cc
        return c

    def infeasible_summary(self) -> str:
        """One line on why candidate extensions failed, by reason and, out of bounds, by
        coordinate (the three most frequent); empty when none did."""
        n = self.extensions
        bad = [(k, getattr(self, k)) for k in ("collided", "out_of_bounds", "diverged") if getattr(self, k)]
        if n == 0 or not bad:
            return ""
        parts = []
        for k, v in bad:
            text = f"{_percent(v, n)} {k.replace('_', ' ')}"
            if k == "out_of_bounds" and self.out_of_bounds_by_coordinate:
                top = list(self.out_of_bounds_by_coordinate.items())[:3]
                text += " (of those: " + ", ".join(f"{name} {_percent(c, v)}" for name, c in top) + ")"
            parts.append(text)
        return f"of {n} candidate extensions: " + ", ".join(parts)

    def to_json(self) -> dict[str, Any]:
        """The record ``aomj plan --json`` prints (cost None when unsolved)."""
        return {
            "problem": self.problem, "planner": self.planner, "seed": self.seed, "solved": self.solved,
            "cost": self.cost if self.solved else None, "time_to_first": self.time_to_first,
            "iterations": self.iterations, "nodes": self.nodes, "pruned": self.pruned,
            "rollout_steps": self.rollout_steps, "extensions": self.extensions,
            "feasible": self.feasible, "collided": self.collided, "out_of_bounds": self.out_of_bounds,
            "diverged": self.diverged, "truncated": self.truncated,
            "out_of_bounds_by_coordinate": self.out_of_bounds_by_coordinate,
            "wall_time": self.wall_time, "physics_time": self.physics_time,
            "propagate_time": self.propagate_time,
            "stop_reason": self.stop_reason, "closest": self.closest,
            "history": [[t, i, c] for t, i, c in self.history],
            "settings": self.settings,
            **({"workers": self.workers} if self.workers else {}),
        }


def _percent(part: int, whole: int) -> str:
    """``part`` of ``whole`` as a percentage that a small share does not round to 0."""
    share = 100 * part / whole
    if share >= 1 or share == 0:
        return f"{share:.0f} %"
    return f"{share:.1f} %" if share >= 0.1 else "< 0.1 %"
