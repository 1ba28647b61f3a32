"""Shooting: a path's states as a function of its segments' controls, and damped Gauss-Newton steps.

A path of m segments (a constant control held for a whole number of timesteps each) from one
physics state is a function of its controls: :func:`shoot` rolls V such control sequences out
in one batch per segment (:meth:`aomj.propagate.Propagator.prefix`: plain MuJoCo, no
feasibility checks), and returns the states at every segment's end. :func:`linearize` turns one
sequence and its finite-difference neighbours (one member per free control, all in the same
batches) into the Jacobian of the segment-end states, or of any function of them such as a
goal's residual (:meth:`aomj.goal.Goal.residual`: how far a state is from the goal, as a vector
to drive to zero); :func:`damped_step` is the damped least-squares step on a linearization,
within bounds on the controls and linear bounds on the states.

Nothing here decides what a path is for: :mod:`aomj.planners.refine` shortens a path and
repairs its miss with these, and a first-solution strategy could aim a rollout at the goal.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from aomj.propagate import Propagator

__all__ = ["Linearization", "Shot", "damped_step", "forward_differences", "linearize", "shoot"]


class Shot(NamedTuple):
    """V control sequences rolled out: per member and segment end (V, m, ...)."""

    state: np.ndarray  # (V, m, nstate) physics states
    x: np.ndarray  # (V, m, n) planning states
    cost: np.ndarray  # (V, m) accumulated costs
    sites: np.ndarray  # (V, m, nfeatures) site features


def shoot(prop: Propagator, state: np.ndarray, cost: float, controls: np.ndarray, steps: np.ndarray) -> Shot:
    """Roll out V control sequences of m segments from one physics ``state`` (accumulated cost
    ``cost``): ``controls`` (V, m, nu), ``steps`` (m,) or (V, m) timesteps per segment (>= 1).
    Members that agree on their first segments share those segments' rollouts."""
    controls = np.asarray(controls, dtype=np.float64)
    V, m, nu = controls.shape
    steps = np.broadcast_to(np.asarray(steps, dtype=np.int64), (V, m))
    s = np.repeat(np.asarray(state, dtype=np.float64)[None], V, axis=0)
    c = np.full(V, float(cost))
    out_s, out_x, out_c, out_f = [], [], [], []
    history = np.concatenate([controls.reshape(V, m * nu), steps.astype(np.float64)], axis=1)
    order = np.concatenate([np.arange(m * nu).reshape(m, nu), m * nu + np.arange(m)[:, None]], axis=1)
    for j in range(m):
        # members whose controls and steps agree up to this segment share its end: roll one each
        _, first, back = np.unique(history[:, order[: j + 1].reshape(-1)], axis=0, return_index=True,
                                   return_inverse=True)
        back = back.reshape(-1)
        s, x, c, f = prop.prefix(s[first], c[first], controls[first, j], steps[first, j])
        s, x, c, f = s[back], x[back], c[back], f[back]
        out_s.append(s)
        out_x.append(x)
        out_c.append(c)
        out_f.append(f)
    return Shot(np.stack(out_s, 1), np.stack(out_x, 1), np.stack(out_c, 1), np.stack(out_f, 1))


class Linearization(NamedTuple):
    """A control sequence's segment-end states and their derivatives along free directions."""

    shot: Shot  # member 0: the sequence itself; member 1 + i: moved along direction i
    segment: np.ndarray  # (p,) the segment each free direction moves
    direction: np.ndarray  # (p, nu) the direction, times its finite-difference step

    def jacobian(self, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``values`` (p + 1, r): any function of the members' shot, one row per member;
        returns its value at the sequence (r,) and its Jacobian (r, p) by forward differences
        (per unit of each direction's step): :func:`forward_differences`."""
        return forward_differences(values)


def forward_differences(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``values`` (p + 1, r) of members whose first is the base and member 1 + i the base moved
    one step along direction i: the base's value (r,) and the Jacobian (r, p) per unit step."""
    f0 = values[0]
    return f0, (values[1:] - f0[None]).T


def linearize(prop: Propagator, state: np.ndarray, cost: float, controls: np.ndarray, steps: np.ndarray,
              segment: np.ndarray, direction: np.ndarray) -> Linearization:
    """The sequence ``controls`` (m, nu) held for ``steps`` (m,) from ``state``, and one
    neighbour per free direction: segment ``segment[i]``'s control moved by ``direction[i]``
    (the finite-difference step itself: its length sets the difference's scale), all in one
    :func:`shoot` batch of p + 1 members."""
    controls = np.asarray(controls, dtype=np.float64)
    segment = np.asarray(segment, dtype=np.int64).reshape(-1)
    direction = np.asarray(direction, dtype=np.float64).reshape(len(segment), controls.shape[1])
    batch = np.repeat(controls[None], len(segment) + 1, axis=0)
    batch[1 + np.arange(len(segment)), segment] += direction
    return Linearization(shoot(prop, state, cost, batch, steps), segment, direction)


def damped_step(jac: np.ndarray, residual: np.ndarray, damping: float, lower: np.ndarray, upper: np.ndarray,
                a: np.ndarray | None = None, b: np.ndarray | None = None, passes: int = 4) -> np.ndarray:
    """The step ``du`` (p,) that minimises ``|residual + jac du|^2 + damping * s |du|^2`` (``s``:
    the mean of ``jac``'s squared column norms, so ``damping`` is scale-free; 0: plain
    Gauss-Newton) within ``lower <= du <= upper`` and, nearly, ``a du <= b``.

    Bounded least squares (SciPy's ``lsq_linear``, exact on the bounds: a linear system's one
    step lands on its target where no bound binds); each row of ``a`` the step violates then
    joins as a stiff equation ``a_i du = b_i``, and the problem is solved again, up to
    ``passes`` times (a row once binding stays so: an active set that only grows).
    """
    from scipy.optimize import lsq_linear

    jac = np.asarray(jac, dtype=np.float64)
    r = np.asarray(residual, dtype=np.float64).reshape(-1)
    p = jac.shape[1]
    if p == 0:
        return np.zeros(0)
    scale = float(np.mean(np.sum(jac * jac, axis=0)))
    lam = damping * max(scale, 1e-300)
    base = np.concatenate([jac, np.sqrt(lam) * np.eye(p)]) if lam > 0 else jac
    rhs = np.concatenate([-r, np.zeros(p)]) if lam > 0 else -r
    n_rows = 0 if a is None or b is None else len(a)
    active = np.zeros(n_rows, dtype=bool)
    stiff = 1e3 * np.sqrt(max(scale, 1e-300))
    lo, hi = np.minimum(lower, upper), np.maximum(lower, upper)
    free = lo < hi
    du = np.clip(np.zeros(p), lo, hi)
    for _ in range(passes):
        m, y = base, rhs
        if active.any():
            assert a is not None and b is not None
            norm = np.linalg.norm(a[active], axis=1, keepdims=True)
            w = stiff / np.maximum(norm, 1e-300)
            m = np.concatenate([m, w * a[active]])
            y = np.concatenate([y, w[:, 0] * b[active]])
        du = lo.copy()
        if free.any():
            fixed = ~free
            sol = lsq_linear(m[:, free], y - m[:, fixed] @ lo[fixed], bounds=(lo[free], hi[free]),
                             method="bvls")
            du[free] = sol.x
        if not n_rows:
            break
        assert a is not None and b is not None
        bad = (a @ du > b + 1e-12 * (1.0 + np.abs(b))) & ~active
        if not bad.any():
            break
        active |= bad
    return np.clip(du, lo, hi)
