"""Goal regions: boxes and balls over named planning coordinates, an entity's position (with
optional speed, orientation and yaw conditions) against a fixed point or another entity,
unions and intersections of goals, and a user's Python function.

Every goal answers three questions about planning states ``x (..., n)`` and their features
``sites (..., nfeat)`` (:mod:`aomj.features`): :meth:`Goal.contains` (membership),
:meth:`Goal.distance_to` (how far outside, 0 inside: goal biasing) and :meth:`Goal.sample`
(planning states drawn toward the goal: RRT's goal bias).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from aomj.errors import ProblemError
from aomj.space import all_last, uniform, wrap_angle

_NONE = np.zeros(0, dtype=np.int64)


class Goal(ABC):
    """A goal region G in the planning state space and the features.

    Attributes:
        kind: "box", "ball", "site" (an entity's position within a radius of a fixed point),
            "position" (the general entity goal), "any", "all" or "callable".
        columns: the planning coordinates a box or ball constrains; for "site" and "position"
            goals the feature columns of the entity's position; empty otherwise.
        state_columns: the planning coordinates the region constrains (what a sample draws).
        center, radius: the region's centre and radius where it has them (empty, 0 otherwise).
        wrap: which of ``columns`` are angles (box and ball goals).
    """

    kind: str
    columns: np.ndarray
    center: np.ndarray
    radius: float
    wrap: np.ndarray | None

    @property
    def state_columns(self) -> np.ndarray:
        return _NONE

    @abstractmethod
    def contains(self, x: np.ndarray, sites: np.ndarray | None = None) -> np.ndarray:
        """Membership of planning states ``x (..., n)`` with their features ``sites (..., nfeat)``."""

    @abstractmethod
    def distance_to(self, x: np.ndarray, sites: np.ndarray) -> np.ndarray:
        """How far ``(x, sites)`` lies outside the region (0 inside), shape ``x.shape[:-1]``."""

    def residual(self, x: np.ndarray, sites: np.ndarray, edge: float | None = None) -> np.ndarray:
        """How far ``(x, sites)`` lies from the goal as a vector to drive to zero, (..., r): this
        goal's distance (:meth:`distance_to`, 0 inside) as one row. A box or ball gives its
        offset from the centre in units of its size instead (see :meth:`BoxGoal.residual`)."""
        return self.distance_to(x, sites)[..., None]

    def distance(self, v: np.ndarray, sub: np.ndarray) -> np.ndarray:
        """A lower bound on the Euclidean distance from ``v`` to the region over the goal columns
        listed in ``sub`` (positions within ``columns``); ``v`` holds planning states, or features
        for "site" and "position" goals. What straight-line heuristics measure."""
        raise ProblemError(f"a {self.kind!r} goal has no straight-line distance; use distance_to")

    def sample(self, rng: np.random.Generator, n: int, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
        """``n`` planning states drawn toward the goal: uniform in the sampling box, with the
        coordinates the region constrains drawn inside it."""
        return uniform(rng, lower, upper, (n, len(lower)))


def _delta(v: np.ndarray, columns: np.ndarray, center: np.ndarray, wrap: np.ndarray | None) -> np.ndarray:
    d = v[..., columns] - center
    if wrap is not None and wrap.any():
        d[..., wrap] = wrap_angle(d[..., wrap])
    return d


@dataclass(frozen=True)
class BoxGoal(Goal):
    """``|x_i - center_i| <= half_i`` over ``columns`` (the shorter way round for angles)."""

    columns: np.ndarray
    center: np.ndarray
    half: np.ndarray
    wrap: np.ndarray | None = None
    kind: str = field(default="box", init=False)
    radius: float = field(default=0.0, init=False)

    @property
    def state_columns(self) -> np.ndarray:
        return self.columns

    def contains(self, x: np.ndarray, sites: np.ndarray | None = None) -> np.ndarray:
        return all_last(np.abs(_delta(x, self.columns, self.center, self.wrap)) <= self.half)

    def distance(self, v: np.ndarray, sub: np.ndarray) -> np.ndarray:
        d = _delta(v, self.columns, self.center, self.wrap)[..., sub]
        return np.linalg.norm(np.maximum(np.abs(d) - self.half[sub], 0.0), axis=-1)

    def distance_to(self, x: np.ndarray, sites: np.ndarray) -> np.ndarray:
        return self.distance(x, np.arange(len(self.columns)))

    def residual(self, x: np.ndarray, sites: np.ndarray, edge: float | None = None) -> np.ndarray:
        """Each coordinate's offset from the centre in units of its half-width, (..., k); driven
        to zero it aims at the centre. With ``edge`` (in (0, 1]) only how far past ``edge`` of
        the way to the boundary each lies (0 there and inside): the least change into the box."""
        r = _delta(x, self.columns, self.center, self.wrap) / self.half
        if edge is None:
            return r
        return np.sign(r) * np.maximum(np.abs(r) - edge, 0.0)

    def sample(self, rng: np.random.Generator, n: int, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
        x = uniform(rng, lower, upper, (n, len(lower)))
        v = self.center + uniform(rng, -self.half, self.half, (n, len(self.columns)))
        return _place(x, v, self.columns, self.wrap, lower, upper)


@dataclass(frozen=True)
class BallGoal(Goal):
    """``sum_i w_i (x_i - center_i)^2 <= radius^2`` over ``columns``."""

    columns: np.ndarray
    center: np.ndarray
    radius: float
    weights: np.ndarray
    wrap: np.ndarray | None = None
    kind: str = field(default="ball", init=False)

    @property
    def state_columns(self) -> np.ndarray:
        return self.columns

    def contains(self, x: np.ndarray, sites: np.ndarray | None = None) -> np.ndarray:
        d = _delta(x, self.columns, self.center, self.wrap)
        return np.einsum("...i,i,...i->...", d, self.weights, d) <= self.radius**2

    def distance(self, v: np.ndarray, sub: np.ndarray) -> np.ndarray:
        d = _delta(v, self.columns, self.center, self.wrap)[..., sub]
        # a ball point has sum_sub w_i d_i^2 <= r^2, so its Euclidean offset over sub is <= r / sqrt(min w)
        reach = self.radius / np.sqrt(np.min(self.weights[sub]))
        return np.maximum(np.linalg.norm(d, axis=-1) - reach, 0.0)

    def distance_to(self, x: np.ndarray, sites: np.ndarray) -> np.ndarray:
        return self.distance(x, np.arange(len(self.columns)))

    def residual(self, x: np.ndarray, sites: np.ndarray, edge: float | None = None) -> np.ndarray:
        """The offset from the centre in units of the radius (sqrt(w) d / radius), (..., k);
        driven to zero it aims at the centre. With ``edge`` (in (0, 1]) one row: how far past
        ``edge`` of the way to the boundary the state lies (0 there and inside)."""
        r = _delta(x, self.columns, self.center, self.wrap) * np.sqrt(self.weights) / self.radius
        if edge is None:
            return r
        return np.maximum(np.linalg.norm(r, axis=-1) - edge, 0.0)[..., None]

    def sample(self, rng: np.random.Generator, n: int, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
        x = uniform(rng, lower, upper, (n, len(lower)))
        k = len(self.columns)
        g = rng.standard_normal((n, k))
        g /= np.linalg.norm(g, axis=1, keepdims=True)
        r = self.radius * rng.uniform(size=(n, 1)) ** (1.0 / k)
        return _place(x, self.center + g * r / np.sqrt(self.weights), self.columns, self.wrap, lower, upper)


def _place(x: np.ndarray, v: np.ndarray, columns: np.ndarray, wrap: np.ndarray | None, lower: np.ndarray,
           upper: np.ndarray) -> np.ndarray:
    """``x`` with its ``columns`` set to ``v`` (angles wrapped), clipped to the sampling box."""
    if wrap is not None and wrap.any():
        v[:, wrap] = wrap_angle(v[:, wrap])
    x[:, columns] = np.clip(v, lower[columns], upper[columns])
    return x


def quat_angle(q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """The rotation angle (rad, in [0, pi]) between unit quaternions ``(..., 4)``."""
    dot = np.abs(np.einsum("...i,...i->...", q1, q2))
    return 2.0 * np.arccos(np.minimum(dot, 1.0))


def quat_yaw(q: np.ndarray) -> np.ndarray:
    """The heading about world z of a frame with unit quaternion ``q (..., 4)`` (w, x, y, z):
    the angle of its x axis projected on the horizontal plane."""
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


@dataclass(frozen=True)
class PositionGoal(Goal):
    """An entity's position within ``radius`` of a target (a fixed point or another entity's
    position, both read from the features, so a moving target moves the region), measured
    over the world ``axes`` that count; optionally also its linear speed relative to the
    target at most ``max_speed``, its orientation within an angle of a target quaternion, and
    its yaw (heading about world z) within a tolerance of a target angle. Orientation and yaw
    targets may be another entity's too.

    A goal with a fixed target point, all three axes and no other condition is a "site" goal
    (the same region as the site goals of earlier specs); any other is a "position" goal.

    Attributes:
        entity: the entity, as the spec writes it (``site:tip``).
        columns: feature columns of the entity's position.
        center: the fixed target point (with ``target_columns`` None).
        target_columns: feature columns of the target entity's position, or None.
        axes: (3,) which world axes count.
        speed_columns, target_speed_columns, max_speed: the speed condition (linear velocity
            feature columns of the entity and of the target entity, or None).
        quat_columns: feature columns of the entity's orientation (with an orientation or yaw
            condition).
        orientation, orientation_columns, orientation_tolerance: a fixed target quaternion, or
            the target entity's orientation columns, and the largest angle to it (rad).
        yaw, yaw_columns, yaw_tolerance: a fixed target heading (rad), or the target entity's
            orientation columns, and the largest difference (rad).
    """

    entity: str
    columns: np.ndarray
    center: np.ndarray
    radius: float
    target_columns: np.ndarray | None = None
    axes: np.ndarray = field(default_factory=lambda: np.ones(3, dtype=bool))
    speed_columns: np.ndarray | None = None
    target_speed_columns: np.ndarray | None = None
    max_speed: float | None = None
    quat_columns: np.ndarray | None = None
    orientation: np.ndarray | None = None
    orientation_columns: np.ndarray | None = None
    orientation_tolerance: float | None = None
    yaw: float | None = None
    yaw_columns: np.ndarray | None = None
    yaw_tolerance: float | None = None
    wrap: np.ndarray | None = field(default=None, init=False)
    kind: str = field(default="position", init=False)

    def __post_init__(self) -> None:
        plain = (self.target_columns is None and bool(self.axes.all()) and self.max_speed is None
                 and self.orientation_tolerance is None and self.yaw_tolerance is None)
        object.__setattr__(self, "kind", "site" if plain else "position")

    def _offset(self, sites: np.ndarray) -> np.ndarray:
        """The entity's distance to the target over the axes that count."""
        t = self.center if self.target_columns is None else sites[..., self.target_columns]
        e = sites[..., self.columns] - t
        if not self.axes.all():
            e = e[..., self.axes]
        return np.linalg.norm(e, axis=-1)

    def _excess(self, sites: np.ndarray) -> list[np.ndarray]:
        """How far each condition is from holding (0 where it holds)."""
        out = [np.maximum(self._offset(sites) - self.radius, 0.0)]
        if self.max_speed is not None and self.speed_columns is not None:
            v = sites[..., self.speed_columns]
            if self.target_speed_columns is not None:
                v = v - sites[..., self.target_speed_columns]
            out.append(np.maximum(np.linalg.norm(v, axis=-1) - self.max_speed, 0.0))
        if self.orientation_tolerance is not None and self.quat_columns is not None:
            q = sites[..., self.quat_columns]
            qt = self.orientation if self.orientation_columns is None else sites[..., self.orientation_columns]
            assert qt is not None
            out.append(np.maximum(quat_angle(q, qt) - self.orientation_tolerance, 0.0))
        if self.yaw_tolerance is not None and self.quat_columns is not None:
            yaw = quat_yaw(sites[..., self.quat_columns])
            yt = self.yaw if self.yaw_columns is None else quat_yaw(sites[..., self.yaw_columns])
            out.append(np.maximum(np.abs(wrap_angle(yaw - yt)) - self.yaw_tolerance, 0.0))
        return out

    def contains(self, x: np.ndarray, sites: np.ndarray | None = None) -> np.ndarray:
        assert sites is not None
        if self.kind == "site":
            return self._offset(sites) <= self.radius
        return np.all(np.stack([e <= 0.0 for e in self._excess(sites)]), axis=0)

    def distance(self, v: np.ndarray, sub: np.ndarray) -> np.ndarray:
        """The position part of :meth:`distance_to` (``v``: features; ``sub`` is not used)."""
        return np.maximum(self._offset(v) - self.radius, 0.0)

    def distance_to(self, x: np.ndarray, sites: np.ndarray) -> np.ndarray:
        """The position's distance outside the radius (m); with other conditions, their
        excesses (m/s, rad) added in quadrature."""
        ex = self._excess(sites)
        if len(ex) == 1:
            return ex[0]
        return np.sqrt(sum(e * e for e in ex))


