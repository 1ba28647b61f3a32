"""Costs: the incremental cost L(x, u) integrated step by step, a terminal cost Phi(x), and an
admissible cost-to-go heuristic h(x).

Each step cost term maps a batch of rollout steps to per-step costs, vectorised:
``term(steps) -> (B, T)``. The cost of an extension is the sum over its steps, so the
state-cost dynamics are c' = L(x, u) exactly as in the paper's Theorem 1, integrated by the
same steps MuJoCo takes.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from aomj.errors import ProblemError
from aomj.goal import Goal
from aomj.space import wrap_angle


def _call_user(path: str, f: Callable[..., np.ndarray], shape: tuple[int, ...], *args: object) -> np.ndarray:
    """Call a user cost/heuristic function and check it returned an array of ``shape``."""
    try:
        out = np.asarray(f(*args), dtype=float)
    except Exception as e:
        raise ProblemError(f"function {path} failed: {type(e).__name__}: {e}") from e
    if out.shape == (*shape, 1):
        out = out[..., 0]  # e.g. (N, 1) for (N,)
    if out.shape != shape:
        raise ProblemError(f"function {path} returned shape {out.shape}, expected {shape}")
    return out


@dataclass
class Steps:
    """A batch of rollout steps: states before (``x0``) and after (``x1``) each step.

    Attributes:
        x0, x1: planning states ``(B, T, n)``.
        s0, s1: features ``(B, T, nfeatures)`` (:mod:`aomj.features`; an empty last axis
            when none are recorded).
        u: the constant control of each extension ``(B, nu)``.
        dt: the model timestep.
    """

    x0: np.ndarray
    x1: np.ndarray
    s0: np.ndarray
    s1: np.ndarray
    u: np.ndarray
    dt: float


class StepCost:
    """Base class of incremental cost terms."""

    description = "cost"

    def __call__(self, steps: Steps) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError

    def cumulative(self, steps: Steps) -> np.ndarray:
        """Running cost after each step, ``(B, T)``: the cost of an extension of k steps is
        ``cumulative(steps)[:, k - 1]``. Planner and replay both accumulate through this."""
        return np.cumsum(self(steps), axis=1)

    def after(self, n: int, dt: float) -> float | None:
        """``cumulative(steps)[:, n - 1]`` where it is the same for every extension and needs no
        states (time: n * dt), else None."""
        return None


class TimeCost(StepCost):
    """Execution time: dt per step."""

    description = "time"

    def __call__(self, steps: Steps) -> np.ndarray:
        return np.full(steps.x0.shape[:2], steps.dt)

    def cumulative(self, steps: Steps) -> np.ndarray:
        # k * dt exactly, not k rounded additions of dt
        B, T = steps.x0.shape[:2]
        return np.broadcast_to(steps.dt * np.arange(1, T + 1, dtype=float), (B, T)).copy()

    def after(self, n: int, dt: float) -> float | None:
        return dt * n


@dataclass
class PathLengthCost(StepCost):
    """Euclidean path length over planning coordinates (angles the short way), or of an
    entity's position (``use_sites``: ``columns`` index the features)."""

    columns: np.ndarray
    wrap: np.ndarray
    use_sites: bool = False
    label: str = ""

    @property
    def description(self) -> str:  # type: ignore[override]
        return f"path length over {self.label}"

    def __call__(self, steps: Steps) -> np.ndarray:
        if self.use_sites:
            d = steps.s1[..., self.columns] - steps.s0[..., self.columns]
        else:
            d = steps.x1[..., self.columns] - steps.x0[..., self.columns]
            if self.wrap.any():
                d[..., self.wrap] = wrap_angle(d[..., self.wrap])
        return np.sqrt(np.einsum("...i,...i->...", d, d))


@dataclass
class ControlEffortCost(StepCost):
    """Control effort: sum_i w_i u_i^2 dt."""

    weights: np.ndarray

    description = "control effort"

    def __call__(self, steps: Steps) -> np.ndarray:
        per = np.einsum("bi,i,bi->b", steps.u, self.weights, steps.u) * steps.dt
        return np.broadcast_to(per[:, None], steps.x0.shape[:2]).copy()


@dataclass
class SumCost(StepCost):
    """A weighted sum of cost terms."""

    terms: Sequence[StepCost]
    weights: Sequence[float]

    @property
    def description(self) -> str:  # type: ignore[override]
        return " + ".join(f"{w:g}*({t.description})" for t, w in zip(self.terms, self.weights))

    def __call__(self, steps: Steps) -> np.ndarray:
        total = np.zeros(steps.x0.shape[:2])
        for t, w in zip(self.terms, self.weights):
            total += w * t(steps)
        return total


@dataclass
class CallableCost(StepCost):
    """A user function ``f(x0, x1, u, dt) -> (B, T)`` named by dotted path."""

    function: Callable[..., np.ndarray]
    path: str

    @property
    def description(self) -> str:  # type: ignore[override]
        return self.path

    def __call__(self, steps: Steps) -> np.ndarray:
        return _call_user(self.path, self.function, steps.x0.shape[:2], steps.x0, steps.x1, steps.u, steps.dt)


class Heuristic:
    """Admissible cost-to-go lower bound h(x) >= 0."""

    description = "none"

    def __call__(self, x: np.ndarray, sites: np.ndarray) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError


