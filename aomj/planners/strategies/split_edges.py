"""Split edges: a share of the candidates starts inside its source's incoming edge."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from aomj.planners.strategies.base import ShareSettings, StartProposal


@dataclass(frozen=True)
class SplitEdgesSettings(ShareSettings):
    """Settings of :class:`SplitEdges`."""

    name: ClassVar[str] = "split_edges"
    share: float = field(default=0.25, metadata={
        "help": "share of the candidates that start inside their source's incoming edge"})


class SplitEdges(StartProposal):
    """Once a path bounds the cost, a share of the candidates starts inside its source's
    incoming edge instead of at its end: the edge's own control is rolled out again from its
    parent to a step drawn uniformly short of its end (the same states: a constant control's
    rollout is a prefix of any longer one), and that state joins the tree as a node. The
    paper extends from tree nodes only.

    A path turns only at nodes; where it must turn at a corner that a long extension
    overshot, a node inside that edge lets it. Sources whose edge is a single step keep their
    start. Each split rolls part of an edge out twice.
    """

    name = "split_edges"
    when = "bounded"
    Settings = SplitEdgesSettings

    def propose(self, src: np.ndarray, claimed: np.ndarray, bound: float) -> np.ndarray:
        ctx = self.ctx
        t, rng = ctx.tree, ctx.rng
        s = src[claimed]
        sel = claimed[(t.parent[s] >= 0) & (t.steps[s] >= 2)]
        if not len(sel):
            return src
        edge = src[sel]
        at = (rng.random(len(sel)) * (t.steps[edge] - 1)).astype(np.int64) + 1  # 1 .. steps - 1
        which, rows = ctx.split(edge, at, bound)
        if not len(rows):
            return src
        self.planner.nodes_added(rows)
        src = src.copy()
        src[sel[which]] = rows
        return src