@dataclass(frozen=True)
class CompoundGoal(Goal):
    """A goal made of goal regions ``parts``; its columns are the union of theirs."""

    parts: Sequence[Goal]
    columns: np.ndarray = field(default_factory=lambda: _NONE, init=False)
    center: np.ndarray = field(default_factory=lambda: np.zeros(0), init=False)
    radius: float = field(default=0.0, init=False)
    wrap: np.ndarray | None = field(default=None, init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "columns", _union(self.parts))

    @property
    def state_columns(self) -> np.ndarray:
        return self.columns


@dataclass(frozen=True)
class AnyGoal(CompoundGoal):
    """The union of goal regions: in the goal when in any of ``parts``."""

    kind: str = field(default="any", init=False)

    def contains(self, x: np.ndarray, sites: np.ndarray | None = None) -> np.ndarray:
        return np.any(np.stack([g.contains(x, sites) for g in self.parts]), axis=0)

    def distance_to(self, x: np.ndarray, sites: np.ndarray) -> np.ndarray:
        return np.min(np.stack([g.distance_to(x, sites) for g in self.parts]), axis=0)

    def sample(self, rng: np.random.Generator, n: int, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
        """Each state drawn from one part, picked uniformly."""
        which = rng.integers(len(self.parts), size=n)
        x = np.empty((n, len(lower)))
        for i, g in enumerate(self.parts):
            rows = np.flatnonzero(which == i)
            if len(rows):
                x[rows] = g.sample(rng, len(rows), lower, upper)
        return x


@dataclass(frozen=True)
class AllGoal(CompoundGoal):
    """The intersection of goal regions: in the goal when in every one of ``parts``."""

    kind: str = field(default="all", init=False)

    def contains(self, x: np.ndarray, sites: np.ndarray | None = None) -> np.ndarray:
        return np.all(np.stack([g.contains(x, sites) for g in self.parts]), axis=0)

    def distance_to(self, x: np.ndarray, sites: np.ndarray) -> np.ndarray:
        """The largest of the parts' distances (a lower bound on the distance to the intersection)."""
        return np.max(np.stack([g.distance_to(x, sites) for g in self.parts]), axis=0)

    def sample(self, rng: np.random.Generator, n: int, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
        """Uniform in the box, then each part's coordinates drawn inside that part in turn."""
        x = uniform(rng, lower, upper, (n, len(lower)))
        for g in self.parts:
            cols = g.state_columns
            if len(cols):
                x[:, cols] = g.sample(rng, n, lower, upper)[:, cols]
        return x


def _union(parts: Sequence[Goal]) -> np.ndarray:
    cols = [g.state_columns for g in parts]
    return np.unique(np.concatenate(cols)).astype(np.int64) if cols else _NONE


GoalFunction = Callable[[np.ndarray, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class CallableGoal(Goal):
    """A user's goal ``function(x, features) -> bool (N,)``, optionally with
    ``distance(x, features) -> (N,) >= 0`` (0 inside), both named by dotted path.

    ``x`` is ``(N, n)`` planning states; ``features`` is ``(N, 3 k)``: the positions of the k
    entities the spec lists in ``goal.entities``, in that order (``(N, 0)`` with none).
    """

    function: GoalFunction
    path: str
    feature_columns: np.ndarray = field(default_factory=lambda: _NONE)
    distance_function: GoalFunction | None = None
    distance_path: str | None = None
    kind: str = field(default="callable", init=False)
    columns: np.ndarray = field(default_factory=lambda: _NONE, init=False)
    center: np.ndarray = field(default_factory=lambda: np.zeros(0), init=False)
    radius: float = field(default=0.0, init=False)
    wrap: np.ndarray | None = field(default=None, init=False)

    def _call(self, f: GoalFunction, path: str, x: np.ndarray, sites: np.ndarray | None) -> np.ndarray:
        lead = x.shape[:-1]
        x2 = x.reshape(-1, x.shape[-1])
        if sites is None:
            sites = np.zeros(lead + (0,))
        s2 = sites[..., self.feature_columns].reshape(len(x2), -1)
        try:
            out = np.asarray(f(x2, s2))
        except Exception as e:
            raise ProblemError(f"goal function {path} failed: {type(e).__name__}: {e}") from e
        if out.shape == (len(x2), 1):
            out = out[:, 0]
        if out.shape != (len(x2),):
            raise ProblemError(f"goal function {path} returned shape {out.shape}, expected {(len(x2),)}")
        return out.reshape(lead)

    def contains(self, x: np.ndarray, sites: np.ndarray | None = None) -> np.ndarray:
        return self._call(self.function, self.path, x, sites).astype(bool)

    def distance_to(self, x: np.ndarray, sites: np.ndarray) -> np.ndarray:
        """The user's distance, or 0 inside and 1 outside where the spec gives none."""
        if self.distance_function is None:
            return np.where(self.contains(x, sites), 0.0, 1.0)
        assert self.distance_path is not None
        d = self._call(self.distance_function, self.distance_path, x, sites).astype(float)
        return np.maximum(d, 0.0)
