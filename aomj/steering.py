"""Straight-line steering for first-order (kinematic) problems."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Steering:
    """A straight-line steering function for first-order (kinematic) problems: the control is
    the velocity of the planning coordinates, ``speed`` along the straight line to the target.

    AO-RRT makes the steered control one of its k candidates (``steer``), as the paper does on
    its 2-D problems; RRT* needs it to connect nodes; AO-EST never uses it.
    """

    columns: np.ndarray
    actuators: np.ndarray
    speed: float
    nu: int

    def steer(self, x_from: np.ndarray, x_to: np.ndarray, dt: float, max_steps: int
              ) -> tuple[np.ndarray, np.ndarray]:
        """Controls (N, nu) and steps (N,) that drive ``x_from`` toward ``x_to`` in a straight
        line, at most ``max_steps`` steps (so a far target is approached, not reached)."""
        d = x_to[..., self.columns] - x_from[..., self.columns]
        dist = np.linalg.norm(d, axis=-1)
        u = np.zeros(d.shape[:-1] + (self.nu,))
        safe = np.where(dist > 0, dist, 1.0)
        u[..., self.actuators] = d / safe[..., None] * self.speed
        steps = np.clip(np.round(dist / (self.speed * dt)), 1, max_steps).astype(np.int64)
        return u, steps
