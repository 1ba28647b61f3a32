"""Trajectories: the start state plus a sequence of (control, duration) segments, saved as JSON,
and their replay through plain ``mujoco.mj_step``.

Replay is how every planner result is checked: re-simulate from the start state, count
obstacle contacts from MuJoCo's own contact list, recompute the cost from the replayed states,
and test the goal at the end.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from aomj.cost import Steps
from aomj.errors import AomjError, TrajectoryError
from aomj.fileio import atomic_write_text
from aomj.problem import STATE_SPEC, Problem, bundled_problems, load_problem

FORMAT = "aomj-trajectory/1"


@dataclass
class Trajectory:
    """A planned trajectory of one problem.

    Attributes:
        problem: the problem's name; ``spec`` its spec file; ``digest`` a hash of model and spec.
        start_state: the start physics state (MuJoCo FULLPHYSICS).
        controls: (K, nu) constant control of each segment.
        steps: (K,) duration of each segment in model timesteps.
        states: (K, nstate) physics state at the end of each segment.
        costs: (K,) accumulated cost at the end of each segment (without terminal cost).
        cost: total cost including the terminal cost.
        timestep: the model timestep.
        meta: planner, seed and anything else worth keeping.
    """

    problem: str
    spec: str
    digest: str
    start_state: np.ndarray
    controls: np.ndarray
    steps: np.ndarray
    states: np.ndarray
    costs: np.ndarray
    cost: float
    timestep: float
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def duration(self) -> float:
        return float(self.steps.sum() * self.timestep)

    def to_json(self) -> dict[str, Any]:
        return {
            "format": FORMAT,
            "problem": self.problem,
            "spec": self.spec,
            "digest": self.digest,
            "timestep": self.timestep,
            "cost": self.cost,
            "duration": self.duration,
            "meta": self.meta,
            "start_state": self.start_state.tolist(),
            "segments": [
                {"control": u.tolist(), "steps": int(k), "cost": float(c), "end_state": s.tolist()}
                for u, k, c, s in zip(self.controls, self.steps, self.costs, self.states)
            ],
        }

    def save(self, path: str | Path) -> Path:
        """Write the trajectory as indented JSON, atomically (temporary name, then rename)."""
        return atomic_write_text(path, json.dumps(self.to_json(), indent=1) + "\n")

    @classmethod
    def load(cls, path: str | Path) -> "Trajectory":
        """Read a trajectory file, checking its structure; raises TrajectoryError naming the file."""
        path = Path(path)
        try:
            data = json.loads(path.read_text())
        except OSError as e:
            raise TrajectoryError(f"{path}: cannot read: {e.strerror or e}") from None
        except (json.JSONDecodeError, UnicodeDecodeError) as e:
            raise TrajectoryError(f"{path}: not valid JSON (corrupted or truncated?): {e}") from None
        try:
            if data.get("format") != FORMAT:
                raise TrajectoryError(f"{path}: not an aomj trajectory (format {data.get('format')!r}, "
                                      f"expected {FORMAT!r})")
            segs = data["segments"]
            start = np.array(data["start_state"], dtype=float)
            nu = len(segs[0]["control"]) if segs else 0
            traj = cls(
                problem=str(data["problem"]), spec=str(data["spec"]), digest=str(data["digest"]),
                start_state=start,
                controls=np.array([s["control"] for s in segs], dtype=float).reshape(len(segs), nu),
                steps=np.array([_whole(s["steps"]) for s in segs], dtype=np.int64),
                states=np.array([s["end_state"] for s in segs], dtype=float).reshape(len(segs), len(start)),
                costs=np.array([s["cost"] for s in segs], dtype=float),
                cost=float(data["cost"]), timestep=float(data["timestep"]), meta=dict(data.get("meta", {})),
            )
        except TrajectoryError:
            raise
        except (KeyError, TypeError, ValueError, AttributeError, IndexError) as e:
            raise TrajectoryError(f"{path}: malformed trajectory: {type(e).__name__}: {e}") from None
        if not (np.isfinite(traj.start_state).all() and np.isfinite(traj.controls).all()
                and np.isfinite(traj.states).all() and np.isfinite(traj.costs).all()
                and math.isfinite(traj.cost) and math.isfinite(traj.timestep)) or (traj.steps < 1).any():
            raise TrajectoryError(f"{path}: malformed trajectory: non-finite numbers or empty segments")
        return traj

    def resolve_problem(self, path: str | Path | None = None, problem: Problem | str | Path | None = None) -> Problem:
        """Load the problem this trajectory belongs to and check it is the same version.

        ``path``: the trajectory's file, named in errors. ``problem``: where the problem is now
        (a spec path, a bundled name or a loaded problem) when its stored spec has moved; the
        stored digest still has to match. Without it the stored spec is loaded, or the bundled
        problem of the stored name when that spec is gone (another installation's path).
        """
        where = f"{path}: " if path else ""
        if isinstance(problem, Problem):
            p = problem
        else:
            if problem is not None:
                source: str | Path = problem
            elif Path(self.spec).exists():
                source = self.spec
            elif self.problem in bundled_problems():
                source = self.problem
            else:
                raise TrajectoryError(f"{where}its problem spec {self.spec} does not exist (moved or deleted?); "
                                      f"give the spec's new place with --problem SPEC "
                                      f"(Trajectory.resolve_problem(problem=SPEC))")
            try:
                p = load_problem(source)
            except AomjError as e:
                raise TrajectoryError(f"{where}cannot load its problem {self.problem!r} from {source}: {e}") from None
        self.check_problem(p, path)
        return p

    def check_problem(self, p: Problem, path: str | Path | None = None) -> None:
        """Raise TrajectoryError unless this trajectory was planned on exactly ``p``."""
        where = f"{path}: " if path else ""
        if p.name != self.problem:
            raise TrajectoryError(f"{where}trajectory is for problem {self.problem!r}, not {p.name!r}")
        if p.digest != self.digest:
            raise TrajectoryError(f"{where}trajectory was planned on another version of {p.name!r} "
                                  f"(model/spec hash {self.digest}, now {p.digest})")
        if len(self.start_state) != p.nstate or (len(self.controls) and self.controls.shape[1] != p.model.nu):
            raise TrajectoryError(f"{where}trajectory dimensions do not match problem {p.name!r}")


def _whole(v: Any) -> int:
    """A segment's step count: a JSON integer (not a bool or a fraction)."""
    if isinstance(v, bool) or not isinstance(v, int):
        raise TypeError(f"steps must be an integer, got {v!r}")
    return v


@dataclass
class Replay:
    """A trajectory re-simulated through plain ``mujoco.mj_step``.

    Attributes:
        reached_goal: the final state is in the goal region.
        obstacle_contacts: number of simulated states in contact with an obstacle geom.
        out_of_bounds: number of simulated states outside the state bounds.
        cost: cost recomputed from the replayed states (terminal cost included).
        planner_cost: the cost the planner reported.
        final_error: max abs difference between replayed and planned segment-end states.
        times, qpos, x, ctrl: the replayed time series (one row per state, start included);
            ``ctrl[i]`` is the control held from state ``i`` to state ``i + 1`` (the last row
            repeats the last control).
        qvel, act: the velocities and actuator activations (``act`` has ``model.na`` columns,
            none for models without stateful actuators).
        states: the full physics state (MuJoCo FULLPHYSICS) of every row.
    """

    reached_goal: bool
    obstacle_contacts: int
    out_of_bounds: int
    cost: float
    planner_cost: float
    final_error: float
    times: np.ndarray
    qpos: np.ndarray
    x: np.ndarray
    ctrl: np.ndarray
    qvel: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    act: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    states: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))

    def report(self) -> dict[str, Any]:
        """The JSON that ``aomj replay --json`` prints."""
        return {"reached_goal": self.reached_goal, "obstacle_contacts": self.obstacle_contacts,
                "out_of_bounds": self.out_of_bounds, "cost": self.cost, "planner_cost": self.planner_cost,
                "final_error": self.final_error}


