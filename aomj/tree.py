"""The search tree as arrays: one row per node in state-cost space.

Columns: physics state, planning state ``x``, accumulated cost ``c``, parent row, the control
and duration (steps) of the edge into the node, site features, a stable ``uid`` (rows move
when the tree is compacted after pruning; uids never change), and the edge's intermediate
planning states when recording is on (kept outside the arrays, by uid).
"""

from __future__ import annotations

import numpy as np


class Tree:
    """A growable array-backed tree rooted at row 0."""

    def __init__(self, root_state: np.ndarray, root_x: np.ndarray, root_sites: np.ndarray, nu: int,
                 capacity: int = 1024):
        self._cap = capacity
        self.n = 0
        self.nstate = len(root_state)
        self.nx = len(root_x)
        self.nsite = len(root_sites)
        self.nu = nu
        self.state = np.empty((capacity, self.nstate))
        self.x = np.empty((capacity, self.nx))
        self.cost = np.empty(capacity)
        self.parent = np.empty(capacity, dtype=np.int64)
        self.control = np.empty((capacity, nu))
        self.steps = np.empty(capacity, dtype=np.int64)
        self.sites = np.empty((capacity, self.nsite))
        self.uid = np.empty(capacity, dtype=np.int64)
        self.next_uid = 0
        self.add(np.array([-1]), root_state[None], root_x[None], np.zeros(1), np.zeros((1, nu)),
                 np.zeros(1, dtype=np.int64), root_sites[None])

    def __len__(self) -> int:
        return self.n

    def _grow(self, need: int) -> None:
        cap = self._cap
        while cap < need:
            cap *= 2
        for name in ("state", "x", "cost", "parent", "control", "steps", "sites", "uid"):
            old = getattr(self, name)
            new = np.empty((cap,) + old.shape[1:], dtype=old.dtype)
            new[: self.n] = old[: self.n]
            setattr(self, name, new)
        self._cap = cap

    def add(self, parents: np.ndarray, states: np.ndarray, xs: np.ndarray, costs: np.ndarray,
            controls: np.ndarray, steps: np.ndarray, sites: np.ndarray) -> np.ndarray:
        """Append nodes; returns their rows."""
        k = len(parents)
        if self.n + k > self._cap:
            self._grow(self.n + k)
        rows = np.arange(self.n, self.n + k)
        self.state[rows] = states
        self.x[rows] = xs
        self.cost[rows] = costs
        self.parent[rows] = parents
        self.control[rows] = controls
        self.steps[rows] = steps
        self.sites[rows] = sites
        self.uid[rows] = np.arange(self.next_uid, self.next_uid + k)
        self.next_uid += k
        self.n += k
        return rows

    def path_to(self, row: int) -> np.ndarray:
        """Rows from the root to ``row``, inclusive."""
        out = []
        while row >= 0:
            out.append(row)
            row = int(self.parent[row])
        return np.array(out[::-1], dtype=np.int64)

    def keep_closure(self, keep: np.ndarray) -> np.ndarray:
        """Extend a keep-mask with every ancestor of a kept node (and always the root)."""
        keep = keep.copy()
        keep[0] = True
        frontier = np.flatnonzero(keep[: self.n])
        while len(frontier):
            par = self.parent[frontier]
            par = par[par >= 0]
            new = par[~keep[par]]
            keep[new] = True
            frontier = np.unique(new)
        return keep

    def compact(self, keep: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Drop rows not in ``keep`` (which must be ancestor-closed, see :meth:`keep_closure`).

        Returns (uids removed, old-row -> new-row map with -1 for removed rows).
        """
        n = self.n
        keep = keep[:n]
        remap = np.full(n, -1, dtype=np.int64)
        rows = np.flatnonzero(keep)
        remap[rows] = np.arange(len(rows))
        removed = self.uid[:n][~keep].copy()
        for name in ("state", "x", "cost", "control", "steps", "sites", "uid"):
            arr = getattr(self, name)
            arr[: len(rows)] = arr[rows]
        par = self.parent[rows]
        self.parent[: len(rows)] = np.where(par >= 0, remap[np.maximum(par, 0)], -1)
        self.n = len(rows)
        return removed, remap
