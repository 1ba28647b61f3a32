"""Goal bias for EST: a share of the candidates extends the node nearest the goal."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from aomj.planners.base import NearestToGoal
from aomj.planners.strategies.base import ShareSettings, SourceProposal


@dataclass(frozen=True)
class GoalBiasSettings(ShareSettings):
    """Settings of :class:`GoalBias`."""

    name: ClassVar[str] = "goal_bias"
    share: float = field(default=0.05, metadata={"help": "share of the sources that are the node nearest the goal"})
    until_first: bool = field(default=False, metadata={"help": "act only until the first path (False: always)"})


class GoalBias(SourceProposal):
    """A share of the candidates extends the tree's node nearest the goal region (Euclidean
    over the goal's coordinates); the paper's EST draws every source by density.

    Where the goal is hard to reach by diffusion alone (a swing-up that must end at rest,
    a small window), pulling some extensions toward it finds the first path sooner; where the
    straight way to the goal is blocked it wastes those candidates.
    """

    name = "goal_bias"
    Settings = GoalBiasSettings

    def active(self, bounded: bool) -> bool:
        return not (bounded and self.settings.until_first)

    def tree_changed(self) -> None:
        self._near = NearestToGoal(self.ctx)

    def nearest(self) -> int:
        """The row nearest the goal (the first of equals)."""
        return self._near.row()

    def propose(self, k: int) -> np.ndarray:
        return np.full(k, self.nearest(), dtype=np.int64)
