"""Cost levels: a share of the sources drawn by cost instead of by density."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from aomj.planners.strategies.base import ShareSettings, SourceProposal
from aomj.settings import nonnegative


@dataclass(frozen=True)
class CostLevelsSettings(ShareSettings):
    """Settings of :class:`CostLevels`."""

    name: ClassVar[str] = "cost_levels"
    share: float = field(default=0.25, metadata={"help": "share of the sources drawn by cost level"})
    window: int = field(default=2, metadata={
        "help": "nodes on each side of the drawn level, in cost order, that compete"})

    def validate(self) -> None:
        super().validate()
        nonnegative(self, "window")


class CostLevels(SourceProposal):
    """Once a path bounds the cost, a share of the sources is drawn by cost: a level uniform in
    [0, the tree's highest cost], and of the 2 * window + 1 nodes nearest it in cost the lowest
    c + h(x). The paper draws every source by density.

    Density covers the reachable part of state-cost space evenly; where the heuristic cannot
    prune (kink and box: the open area no cheaper path crosses) most of it is area the best
    paths never use. Drawing by cost spreads the sources along the path instead.
    """

    name = "cost_levels"
    when = "bounded"
    Settings = CostLevelsSettings

    def tree_changed(self) -> None:
        self._sorted_n = -1  # the cost order of the rows, rebuilt on demand

    def propose(self, k: int) -> np.ndarray:
        """The cost order is sorted again once the tree has grown by a twentieth (or changed):
        nodes added since are not drawn this way until then."""
        ctx = self.ctx
        t = ctx.tree
        if self._sorted_n < 0 or t.n > 1.05 * self._sorted_n + 16:
            self._order = np.argsort(t.cost[: t.n], kind="stable")
            self._sorted_cost = t.cost[self._order]
            self._sorted_n = t.n
        order, sc = self._order, self._sorted_cost
        w = self.settings.window
        at = np.searchsorted(sc, ctx.rng.uniform(0.0, sc[-1], size=k))
        rows = order[np.clip(at[:, None] + np.arange(-w, w + 1), 0, len(order) - 1)]
        return rows[np.arange(k), np.argmin(ctx.f(rows), axis=1)]