@dataclass
class StraightLineHeuristic(Heuristic):
    """scale * Euclidean distance from coordinates (or the goal's entity) to the goal region."""

    goal: Goal
    sub: np.ndarray
    scale: float
    use_sites: bool
    label: str

    @property
    def description(self) -> str:  # type: ignore[override]
        return f"straight line over {self.label}" + (f" x {self.scale:g}" if self.scale != 1 else "")

    def __call__(self, x: np.ndarray, sites: np.ndarray) -> np.ndarray:
        v = sites if self.use_sites else x
        return self.scale * self.goal.distance(v, self.sub)

    def from_start(self, x0: np.ndarray) -> Callable[[np.ndarray], np.ndarray] | None:
        """g(x): scale * the Euclidean distance from planning state ``x0`` to each ``x`` over
        the heuristic's coordinates (angles by the shorter way round): a lower bound on the cost
        of reaching x from x0 by the argument that makes h admissible (no path moves those
        coordinates a distance d for less than scale * d). None for a site heuristic, whose
        value needs the entity's position, which a sampled planning state does not give."""
        if self.use_sites:
            return None
        goal = self.goal
        cols = np.asarray(goal.columns)[self.sub]
        wrap = np.zeros(len(cols), dtype=bool) if goal.wrap is None else np.asarray(goal.wrap)[self.sub]
        start = np.asarray(x0, dtype=float)[cols]
        scale = self.scale

        def g(x: np.ndarray) -> np.ndarray:
            d = x[..., cols] - start
            if wrap.any():
                d[..., wrap] = wrap_angle(d[..., wrap])
            return scale * np.sqrt(np.einsum("...i,...i->...", d, d))

        return g


@dataclass
class CallableHeuristic(Heuristic):
    """A user function ``h(x) -> (N,)`` named by dotted path."""

    function: Callable[[np.ndarray], np.ndarray]
    path: str

    @property
    def description(self) -> str:  # type: ignore[override]
        return self.path

    def __call__(self, x: np.ndarray, sites: np.ndarray) -> np.ndarray:
        return _call_user(self.path, self.function, x.shape[:-1], x)


@dataclass
class Cost:
    """The problem's objective: step cost, optional terminal cost Phi and heuristic h."""

    step: StepCost
    terminal: Callable[[np.ndarray], np.ndarray] | None = None
    terminal_path: str | None = None
    heuristic: Heuristic | None = None
    #: the spec declares h consistent for this cost and model (``heuristic.consistent``)
    declared_consistent: bool = False
    #: the spec declares every path's cost a whole multiple of this (``cost.quantum``)
    declared_quantum: float | None = None

    def quantum(self, dt: float) -> float | None:
        """The spacing of path costs: every path's cost is a whole multiple of it (to rounding),
        so no path costs less than the best one by less than it. Declared (``cost.quantum``),
        or the timestep ``dt`` for a time cost with no terminal cost (an extension is a whole
        number of timesteps); None where it is not known."""
        if self.declared_quantum is not None:
            return self.declared_quantum
        if type(self.step) is TimeCost and self.terminal is None:
            return dt
        return None

    @property
    def description(self) -> str:
        s = self.step.description
        if self.terminal_path:
            s += f" + terminal {self.terminal_path}"
        return s

    def phi(self, x: np.ndarray) -> np.ndarray:
        """Terminal cost of planning states ``(N, n)`` (zeros when there is none)."""
        if self.terminal is None:
            return np.zeros(x.shape[:-1])
        return _call_user(self.terminal_path or "terminal", self.terminal, x.shape[:-1], x)

    @property
    def monotone(self) -> bool:
        """Whether c + h(x) provably never decreases along a rollout (h is *consistent* for the
        step cost: h(x) <= L(x -> x') + h(x') for every step), so an extension whose c + h
        reaches the cost bound can never come back under it.

        Proved here for the one case that needs no knowledge of the dynamics: path length over
        a set of coordinates (or a site) with a straight-line heuristic over some of them (the
        same site), scale <= 1 and no terminal cost. A distance to a region is 1-Lipschitz in
        the Euclidean norm, so h drops by at most the step's length. Anything else (a time
        cost with a speed-scaled heuristic holds only under the model's speed limit) counts
        only where the spec declares it (``heuristic.consistent = true``). A wrong declaration
        cannot make a plan infeasible or misreport its cost; it can only discard extensions
        that would have come back under the bound.
        """
        h, step = self.heuristic, self.step
        if h is None or self.terminal is not None:
            return False
        if self.declared_consistent:
            return True
        if not isinstance(h, StraightLineHeuristic) or h.scale > 1:
            return False
        if not isinstance(step, PathLengthCost) or step.use_sites != h.use_sites:
            return False
        goal = h.goal
        if h.use_sites:  # the same site (the parser requires a site goal on the heuristic's site)
            return bool(np.array_equal(step.columns, goal.columns))
        cols = np.asarray(goal.columns)[h.sub]
        return bool(np.isin(cols, step.columns).all())

    def from_start(self, x0: np.ndarray) -> Callable[[np.ndarray], np.ndarray] | None:
        """A lower bound g(x) on the cost of reaching planning state x from ``x0``, where the
        heuristic gives one (a straight-line heuristic over coordinates, see
        :meth:`StraightLineHeuristic.from_start`); None otherwise. Planners use it to shape
        sampling (never to prune), so a problem whose heuristic is admissible for some other
        reason than a bound on cost per distance still plans correctly."""
        h = self.heuristic
        return h.from_start(x0) if isinstance(h, StraightLineHeuristic) else None

    def h(self, x: np.ndarray, sites: np.ndarray) -> np.ndarray:
        """Heuristic cost-to-go (zeros when there is none)."""
        if self.heuristic is None:
            return np.zeros(x.shape[:-1])
        return self.heuristic(x, sites)
