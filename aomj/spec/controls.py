"""``[controls]``: the control set (a box from the actuators' ctrlrange, a finite set of
control vectors, per-actuator finite values, a norm bound or shell), the extension durations
and RRT's samples per extension. Without ``duration``, the durations
:func:`aomj.autoconfig.guess` derives from the model and the state bounds.
"""

from __future__ import annotations

import mujoco
import numpy as np

from aomj.controls import ControlSpace
from aomj.spec.fields import Field
from aomj.spec.model import ModelNames


def read_controls(c: Field, names: ModelNames, duration: tuple[float, float] | None = None) -> ControlSpace:
    """Read ``[controls]``; ``duration``: the (shortest, longest) extension in seconds used when
    the table has no ``duration`` (without it a missing one is an error)."""
    c.table(required=True).keys({"type", "lower", "upper", "values", "discrete", "duration", "max_norm",
                                 "min_norm", "samples"})
    m = names.model
    if m.nu == 0:
        raise c.err("the model has no actuators")
    acts = names.actuators
    kind = c["type"].choice(["box", "discrete"], "box")
    lower = np.where(m.actuator_ctrllimited, m.actuator_ctrlrange[:, 0], -np.inf)
    upper = np.where(m.actuator_ctrllimited, m.actuator_ctrlrange[:, 1], np.inf)
    values = None
    discrete: list[np.ndarray | None] = [None] * m.nu
    if kind == "discrete":
        rows = c["values"].items(nonempty=True, what="a list of control vectors")
        values = np.array([(row if isinstance(row.value, list) else _as_list(row)).numbers(m.nu) for row in rows])
    else:
        if c.has("lower"):
            lower = c["lower"].numbers(m.nu)
        if c.has("upper"):
            upper = c["upper"].numbers(m.nu)
        for k, v in c["discrete"].table().entries():
            if k not in acts:
                raise c["discrete"].unknown("actuator", k, acts)
            vals = v.numbers()
            if not len(vals):
                raise v.err("empty list of values")
            discrete[acts.index(k)] = vals
        for i in range(m.nu):
            if discrete[i] is None and not (np.isfinite(lower[i]) and np.isfinite(upper[i])):
                raise c.err(f"actuator {acts[i]!r} has no ctrlrange; give controls.lower/upper")
            if discrete[i] is None and upper[i] < lower[i]:
                raise c["upper"].err(f"inverted range for actuator {acts[i]!r}")
    _check_ctrlrange(c, m, acts, values, discrete, lower, upper)
    max_norm = c["max_norm"].number(positive=True) if c.has("max_norm") else None
    min_norm = None
    if c.has("min_norm"):
        f = c["min_norm"]
        min_norm = f.number()
        if max_norm is None or not 0 <= min_norm <= max_norm:
            raise f.err("needs controls.max_norm and 0 <= min_norm <= max_norm")
        if kind == "discrete" or any(v is not None for v in discrete):
            raise f.err("only for continuous box controls")
        # some direction must reach min_norm inside the box, or sampling could never end
        reach = np.sqrt(np.sum(np.maximum(np.abs(lower), np.abs(upper)) ** 2))
        if min_norm > reach:
            raise f.err(f"no control in the box has norm >= {min_norm:g}")
    dur = c["duration"]
    if dur.present:
        dmin, dmax = dur.range(allow_equal=True)
    elif duration is not None:
        dmin, dmax = duration
    else:
        raise dur.err("missing: extension duration range [min, max] in seconds")
    if dmin < 0:
        raise dur.err("durations must be >= 0")
    dt = float(m.opt.timestep)
    max_steps = int(round(dmax / dt))
    if max_steps < 1:
        raise dur.err(f"longest duration {dmax:g} s is shorter than the timestep {dt:g} s")
    min_steps = max(1, int(round(dmin / dt)))
    samples = c["samples"].integer(1, minimum=1)
    return ControlSpace(actuators=tuple(acts), lower=np.asarray(lower, float), upper=np.asarray(upper, float),
                        discrete=tuple(discrete), values=values, max_norm=max_norm, min_steps=min_steps,
                        max_steps=max_steps, dt=dt, samples=samples, min_norm=min_norm)


def _as_list(row: Field) -> Field:
    """A single number written for a one-actuator control vector."""
    return Field(row.src, row.path, [row.value])


def _check_ctrlrange(c: Field, m: mujoco.MjModel, acts: list[str], values: np.ndarray | None,
                     discrete: list[np.ndarray | None], lower: np.ndarray, upper: np.ndarray) -> None:
    """MuJoCo clamps ctrl to a limited actuator's ctrlrange: a control outside it would be
    applied as another one than the planner (and its control-effort cost) believes."""
    lim = m.actuator_ctrllimited.astype(bool)
    clo, chi = m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1]
    eps = 1e-12 * np.maximum(1.0, np.abs(m.actuator_ctrlrange).max(axis=1))

    def check(v: np.ndarray, i: int, f: Field) -> None:
        if lim[i] and ((v < clo[i] - eps[i]).any() or (v > chi[i] + eps[i]).any()):
            raise f.err(f"values {np.asarray(v).tolist()} of actuator {acts[i]!r} lie outside its "
                        f"ctrlrange [{clo[i]:g}, {chi[i]:g}] (MuJoCo would clamp them)")

    for i in range(m.nu):
        if values is not None:
            check(values[:, i], i, c["values"])
        elif discrete[i] is not None:
            check(discrete[i], i, c["discrete"][acts[i]])  # type: ignore[arg-type]
        else:
            check(np.array([lower[i], upper[i]]), i, c["lower"] if c.has("lower") else c["upper"])
