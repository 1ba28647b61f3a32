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


#: Smallest energy per unit mass m L^2 of a goal state (within 0.1 rad of inverted, any
#: |omega| <= 0.5): 9.8 (1 + cos 0.1) J/kg.
PENDULUM_GOAL_ENERGY = 9.8 * (1.0 + np.cos(0.1))
#: Bound on d sqrt(E) / dt used by :func:`pendulum_energy_heuristic`, in sqrt(J/kg) per s.
PENDULUM_SQRT_ENERGY_RATE = 1.75


def pendulum_energy_heuristic(x):
    """Admissible time-to-go for the pendulum swing-up (``models/pendulum.toml``).

    ``x`` is ``(N, 2)`` = (theta, omega). The energy E = omega^2 / 2 + 9.8 (1 - cos theta) must
    rise to at least ``PENDULUM_GOAL_ENERGY``; the torque's power is tau * omega with
    |tau| <= 2 and omega^2 <= 2 E, so d sqrt(E) / dt = tau omega / (2 sqrt E) <= sqrt(2) in
    continuous time. MuJoCo's semi-implicit Euler at 0.01 s lets sqrt(E) rise by up to 1.631
    per simulated second in one step (measured over a 4001 x 4001 grid of the state bounds,
    every torque), so the rate used is 1.75: h drops by less than one timestep per step
    everywhere (consistent), h = 0 on the goal, hence h never overestimates the time to go.
    h(start) = 2.53 s against an optimum of about 5.43 s.
    """
    x = np.asarray(x, dtype=float)
    energy = 0.5 * x[..., 1] ** 2 + 9.8 * (1.0 - np.cos(x[..., 0]))
    return np.maximum(0.0, np.sqrt(PENDULUM_GOAL_ENERGY) - np.sqrt(energy)) / PENDULUM_SQRT_ENERGY_RATE
