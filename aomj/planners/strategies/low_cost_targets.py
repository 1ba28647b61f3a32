"""Low-cost targets: a share of RRT's targets gets a cost below every cost that reaches it."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from aomj.planners.strategies.base import ShareSettings, TargetCosts


@dataclass(frozen=True)
class LowCostTargetsSettings(ShareSettings):
    """Settings of :class:`LowCostTargets`."""

    name: ClassVar[str] = "low_cost_targets"
    share: float = field(default=0.5, metadata={"help": "share of the targets whose cost is drawn from [0, g(x)]"})


class LowCostTargets(TargetCosts):
    """Once a path bounds the cost, a share of the targets gets a cost drawn from [0, g(x)],
    g being the lower bound on the cost from the start, instead of [0, cbar]; the paper draws
    every target cost from [0, cbar].

    Below every cost that reaches x, the target's nearest node in state-cost space is then a
    cheap way to get near x rather than one at a random cost level. On second-order systems
    the cheapest node near a position often has the wrong velocity, so a share, not all.
    Without g it does nothing.
    """

    name = "low_cost_targets"
    when = "bounded"
    Settings = LowCostTargetsSettings

    def active(self, bounded: bool) -> bool:
        return bounded and getattr(self.planner, "g", None) is not None

    def propose(self, targets: np.ndarray, claimed: np.ndarray, costs: np.ndarray) -> None:
        g = getattr(self.planner, "g")
        costs[claimed] = self.ctx.rng.uniform(size=len(claimed)) * g(targets[claimed])