def report_verified(report: dict[str, Any]) -> bool:
    """Whether a replay report (:meth:`Replay.report`) verifies the planner's answer: the
    replay reached the goal, touched no obstacle and cost what the planner said (1e-6 relative).
    The check every benchmark applies to a solved run."""
    return bool(report["reached_goal"] and report["obstacle_contacts"] == 0
                and abs(report["cost"] - report["planner_cost"]) <= 1e-6 * max(1.0, abs(report["cost"])))


def replay(problem: Problem | str, traj: Trajectory) -> Replay:
    """Re-simulate ``traj`` from its start state through ``mujoco.mj_step``.

    ``problem``: a loaded problem, or a bundled name / spec path (as for :func:`aomj.plan`).
    """
    if isinstance(problem, str):
        problem = load_problem(problem)
    traj.check_problem(problem)
    m = problem.model
    d = mujoco.MjData(m)
    mujoco.mj_setState(m, d, traj.start_state, STATE_SPEC)
    mujoco.mj_forward(m, d)
    n = int(traj.steps.sum())
    full = np.empty((n + 1, problem.nstate))
    sites = np.empty((n + 1, problem.nfeatures))
    ctrl = np.empty((n + 1, m.nu))
    contacts = 0
    seg_err = 0.0

    def obstacle_contact() -> bool:
        return problem.obstacle_contacts(d) > 0

    def record(j: int) -> None:
        mujoco.mj_getState(m, d, full[j], STATE_SPEC)
        sites[j] = problem.features_of(d)

    record(0)
    j = 0
    seg_ctrl = np.repeat(traj.controls, traj.steps, axis=0) if len(traj.steps) else np.zeros((0, m.nu))
    for s, (u, k) in enumerate(zip(traj.controls, traj.steps)):
        d.ctrl[:] = u
        # Each planner extension is one mujoco.rollout call, which starts the constraint solver
        # from a zero warmstart (qacc_warmstart is not part of the physics state a node keeps).
        # Doing the same here makes replay and planner agree bit for bit on models with
        # (non-obstacle) contacts; carrying the warmstart over differs at solver tolerance.
        d.qacc_warmstart[:] = 0.0
        for _ in range(int(k)):
            mujoco.mj_step(m, d)  # contacts and kinematics in d now describe the pre-step state
            contacts += obstacle_contact()
            j += 1
            mujoco.mj_getState(m, d, full[j], STATE_SPEC)
            sites[j - 1] = problem.features_of(d)
        seg_err = max(seg_err, float(np.max(np.abs(full[j, 1:] - traj.states[s, 1:]))) if problem.nstate > 1 else 0.0)
    mujoco.mj_forward(m, d)  # the final state's contacts and features
    contacts += obstacle_contact()
    sites[n] = problem.features_of(d)
    ctrl[:n] = seg_ctrl
    ctrl[n] = seg_ctrl[-1] if n else 0.0
    sp = problem.space
    x = sp.project(full)
    oob = int((~sp.in_bounds(full)).sum())
    # cost segment by segment, accumulated exactly as the planner does (c += running cost)
    total = 0.0
    j = 0
    for u, k in zip(traj.controls, traj.steps):
        k = int(k)
        run = problem.cost.step.cumulative(Steps(x[None, j:j + k], x[None, j + 1:j + k + 1],
                                                 sites[None, j:j + k], sites[None, j + 1:j + k + 1],
                                                 u[None], problem.dt))
        total = float(total + run[0, -1])
        j += k
    total += float(problem.cost.phi(x[-1:])[0])
    reached = bool(problem.goal.contains(x[-1], sites[-1]))
    qpos, qvel, act = state_columns(m)
    return Replay(reached_goal=reached, obstacle_contacts=int(contacts), out_of_bounds=oob, cost=total,
                  planner_cost=traj.cost, final_error=seg_err, times=full[:, 0] - full[0, 0],
                  qpos=full[:, qpos].copy(), x=x, ctrl=ctrl, qvel=full[:, qvel].copy(), act=full[:, act].copy(),
                  states=full)


def state_columns(m: mujoco.MjModel) -> tuple[slice, slice, slice]:
    """Where qpos, qvel and act sit in MuJoCo's FULLPHYSICS state vector (its components come
    in the order of the ``mjtState`` bits: time, qpos, qvel, act, ...)."""
    size = mujoco.mj_stateSize
    S = mujoco.mjtState
    a = size(m, S.mjSTATE_TIME)
    b = a + size(m, S.mjSTATE_QPOS)
    c = b + size(m, S.mjSTATE_QVEL)
    return slice(a, b), slice(b, c), slice(c, c + size(m, S.mjSTATE_ACT))

