"""Nearest-neighbour search that stays fast as the tree grows and shrinks.

A scipy ``cKDTree`` over the points present at the last rebuild plus a brute-force buffer of
the points added since; the KD-tree is rebuilt when the buffer outgrows a fraction of it, or
``buffer_scale * sqrt(n)`` points, whichever is fewer. (A buffer of a fixed fraction of n makes
every query O(n): on a 200k-node tree half the iteration time went into the brute-force part;
with the sqrt cap a query scans O(sqrt n) buffered points and rebuilds cost O(sqrt n log n)
per insert, amortised.) Points are kept in a growable array (appends are amortised O(1)). Periodic coordinates (SO(2) angles) use
the KD-tree's toroidal topology and the same wrap in the brute-force part, so answers are exact
under the wrapped weighted Euclidean metric.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


class NearestNeighbors:
    """Exact nearest neighbour under a weighted Euclidean metric with optional periodic axes.

    Args:
        dim: point dimension.
        period: per axis, the period of a periodic axis (already scaled) or 0.
        rebuild_ratio: rebuild the KD-tree when the buffer exceeds this fraction of it.
        min_buffer: never rebuild for fewer buffered points than this.
    """

    def __init__(self, dim: int, period: np.ndarray | None = None, rebuild_ratio: float = 0.5,
                 min_buffer: int = 64, buffer_scale: float = 8.0):
        self.dim = dim
        self.period = np.zeros(dim) if period is None else np.asarray(period, dtype=float)
        self._periodic = bool((self.period > 0).any())
        self.rebuild_ratio = rebuild_ratio
        self.min_buffer = min_buffer
        self.buffer_scale = buffer_scale
        self._pts = np.empty((64, dim))
        self._n = 0
        self._kd: cKDTree | None = None
        self._nkd = 0
        self.rebuilds = 0

    @property
    def points(self) -> np.ndarray:
        """The points, in insertion order (a view; indices are what :meth:`nearest` returns)."""
        return self._pts[: self._n]

    def __len__(self) -> int:
        return self._n

    def reset(self, points: np.ndarray) -> None:
        """Replace all points (after pruning) and rebuild."""
        pts = np.array(points, dtype=float).reshape(-1, self.dim)
        self._pts = np.empty((max(64, 2 * len(pts)), self.dim))
        self._pts[: len(pts)] = pts
        self._n = len(pts)
        self._rebuild()

    def add(self, points: np.ndarray) -> None:
        new = np.asarray(points, float).reshape(-1, self.dim)
        need = self._n + len(new)
        if need > len(self._pts):
            grown = np.empty((max(need, 2 * len(self._pts)), self.dim))
            grown[: self._n] = self._pts[: self._n]
            self._pts = grown
        self._pts[self._n: need] = new
        self._n = need
        limit = min(self.rebuild_ratio * self._nkd, self.buffer_scale * np.sqrt(self._nkd))
        if self._n - self._nkd > max(self.min_buffer, limit):
            self._rebuild()

    def _wrap(self, pts: np.ndarray) -> np.ndarray:
        if not self._periodic:
            return pts
        pts = pts.copy()
        m = self.period > 0
        w = np.mod(pts[:, m], self.period[m])
        # np.mod(-1e-17, p) rounds to p itself, which cKDTree refuses as outside [0, p)
        pts[:, m] = np.where(w >= self.period[m], 0.0, w)
        return pts

    def _rebuild(self) -> None:
        self._nkd = self._n
        self.rebuilds += 1
        if self._nkd == 0:
            self._kd = None
            return
        if self._periodic:
            # periodic axes: toroidal boxsize (data wrapped into [0, period)); a zero boxsize
            # leaves an axis non-periodic, so queries anywhere get exact answers
            self._kd = cKDTree(self._wrap(self.points), boxsize=np.where(self.period > 0, self.period, 0.0))
        else:
            self._kd = cKDTree(self.points)

    def _sqdist(self, q: np.ndarray, buf: np.ndarray) -> np.ndarray:
        """Squared distances (m, b) from queries to buffered points, column by column (2-D
        temporaries; periodic axes by the minimum image, after wrapping into one period)."""
        d2 = np.zeros((len(q), len(buf)))
        for j in range(self.dim):
            dj = np.abs(q[:, j, None] - buf[None, :, j])
            p = self.period[j]
            if p > 0:
                np.mod(dj, p, out=dj)
                np.minimum(dj, p - dj, out=dj)
            d2 += dj * dj
        return d2

    def nearest(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Indices and distances of the nearest point to each query row ``(m, dim)``."""
        q = np.asarray(q, float).reshape(-1, self.dim)
        m = len(q)
        best_d = np.full(m, np.inf)
        best_i = np.zeros(m, dtype=np.int64)
        if self._kd is not None and self._nkd:
            d, i = self._kd.query(self._wrap(q))
            best_d, best_i = np.asarray(d, float), np.asarray(i, np.int64)
        if self._n > self._nkd:
            dd = np.sqrt(self._sqdist(q, self._pts[self._nkd: self._n]))
            j = np.argmin(dd, axis=1)
            dj = dd[np.arange(m), j]
            better = dj < best_d
            best_d = np.where(better, dj, best_d)
            best_i = np.where(better, self._nkd + j, best_i)
        return best_i, best_d
