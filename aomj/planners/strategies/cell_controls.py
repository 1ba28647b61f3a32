"""Cell controls: a share of the candidates copies a control that left its source's state cell."""

from __future__ import annotations

from array import array
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from aomj.planners.strategies.base import ControlProposal, ShareSettings
from aomj.settings import nonnegative, positive


@dataclass(frozen=True)
class CellControlsSettings(ShareSettings):
    """Settings of :class:`CellControls`."""

    name: ClassVar[str] = "cell_controls"
    share: float = field(default=0.5, metadata={"help": "share of the candidates that copy a control of their cell"})
    cell: float = field(default=0.02, metadata={"help": "cell size of the state grid, in the scaled state space"})
    noise: float = field(default=0.1, metadata={
        "help": "Gaussian noise on each continuous actuator, times its range"})

    def validate(self) -> None:
        super().validate()
        positive(self, "cell")
        nonnegative(self, "noise")


class CellControls(ControlProposal):
    """Once a path bounds the cost, a share of the candidates takes the control of a random
    edge that left its source's state cell (a grid of size ``cell`` over the scaled state
    alone), plus Gaussian noise; the paper draws every control uniformly.

    These are the directions that survived from there, pooled over every node of the cell
    rather than the source's own (:class:`~aomj.planners.strategies.reuse_control.ReuseControl`).
    A candidate whose cell has no edge yet keeps the uniform draw.
    """

    name = "cell_controls"
    when = "bounded"
    Settings = CellControlsSettings

    def tree_changed(self) -> None:
        self._pools: dict[int, array[int]] | None = None  # edges (by child row) per cell, on demand

    def _cells(self, x: np.ndarray) -> np.ndarray:
        """Hashed cells of the grid over the scaled state."""
        cells = np.floor(self.ctx.problem.space.scale(x) / self.settings.cell).astype(np.int64)
        mix = np.arange(1, cells.shape[1] + 1, dtype=np.int64) * 2654435761 | 1  # wraps: a hash
        return cells @ mix

    def _build(self) -> dict[int, array[int]]:
        """Every edge of the tree (by its child's row) under the cell of its parent."""
        t = self.ctx.tree
        rows = np.arange(1, t.n)
        keys = self._cells(t.x[t.parent[rows]])
        order = np.argsort(keys, kind="stable")
        cells, starts = np.unique(keys[order], return_index=True)
        # each cell's rows, sliced from the sorted rows' bytes (np.split makes a view a cell)
        raw, at = rows[order].astype(np.int64).tobytes(), (np.append(starts, len(order)) * 8).tolist()
        self._pools = {k: array("q", raw[a:b]) for k, a, b in zip(cells.tolist(), at[:-1], at[1:])}
        return self._pools

    def nodes_added(self, rows: np.ndarray) -> None:
        if self._pools is None:
            return
        t = self.ctx.tree
        pools = self._pools
        for r, key in zip(rows.tolist(), self._cells(t.x[t.parent[rows]]).tolist()):
            pool = pools.get(key)
            if pool is None:
                pools[key] = array("q", (r,))
            else:
                pool.append(r)

    def propose(self, src: np.ndarray, claimed: np.ndarray, controls: np.ndarray) -> None:
        ctx = self.ctx
        rng, t = ctx.rng, ctx.tree
        pools = self._pools if self._pools is not None else self._build()
        if not len(claimed):
            return
        which, edges = [], []
        for i, key, u in zip(claimed.tolist(), self._cells(t.x[src[claimed]]).tolist(),
                             rng.random(len(claimed)).tolist()):
            pool = pools.get(key)
            if pool:
                which.append(i)
                edges.append(pool[int(u * len(pool))])
        if which:
            controls[which] = ctx.problem.controls.perturb(rng, t.control[edges], self.settings.noise)
