"""Goal regions: a box or a ball over named planning coordinates, or a site within a radius."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aomj.space import uniform, wrap_angle


@dataclass(frozen=True)
class Goal:
    """A goal region G in the planning state space (or in a site's position).

    kind "box": ``|x_i - center_i| <= half_i`` over ``columns`` (wrapped for angles).
    kind "ball": ``sum_i w_i (x_i - center_i)^2 <= radius^2`` over ``columns``.
    kind "site": ``|p_site - center| <= radius``, where ``p_site`` comes from the site features.

    Attributes:
        kind: "box", "ball" or "site".
        columns: planning-coordinate indices the region constrains (site: indices into the
            site features, three per site).
        center: region centre over ``columns``.
        half: box half-widths (box only).
        radius: ball/site radius.
        weights: metric weights over ``columns`` (ball only).
        wrap: which of ``columns`` are angles.
        site: site name (site goals).
    """

    kind: str
    columns: np.ndarray
    center: np.ndarray
    half: np.ndarray | None = None
    radius: float = 0.0
    weights: np.ndarray | None = None
    wrap: np.ndarray | None = None
    site: str | None = None

    def _delta(self, v: np.ndarray) -> np.ndarray:
        d = v[..., self.columns] - self.center
        if self.wrap is not None and self.wrap.any():
            d[..., self.wrap] = wrap_angle(d[..., self.wrap])
        return d

    def contains(self, x: np.ndarray, sites: np.ndarray | None = None) -> np.ndarray:
        """Membership of planning states ``x (..., n)`` (and site features for site goals)."""
        if self.kind == "site":
            assert sites is not None
            return np.linalg.norm(sites[..., self.columns] - self.center, axis=-1) <= self.radius
        d = self._delta(x)
        if self.kind == "box":
            assert self.half is not None
            return np.all(np.abs(d) <= self.half, axis=-1)
        assert self.weights is not None
        return np.einsum("...i,i,...i->...", d, self.weights, d) <= self.radius**2

    def distance(self, v: np.ndarray, sub: np.ndarray) -> np.ndarray:
        """A lower bound on the Euclidean distance, over the goal columns listed in ``sub``
        (positions within ``columns``), from ``v`` to the region. Used by straight-line heuristics.
        """
        if self.kind == "site":
            return np.maximum(np.linalg.norm(v[..., self.columns] - self.center, axis=-1) - self.radius, 0.0)
        d = self._delta(v)[..., sub]
        if self.kind == "box":
            assert self.half is not None
            return np.linalg.norm(np.maximum(np.abs(d) - self.half[sub], 0.0), axis=-1)
        assert self.weights is not None
        # a ball point has sum_sub w_i d_i^2 <= r^2, so its Euclidean offset over sub is <= r / sqrt(min w)
        reach = self.radius / np.sqrt(np.min(self.weights[sub]))
        return np.maximum(np.linalg.norm(d, axis=-1) - reach, 0.0)

    def sample(self, rng: np.random.Generator, n: int, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
        """``n`` planning states biased into the goal: uniform in the sampling box, then the goal
        coordinates drawn inside the region (box: uniform; ball: uniform in the weighted ball)."""
        x = uniform(rng, lower, upper, (n, len(lower)))
        if self.kind == "site":
            return x
        k = len(self.columns)
        if self.kind == "box":
            assert self.half is not None
            off = uniform(rng, -self.half, self.half, (n, k))
        else:
            assert self.weights is not None
            g = rng.standard_normal((n, k))
            g /= np.linalg.norm(g, axis=1, keepdims=True)
            r = self.radius * rng.uniform(size=(n, 1)) ** (1.0 / k)
            off = g * r / np.sqrt(self.weights)
        v = self.center + off
        if self.wrap is not None and self.wrap.any():
            v[:, self.wrap] = wrap_angle(v[:, self.wrap])
        x[:, self.columns] = np.clip(v, lower[self.columns], upper[self.columns])
        return x
