"""Control space: continuous boxes, finite (bang-bang) sets, mixed, and extension durations.

Controls are constant over one extension; a duration is a whole number of model timesteps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from aomj.space import uniform


@dataclass(frozen=True)
class ControlSpace:
    """Where controls and extension durations are drawn from.

    Attributes:
        actuators: actuator names, in ``ctrl`` order.
        lower, upper: box bounds per actuator (equal for a fixed control).
        discrete: per actuator, the finite values it may take (None: continuous in the box).
        values: a finite set of whole control vectors (``(k, nu)``), or None.
        max_norm: optional bound on the Euclidean norm of the control vector.
        min_norm: optional lower bound on that norm (with ``max_norm``): controls are drawn
            uniformly from the shell min_norm <= |u| <= max_norm inside the box; equal bounds
            give unit-speed directions, the paper's kinematic "control = direction".
        min_steps, max_steps: extension duration range in model timesteps.
        dt: the model timestep.
        samples: candidate controls per extension a planner should try (RRT's k).
    """

    actuators: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    discrete: tuple[np.ndarray | None, ...]
    values: np.ndarray | None
    max_norm: float | None
    min_steps: int
    max_steps: int
    dt: float
    samples: int = 1
    min_norm: float | None = None

    @property
    def dim(self) -> int:
        return len(self.actuators)

    def describe(self) -> str:
        if self.values is not None:
            return "discrete " + " ".join(np.array2string(v, separator=",") for v in self.values)
        parts = []
        for i, a in enumerate(self.actuators):
            d = self.discrete[i]
            if d is not None:
                parts.append(f"{a} in {{{', '.join(f'{v:g}' for v in d)}}}")
            else:
                parts.append(f"{a} in [{self.lower[i]:g}, {self.upper[i]:g}]")
        s = "box " + ", ".join(parts)
        if self.min_norm is not None and self.max_norm is not None:
            s += (f", |u| = {self.max_norm:g}" if self.min_norm == self.max_norm
                  else f", {self.min_norm:g} <= |u| <= {self.max_norm:g}")
        elif self.max_norm is not None:
            s += f", |u| <= {self.max_norm:g}"
        return s

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` controls drawn uniformly from the control set, shape ``(n, nu)``."""
        if self.values is not None:
            return self.values[rng.integers(len(self.values), size=n)].copy()
        if self.min_norm is not None and self.max_norm is not None:
            u = self._shell(rng, n)
        else:
            u = uniform(rng, self.lower, self.upper, (n, self.dim))
        if self.max_norm is not None and self.min_norm is None:
            # rejection sampling keeps the distribution uniform over the ball-box intersection
            bad = np.linalg.norm(u, axis=1) > self.max_norm
            while bad.any():
                u[bad] = uniform(rng, self.lower, self.upper, (int(bad.sum()), self.dim))
                bad = np.linalg.norm(u, axis=1) > self.max_norm
        for i, vals in enumerate(self.discrete):
            if vals is not None:
                u[:, i] = vals[rng.integers(len(vals), size=n)]
        return u

    def _shell(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """Uniform in {min_norm <= |u| <= max_norm} within the box (rejection on the box)."""
        d = self.dim
        lo, hi = self.min_norm, self.max_norm
        assert lo is not None and hi is not None
        out = np.empty((n, d))
        todo = np.arange(n)
        while len(todo):
            g = rng.standard_normal((len(todo), d))
            g /= np.linalg.norm(g, axis=1, keepdims=True)
            r = rng.uniform(lo**d, hi**d, size=(len(todo), 1)) ** (1.0 / d)
            v = g * r
            inside = np.all((v >= self.lower) & (v <= self.upper), axis=1)
            out[todo[inside]] = v[inside]
            todo = todo[~inside]
        return out

    def perturb(self, rng: np.random.Generator, u: np.ndarray, noise: float) -> np.ndarray:
        """Controls near ``u`` (shape ``(n, nu)``): each continuous actuator moved by Gaussian
        noise of ``noise`` times its range, then put back into the control set (a norm bound
        rescales the vector onto it, the box clips). Discrete actuators and finite sets keep
        ``u``'s values."""
        u = np.asarray(u, dtype=np.float64).reshape(-1, self.dim)
        out = u.copy()
        cont = np.array([d is None for d in self.discrete], dtype=bool)
        if self.values is not None or not cont.any():
            return out
        width = (self.upper - self.lower)[cont]
        out[:, cont] += noise * width * rng.standard_normal((len(out), int(cont.sum())))
        if self.max_norm is not None:
            r = np.linalg.norm(out, axis=1, keepdims=True)
            lo = self.min_norm if self.min_norm is not None else 0.0
            out *= np.clip(r, lo, self.max_norm) / np.maximum(r, 1e-300)
        np.clip(out, self.lower, self.upper, out=out)
        out[:, ~cont] = u[:, ~cont]  # the norm's rescaling must not move discrete values
        return out

    def sample_steps(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` extension durations in whole timesteps, uniform over the duration range."""
        return rng.integers(self.min_steps, self.max_steps + 1, size=n)
