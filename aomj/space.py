"""State space: named coordinates of MuJoCo's (qpos, qvel), bounds, SO(2) wrapping and metric.

The planning state ``x`` is a vector of named coordinates picked out of MuJoCo's physics state.
Everything vectorises over leading axes: a batch of states is an array ``(..., n)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

TWO_PI = 2.0 * np.pi

#: the physics state a node keeps and a rollout starts from: time, qpos, qvel, act, ...
STATE_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS


def coordinate_names(model: mujoco.MjModel) -> tuple[list[str], list[str]]:
    """Names of every qpos and qvel coordinate of ``model`` (see the problem-format doc)."""
    qpos_names: list[str] = [""] * model.nq
    qvel_names: list[str] = [""] * model.nv
    for j in range(model.njnt):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or f"joint{j}"
        qa, va = int(model.jnt_qposadr[j]), int(model.jnt_dofadr[j])
        jt = model.jnt_type[j]
        if jt == mujoco.mjtJoint.mjJNT_FREE:
            for k, s in enumerate(("x", "y", "z", "qw", "qx", "qy", "qz")):
                qpos_names[qa + k] = f"{name}.{s}"
            for k, s in enumerate(("vx", "vy", "vz", "wx", "wy", "wz")):
                qvel_names[va + k] = f"{name}.{s}"
        elif jt == mujoco.mjtJoint.mjJNT_BALL:
            for k, s in enumerate(("qw", "qx", "qy", "qz")):
                qpos_names[qa + k] = f"{name}.{s}"
            for k, s in enumerate(("wx", "wy", "wz")):
                qvel_names[va + k] = f"{name}.{s}"
        else:
            qpos_names[qa] = name
            qvel_names[va] = f"{name}.vel"
    return qpos_names, qvel_names


def state_column_names(model: mujoco.MjModel) -> dict[int, str]:
    """Physics-state column (``mjSTATE_PHYSICS``: time, qpos, qvel, act) -> coordinate name, for
    the qpos and qvel columns."""
    qn, vn = coordinate_names(model)
    return {1 + i: n for i, n in enumerate(qn + vn)}


def uniform(rng: np.random.Generator, low: np.ndarray, high: np.ndarray, size: tuple[int, ...]) -> np.ndarray:
    """``rng.uniform(low, high, size)``, the same numbers (numpy computes low + (high - low) * U
    from the same doubles), without its per-element broadcasting loop for array bounds: 2.6x
    faster for a (64, 4) draw, and the planners make several per batch."""
    return low + (high - low) * rng.random(size)


def all_last(a: np.ndarray) -> np.ndarray:
    """``np.all(a, axis=-1)`` for a boolean array, column by column while there are few: numpy's
    reduction over a short last axis (a state's few coordinates) costs several times the ands."""
    if a.shape[-1] > 8:
        return np.all(a, axis=-1)
    out = np.ones(a.shape[:-1], dtype=bool)
    for j in range(a.shape[-1]):
        out &= a[..., j]
    return out


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Wrap angles to [-pi, pi)."""
    return (a + np.pi) % TWO_PI - np.pi


@dataclass(frozen=True)
class StateSpace:
    """The planning state: which physics-state columns, their bounds, wrapping and metric weights.

    Attributes:
        names: planning coordinate names, in order.
        columns: index of each coordinate in MuJoCo's FULLPHYSICS state vector.
        wrap: boolean mask of SO(2) angle coordinates.
        lower, upper: sampling box of each planning coordinate (finite).
        weights: metric weight of each coordinate, d = sqrt(sum w * delta^2).
        check_columns, check_lower, check_upper: feasibility bounds over physics-state columns
            (planning coordinates and any other bounded coordinate); wrapped angles are unbounded.
    """

    names: tuple[str, ...]
    columns: np.ndarray
    wrap: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    weights: np.ndarray
    check_columns: np.ndarray
    check_lower: np.ndarray
    check_upper: np.ndarray

    @property
    def dim(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        return self.names.index(name)

    def project(self, physics_state: np.ndarray) -> np.ndarray:
        """Planning coordinates of physics states ``(..., nstate)``, angles wrapped."""
        x = physics_state[..., self.columns]
        if self.wrap.any():
            x = x.copy()
            x[..., self.wrap] = wrap_angle(x[..., self.wrap])
        return x

    def difference(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """a - b per coordinate, the shortest way round for angles."""
        d = a - b
        if self.wrap.any():
            d[..., self.wrap] = wrap_angle(d[..., self.wrap])
        return d

    def distance(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Weighted metric between broadcastable arrays of states."""
        d = self.difference(a, b)
        return np.sqrt(np.einsum("...i,i,...i->...", d, self.weights, d))

    def in_bounds(self, physics_state: np.ndarray) -> np.ndarray:
        """Whether physics states ``(..., nstate)`` satisfy the feasibility bounds."""
        v = physics_state[..., self.check_columns]
        return all_last((v >= self.check_lower) & (v <= self.check_upper))

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` planning states uniform in the sampling box."""
        return uniform(rng, self.lower, self.upper, (n, self.dim))

    def scale(self, x: np.ndarray) -> np.ndarray:
        """Map planning states to [0, 1]^n by the sampling box (EST's density grids)."""
        return (x - self.lower) / (self.upper - self.lower)

    def embed(self, x: np.ndarray) -> np.ndarray:
        """Euclidean embedding in which the metric is the plain Euclidean distance.

        Non-angle coordinates are scaled by sqrt(w). Angles are kept as wrapped values (scaled),
        which is exact except across the +-pi seam; nearest-neighbour search handles the seam.
        """
        return x * np.sqrt(self.weights)
