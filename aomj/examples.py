"""Callables used by the bundled example problems (``models/*.toml``).

``flappy_lower_half_length`` is the second Flappy cost of Hauser & Zhou: the distance
travelled only while in the lower half of the screen (y < 300 px). It is referenced from
``models/flappy_low.toml`` as ``aomj.examples:flappy_lower_half_length``.
"""

from __future__ import annotations

import numpy as np

#: Screen height / 2 in px: steps that start below this altitude are charged.
FLAPPY_LOWER_HALF_Y = 300.0


def flappy_lower_half_length(x0, x1, u, dt):
    """Per-step cost for Flappy's lower-half objective.

    ``x0`` and ``x1`` are ``(B, T, n)`` planning states before and after each step, in the
    order of ``state.coordinates`` (``["x", "y", "y.vel"]``); ``u`` (``(B, nu)``) and ``dt``
    are unused. Returns ``(B, T)``: the Euclidean (x, y) length of each step, counted only when
    the step starts with ``y < 300``, else 0.
    """
    x0 = np.asarray(x0, dtype=float)
    x1 = np.asarray(x1, dtype=float)
    d = x1[..., :2] - x0[..., :2]
    length = np.sqrt(d[..., 0] ** 2 + d[..., 1] ** 2)
    return np.where(x0[..., 1] < FLAPPY_LOWER_HALF_Y, length, 0.0)
