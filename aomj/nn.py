"""Nearest-neighbour search that stays fast as the tree grows and shrinks.

A scipy ``cKDTree`` over the points present at the last rebuild plus a buffer of the points
added since; the KD-tree is rebuilt when the buffer outgrows a fraction of it, or
``buffer_scale * sqrt(n)`` points, whichever is fewer (a buffer of a fixed fraction of n would
make every query O(n); with the sqrt cap a query scans O(sqrt n) buffered points and rebuilds
cost O(sqrt n log n) per insert, amortised). A small batch of queries scans the buffer by brute
force; a large one (see `NearestNeighbors._buffer_tree_pays`) searches a KD-tree of the buffer,
built on demand and kept until the next insert. Points are kept in a growable array (appends
are amortised O(1)), periodic coordinates (SO(2) angles) wrapped into one period: the
brute-force scan uses the minimum image and each KD-tree is searched again from shifted images
of the queries that lie within their best distance of a period's edge (from ``TOROIDAL_AXES``
periodic axes on, whose 3^k - 1 images would dominate, the KD-trees search the torus directly
through scipy's ``boxsize``), so answers are exact under the wrapped weighted Euclidean metric. The buffer is searched first and its distances
bound the KD-tree search.

With ``eps > 0`` the KD-tree part is searched approximately (scipy's ``eps``): the point returned
lies within (1 + eps) times the nearest point's distance, and the distance returned is the true
distance to it. RRT's targets often lie far from every node (a low-cost target has no node below
its cost), where an exact search visits a large share of the leaves.
"""

from __future__ import annotations

import itertools

import numpy as np
from scipy.spatial import cKDTree


#: periodic axes from which the KD-trees search the torus directly (scipy's ``boxsize``) rather
#: than shifted images of the queries
TOROIDAL_AXES = 3


