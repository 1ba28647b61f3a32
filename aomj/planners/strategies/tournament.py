"""Tournament: once a path bounds the cost, each source is the most promising of several draws."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from aomj.planners.strategies.base import SourceRanking
from aomj.settings import positive


@dataclass(frozen=True)
class TournamentSettings:
    """Settings of :class:`Tournament`."""

    name: ClassVar[str] = "tournament"
    size: int = field(default=4, metadata={"help": "draws per source; the one with the lowest c + h(x) is kept"})

    def validate(self) -> None:
        positive(self, "size")

    def noop(self) -> bool:
        return self.size == 1


class Tournament(SourceRanking):
    """Once a path bounds the cost, each source is the lowest c + h(x) of ``size`` of the
    planner's own draws (EST: ``size`` nodes of cells drawn by density); the paper draws one.

    One of the paper's "other sampling heuristics [that] bias the search toward low-cost
    paths": it extends the nodes that could still lead to the cheapest paths more often, at the
    price of draws that cost nothing to roll out. Use it where a heuristic h tells promising
    nodes apart; with h = 0 it ranks by cost alone.
    """

    name = "tournament"
    when = "bounded"
    primary = "size"
    Settings = TournamentSettings

    def rank(self, draw: Callable[[int], np.ndarray], k: int) -> np.ndarray:
        size = self.settings.size
        rows = draw(k * size).reshape(k, size)
        return rows[np.arange(k), np.argmin(self.ctx.f(rows), axis=1)]
