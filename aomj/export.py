"""A trajectory's replayed states, one row per timestep, for other tools: CSV or NPZ.

The rows are exactly the states :func:`aomj.replay` produces (plain ``mujoco.mj_step`` from the
start state), the start state included: the time since the start, qpos, qvel, the actuator
activations (models with stateful actuators only) and ctrl, the control held from that state to
the next (the last row repeats the last control).

Columns are named as in problem specs (:func:`aomj.space.coordinate_names`): a joint's
coordinates (``q``, ``q.vel``; ``j.x`` ... ``j.qz`` and ``j.vx`` ... ``j.wz`` for a free
joint), then ``<actuator>.act`` and ``<actuator>.ctrl``.

* CSV: a header row with the column names, then one row per state; numbers written so that
  they read back to the same doubles.
* NPZ: arrays ``time`` (T,), ``qpos`` (T, nq), ``qvel`` (T, nv), ``act`` (T, na), ``ctrl``
  (T, nu), their column names (``qpos_names``, ...), and ``problem``, ``digest``,
  ``timestep``; it loads with ``numpy.load`` (no pickles).
"""

from __future__ import annotations

import csv
import io
import os
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from aomj.errors import AomjError
from aomj.fileio import atomic_path, atomic_write_text
from aomj.problem import Problem
from aomj.space import coordinate_names
from aomj.trajectory import Trajectory, replay

__all__ = ["FORMATS", "Timesteps", "export", "timesteps"]

#: The formats :func:`export` writes.
FORMATS = ("csv", "npz")


@dataclass
class Timesteps:
    """A replayed trajectory, one row per state (module docstring)."""

    problem: str
    digest: str
    timestep: float
    time: np.ndarray
    qpos: np.ndarray
    qvel: np.ndarray
    act: np.ndarray
    ctrl: np.ndarray
    qpos_names: list[str]
    qvel_names: list[str]
    act_names: list[str]
    ctrl_names: list[str]

    @property
    def names(self) -> list[str]:
        """Every column's name, in the CSV's order."""
        return ["time", *self.qpos_names, *self.qvel_names, *self.act_names, *self.ctrl_names]

    def table(self) -> np.ndarray:
        """(T, columns) array in the order of :attr:`names`."""
        return np.column_stack([self.time, self.qpos, self.qvel, self.act, self.ctrl])

    def csv(self) -> str:
        """The CSV text: a header row, then one row per state."""
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(self.names)
        for row in self.table().tolist():
            w.writerow([repr(v) for v in row])
        return buf.getvalue()


def _actuator_names(m: mujoco.MjModel) -> list[str]:
    return [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a) or f"actuator{a}" for a in range(m.nu)]


def _unique(names: list[str]) -> list[str]:
    """The names, with ``#2``, ``#3`` ... appended to repeats (a joint and an actuator may
    share a name; their suffixes keep them apart, this only guards the rest)."""
    seen: dict[str, int] = {}
    out = []
    for n in names:
        k = seen.get(n, 0) + 1
        seen[n] = k
        out.append(n if k == 1 else f"{n}#{k}")
    return out


def timesteps(problem: Problem, traj: Trajectory) -> Timesteps:
    """Replay ``traj`` on ``problem`` (:func:`aomj.replay`) and return its states by timestep."""
    m = problem.model
    rep = replay(problem, traj)
    qpos_names, qvel_names = coordinate_names(m)
    actuators = _actuator_names(m)
    act_names = [f"{actuators[a]}.act" for a in range(m.nu) if int(m.actuator_actadr[a]) >= 0
                 for _ in range(int(m.actuator_actnum[a]))]
    if len(act_names) != m.na:  # activations that belong to no actuator (plugins)
        act_names = [f"act{i}" for i in range(m.na)]
    names = _unique(["time", *qpos_names, *qvel_names, *act_names, *[f"{a}.ctrl" for a in actuators]])
    i = 1
    cut = []
    for k in (m.nq, m.nv, m.na, m.nu):
        cut.append(names[i:i + k])
        i += k
    return Timesteps(problem=problem.name, digest=problem.digest, timestep=float(m.opt.timestep),
                     time=rep.times.copy(), qpos=rep.qpos, qvel=rep.qvel, act=rep.act, ctrl=rep.ctrl,
                     qpos_names=cut[0], qvel_names=cut[1], act_names=cut[2], ctrl_names=cut[3])


def format_for(path: str | os.PathLike[str] | None, fmt: str | None) -> str:
    """The format to write: ``fmt`` if given, else the output's suffix, else CSV."""
    if fmt is None:
        suffix = Path(path).suffix.lower().lstrip(".") if path is not None and str(path) != "-" else ""
        fmt = suffix if suffix in FORMATS else "csv"
    if fmt not in FORMATS:
        raise AomjError(f"unknown export format {fmt!r}; valid: {', '.join(FORMATS)}")
    return fmt


def export(problem: Problem, traj: Trajectory, path: str | os.PathLike[str], fmt: str | None = None) -> Timesteps:
    """Write ``traj``'s replayed timesteps to ``path`` as CSV or NPZ (``fmt``, else from the
    suffix), atomically (:mod:`aomj.fileio`); returns what was written."""
    fmt = format_for(path, fmt)
    ts = timesteps(problem, traj)
    if fmt == "csv":
        atomic_write_text(path, ts.csv())
    else:
        with atomic_path(path) as tmp:
            with open(tmp, "wb") as f:
                np.savez(f, time=ts.time, qpos=ts.qpos, qvel=ts.qvel, act=ts.act, ctrl=ts.ctrl,
                         qpos_names=np.array(ts.qpos_names, dtype=str), qvel_names=np.array(ts.qvel_names, dtype=str),
                         act_names=np.array(ts.act_names, dtype=str), ctrl_names=np.array(ts.ctrl_names, dtype=str),
                         problem=np.array(ts.problem), digest=np.array(ts.digest), timestep=np.array(ts.timestep))
                f.flush()
    return ts