class NearestNeighbors:
    """Nearest neighbour under a weighted Euclidean metric with optional periodic axes: exact, or
    within (1 + eps) of the nearest distance.

    Args:
        dim: point dimension.
        period: per axis, the period of a periodic axis (already scaled) or 0.
        rebuild_ratio: rebuild the KD-tree when the buffer exceeds this fraction of it.
        min_buffer: never rebuild for fewer buffered points than this.
        buffer_scale: rebuild when the buffer exceeds ``buffer_scale * sqrt(n)`` points.
        eps: approximation of the search: answers within (1 + eps) of the nearest distance.
    """

    def __init__(self, dim: int, period: np.ndarray | None = None, rebuild_ratio: float = 0.5,
                 min_buffer: int = 64, buffer_scale: float = 8.0, eps: float = 0.0):
        self.dim = dim
        self.eps = eps
        self.period = np.zeros(dim) if period is None else np.asarray(period, dtype=float)
        self._periodic = bool((self.period > 0).any())
        self._axes = np.flatnonzero(self.period > 0).tolist()
        # from TOROIDAL_AXES periodic axes on, the 3^k - 1 shifted images cost more than scipy's
        # toroidal search (``boxsize``), which the KD-trees then use instead
        self._toroidal = len(self._axes) >= TOROIDAL_AXES
        self._boxsize = self.period if self._toroidal else None
        self._shifts = [] if self._toroidal else \
            [sh for sh in itertools.product((-1, 0, 1), repeat=len(self._axes)) if any(sh)]
        self.rebuild_ratio = rebuild_ratio
        self.min_buffer = min_buffer
        self.buffer_scale = buffer_scale
        self._pts = np.empty((64, dim))
        self._n = 0
        self._kd: cKDTree | None = None
        self._kd_buf: cKDTree | None = None  # over the buffer, built by `nearest` when it pays
        self._kd_buf_n = 0  # self._n when it was built
        self._work: list[np.ndarray] | None = None
        # rounding bound of the buffer scan's matrix product (see `_scan`)
        self._eps = 8 * (dim + 4) * float(np.finfo(float).eps)
        self._p2 = float((self.period**2).sum())
        self._nkd = 0
        self.rebuilds = 0

    @property
    def points(self) -> np.ndarray:
        """The points, in insertion order, periodic coordinates wrapped into [0, period) (a view;
        indices are what :meth:`nearest` returns)."""
        return self._pts[: self._n]

    def __len__(self) -> int:
        return self._n

    def reset(self, points: np.ndarray) -> None:
        """Replace all points (after pruning) and rebuild."""
        pts = np.array(points, dtype=float).reshape(-1, self.dim)
        self._pts = np.empty((max(64, 2 * len(pts)), self.dim))
        self._pts[: len(pts)] = self._wrap(pts)
        self._n = len(pts)
        self._rebuild()

    def add(self, points: np.ndarray) -> None:
        new = np.asarray(points, float).reshape(-1, self.dim)
        need = self._n + len(new)
        if need > len(self._pts):
            grown = np.empty((max(need, 2 * len(self._pts)), self.dim))
            grown[: self._n] = self._pts[: self._n]
            self._pts = grown
        self._pts[self._n: need] = self._wrap(new)
        self._n = need
        limit = min(self.rebuild_ratio * self._nkd, self.buffer_scale * np.sqrt(self._nkd))
        if self._n - self._nkd > max(self.min_buffer, limit):
            self._rebuild()

    def _wrap(self, pts: np.ndarray) -> np.ndarray:
        """Periodic coordinates into [0, period) (a copy; the metric is unchanged)."""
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
        self._kd_buf = None
        if self._nkd == 0:
            self._kd = None
            return
        # Unbalanced sliding-midpoint splits with uncompacted boxes build and query faster than
        # scipy's defaults on planner trees, because RRT's targets often lie far outside the
        # reachable set, where a balanced tree's thin boxes all look equally close.
        # Up to two periodic axes are handled at query time by shifted images (see `nearest`):
        # scipy's toroidal boxsize makes every query slower; from TOROIDAL_AXES on, the images
        # outnumber that cost.
        # Leaves of 64 points (scipy: 16): in these 3-5 dimensions scanning a leaf is cheaper
        # than descending further.
        self._kd = cKDTree(self.points, leafsize=64, compact_nodes=False, balanced_tree=False, boxsize=self._boxsize)

    def _sqdist(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Squared distances between wrapped points ``a`` and ``b`` (broadcast, ``(..., dim)``
        -> ``(...)``), axis by axis in order (periodic axes by the minimum image): the direct
        computation the buffer scan's shortcut must agree with."""
        d = np.abs(a - b)
        for k in self._axes:  # both in [0, p): |difference| < p
            np.minimum(d[..., k], self.period[k] - d[..., k], out=d[..., k])
        d *= d
        d2 = d[..., 0].copy()
        for k in range(1, self.dim):
            d2 += d[..., k]
        return d2

    def _scan(self, q: np.ndarray, buf: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Nearest buffered point to each query (index into ``buf``, distance), by brute force.

        The non-periodic axes go through one matrix product, |q|^2 + |p|^2 - 2 q.p, whose
        rounding error is below ``self._eps * (|q|^2 + max |p|^2 + sum period^2)``; a row whose
        runner-up lies within that of its smallest value has its close points measured again
        directly (:meth:`_sqdist`), so the answer is the one the direct computation gives.
        """
        lin = self.period <= 0
        ql, bl = q[:, lin], buf[:, lin]
        qq = np.einsum("ij,ij->i", ql, ql)
        bb = np.einsum("ij,ij->i", bl, bl)
        d2, dj, dk = self._scratch(len(q), len(buf))
        np.matmul(ql, bl.T, out=d2)
        d2 *= -2.0
        d2 += bb[None, :]
        d2 += qq[:, None]
        if self._axes:
            ones_q, ones_b = np.ones(len(q)), np.ones(len(buf))
            for a in self._axes:
                # q_a - p_a for every pair as a rank-2 product [q_a, 1] [1, -p_a]^T: the same
                # single rounding as the subtraction, at a fraction of a broadcast's cost
                np.matmul(np.column_stack([q[:, a], ones_q]), np.vstack([ones_b, -buf[:, a]]), out=dj)
                np.abs(dj, out=dj)
                np.subtract(self.period[a], dj, out=dk)
                np.minimum(dj, dk, out=dj)
                np.multiply(dj, dj, out=dj)
                d2 += dj
        m = len(q)
        rows = np.arange(m)
        j = np.argmin(d2, axis=1)
        limit = d2[rows, j] + self._eps * (qq + (float(bb.max()) + self._p2))
        exact = self._sqdist(q, buf[j])
        if len(buf) > 1:
            d2[rows, j] = np.inf
            for r in np.flatnonzero(d2.min(axis=1) <= limit):  # near ties: measure directly
                cand = np.concatenate([[j[r]], np.flatnonzero(d2[r] <= limit[r])])
                cand.sort()
                dc = self._sqdist(q[r], buf[cand])
                k = int(np.argmin(dc))
                j[r], exact[r] = cand[k], dc[k]
        return j, np.sqrt(exact)

    def _scratch(self, m: int, b: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Three (m, b) work arrays, reused across calls: fresh arrays this large come from
        the OS page by page, and touching them cost more than the arithmetic."""
        if self._work is None or len(self._work[0]) < m * b:
            self._work = [np.empty(2 * m * b) for _ in range(3)]
        return tuple(w[: m * b].reshape(m, b) for w in self._work)  # type: ignore[return-value]

    def _buffer_tree_pays(self, m: int, b: int) -> bool:
        """Whether ``m`` queries against ``b`` buffered points are cheaper through a KD-tree of
        the buffer (built now, unless the buffer is unchanged since the last one) than by the
        brute-force scan, by a cost model of the two (fitted on 4-D points with one periodic
        axis; microseconds): the scan 0.0052 m b, a build 0.075 b, a query m."""
        build = 0.0 if self._kd_buf is not None and self._kd_buf_n == self._n else 0.075 * b
        return 0.0052 * m * b > build + m

    def nearest(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Indices and distances of the nearest point to each query row ``(m, dim)``."""
        q = self._wrap(np.asarray(q, float).reshape(-1, self.dim))
        m = len(q)
        best_d = np.full(m, np.inf)
        best_i = np.zeros(m, dtype=np.int64)
        b = self._n - self._nkd
        searched = self._kd is not None and self._nkd > 0  # a KD-tree search: approximate if eps > 0
        if b and self._buffer_tree_pays(m, b):
            searched = True
            # many queries against a large buffer: a KD-tree of the buffer, built on demand
            if self._kd_buf is None or self._kd_buf_n != self._n:
                self._kd_buf = cKDTree(self._pts[self._nkd: self._n], leafsize=64, compact_nodes=False,
                                       balanced_tree=False, boxsize=self._boxsize)
                self._kd_buf_n = self._n
            best_d, j = self._kd_buf.query(q, eps=self.eps)
            best_i = self._nkd + j
            if self._shifts:
                self._images(q, best_d, best_i, self._kd_buf, self._nkd)
        elif b:
            j, best_d = self._scan(q, self._pts[self._nkd: self._n])
            best_i = self._nkd + j
        if self._kd is not None and self._nkd:
            # the buffer's answers bound the search (exact: a query whose KD-tree neighbour is
            # beyond the bound has its nearest point in the buffer)
            bound = float(best_d.max()) * (1 + 1e-9) + 1e-300 if np.isfinite(best_d).all() else np.inf
            d, i = self._kd.query(q, eps=self.eps, distance_upper_bound=bound)
            better = d <= best_d  # ties go to the KD-tree, as before the bound existed
            best_d = np.where(better, d, best_d)
            best_i = np.where(better, i, best_i)
            if self._shifts:
                self._images(q, best_d, best_i, self._kd, 0)
        if self._periodic and self.eps > 0 and searched:
            # an approximate search of the images may miss a nearer image of the point kept,
            # so its distance is measured under the minimum image
            best_d = np.sqrt(self._sqdist(q, self._pts[best_i]))
        return best_i, best_d

    def _images(self, q: np.ndarray, best_d: np.ndarray, best_i: np.ndarray, kd: cKDTree, offset: int) -> None:
        """Finish a search of the (non-periodic) KD-tree ``kd``, whose point j is point
        ``offset + j``, under the minimum-image metric, in place. Stored points and queries lie
        in [0, period), so a point's nearest image is the query shifted by -1, 0 or +1 period
        per periodic axis; a shift by +period on axis a brings no point closer than q_a
        (-period: than period - q_a), so only queries whose best distance exceeds that are
        searched again, bounded by their best distance."""
        axes = self._axes
        for shift in self._shifts:
            rows = np.ones(len(q), dtype=bool)
            for a, sgn in zip(axes, shift):
                if sgn > 0:
                    rows &= q[:, a] < best_d
                elif sgn < 0:
                    rows &= q[:, a] > self.period[a] - best_d
            if not rows.any():
                continue
            r = np.flatnonzero(rows)
            qs = q[r].copy()
            for a, sgn in zip(axes, shift):
                qs[:, a] += sgn * self.period[a]
            d, i = kd.query(qs, eps=self.eps, distance_upper_bound=float(best_d[r].max()) * (1 + 1e-9))
            better = d < best_d[r]
            best_d[r[better]] = d[better]
            best_i[r[better]] = offset + i[better]
