"""Informed targets: RRT's target states drawn where a path through them could beat the bound."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from aomj.planners.strategies.base import TargetStates
from aomj.settings import positive


@dataclass(frozen=True)
class InformedSettings:
    """Settings of :class:`Informed`."""

    name: ClassVar[str] = "informed"
    draws: int = field(default=8, metadata={"help": "rejection draws per target; the last is kept if none fits"})

    def validate(self) -> None:
        positive(self, "draws")

    def noop(self) -> bool:
        return False


class Informed(TargetStates):
    """Once a path bounds the cost, target states are drawn uniformly from the informed set
    g(x) + h(x) < cbar (Informed RRT*'s), where g is a lower bound on the cost from the start
    (a straight-line heuristic gives one); the paper draws them uniformly from the state box.

    A target outside that set can only pull the tree toward states no cheaper path visits. The
    set is sampled by rejection from the box, ``draws`` tries a target (the last is kept when
    none lands in it, so a tiny set costs no more). Without g it does nothing.
    """

    name = "informed"
    when = "bounded"
    Settings = InformedSettings

    def active(self, bounded: bool) -> bool:
        return bounded and getattr(self.planner, "g", None) is not None

    def sample(self, m: int, bound: float) -> np.ndarray:
        """The draws after a target's first are made at once for every rejected target: two
        vectorised rounds, not ``draws``."""
        ctx = self.ctx
        sp, h, rng = ctx.problem.space, ctx.problem.cost.h, ctx.rng
        g = getattr(self.planner, "g")
        more_draws = self.settings.draws - 1

        def inside(x: np.ndarray) -> np.ndarray:
            return g(x) + h(x, np.zeros((len(x), 0))) < bound

        x = sp.sample(rng, m)
        redo = np.flatnonzero(~inside(x))
        if len(redo) and more_draws:
            more = sp.sample(rng, more_draws * len(redo)).reshape(more_draws, len(redo), sp.dim)
            ok = inside(more.reshape(-1, sp.dim)).reshape(more_draws, len(redo))
            # the first accepted of the further draws, else the last one
            pick = np.where(ok.any(axis=0), np.argmax(ok, axis=0), more_draws - 1)
            x[redo] = more[pick, np.arange(len(redo))]
        return x
