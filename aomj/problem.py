"""Problems are files: an MJCF model plus a TOML sidecar, loaded and validated into a Problem.

``load_problem("pendulum")`` finds a bundled problem; ``load_problem("path/to/spec.toml")``
(or the path of an MJCF with a ``.toml`` of the same stem beside it) loads any other. Every
field is checked, and a bad one raises a :class:`~aomj.errors.ProblemError` that names the
file, the field and the valid choices. See ``docs/problem-format.md``.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.resources
import inspect
import json
import marshal
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from aomj.controls import ControlSpace
from aomj.cost import (
    CallableCost,
    CallableHeuristic,
    ControlEffortCost,
    Cost,
    Heuristic,
    PathLengthCost,
    StepCost,
    StraightLineHeuristic,
    SumCost,
    TimeCost,
)
from aomj.errors import PlannerError, ProblemError, SettingsError, UnknownNameError
from aomj.goal import Goal
from aomj.space import StateSpace, coordinate_names

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

STATE_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS

_TOP_KEYS = {"sst", "steering", "name", "model", "description", "start", "state", "metric", "goal", "obstacles",
             "controls", "cost", "heuristic", "view", "planners"}


@dataclass(eq=False)
class Problem:
    """A validated planning problem over a compiled MuJoCo model.

    The model is the user's MJCF with sensors appended by aomj: one contact sensor per obstacle
    geom (any contact with it is infeasible) and a frame-position sensor per site the problem
    uses. ``sensordata[contact_sensors]`` and ``sensordata[site_sensors]`` index them.
    ``digest`` identifies the spec, the compiled model and the code of the Python functions
    the spec names (:func:`problem_digest`); saved trajectories carry it, and replay refuses
    one made on another version.
    """

    name: str
    description: str
    spec_path: Path
    model_path: Path
    model: mujoco.MjModel
    space: StateSpace
    controls: ControlSpace
    goal: Goal
    cost: Cost
    obstacle_geoms: np.ndarray
    contact_sensors: np.ndarray
    site_sensors: np.ndarray
    sites: tuple[str, ...]
    start_state: np.ndarray
    view: dict[str, Any]
    digest: str
    spec: dict[str, Any] = field(repr=False)
    steering: "Steering | None" = None
    #: [planners.NAME]: this problem's own defaults for planner NAME's settings, validated at
    #: load; :func:`aomj.plan` applies them under the caller's ``settings``
    planner_defaults: dict[str, dict[str, Any]] = field(default_factory=dict)

    @property
    def nstate(self) -> int:
        return int(self.start_state.shape[0])

    @property
    def dt(self) -> float:
        return float(self.model.opt.timestep)

    @property
    def cost_quantum(self) -> float | None:
        """Every path's cost is a whole multiple of this (see :meth:`aomj.cost.Cost.quantum`)."""
        return self.cost.quantum(self.dt)

    @property
    def cost_weight(self) -> float:
        """w_c of the state-cost metric sqrt(d^2 + w_c (c1 - c2)^2) (spec: metric.cost_weight)."""
        return float(self.spec.get("metric", {}).get("cost_weight", 1.0))

    @property
    def start_x(self) -> np.ndarray:
        return self.space.project(self.start_state)

    def start_sites(self) -> np.ndarray:
        """Site features of the start state."""
        return self.site_features(self.start_state[None])[0]

    def site_features(self, states: np.ndarray) -> np.ndarray:
        """Site positions ``(N, 3 * nsites)`` of physics states ``(N, nstate)`` (kinematics)."""
        out = np.zeros((len(states), 3 * len(self.sites)))
        if not self.sites:
            return out
        d = mujoco.MjData(self.model)
        ids = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, s) for s in self.sites]
        for i, s in enumerate(states):
            mujoco.mj_setState(self.model, d, s, STATE_SPEC)
            mujoco.mj_kinematics(self.model, d)
            out[i] = d.site_xpos[ids].ravel()
        return out

    def summary(self) -> dict[str, Any]:
        """What ``aomj problems --json`` prints for this problem."""
        return {
            "name": self.name,
            "description": self.description,
            "state_dim": self.space.dim,
            "coordinates": list(self.space.names),
            "controls": self.controls.describe(),
            "control_dim": self.controls.dim,
            "duration": [self.controls.min_steps * self.dt, self.controls.max_steps * self.dt],
            "timestep": self.dt,
            "cost": self.cost.description,
            "cost_quantum": self.cost_quantum,
            "heuristic": self.cost.heuristic.description if self.cost.heuristic else None,
            "goal": self.goal.kind,
            "obstacles": int(len(self.obstacle_geoms)),
            "planner_defaults": self.planner_defaults,
            "spec": str(self.spec_path),
        }


@dataclass(frozen=True)
class Steering:
    """A straight-line steering function for first-order (kinematic) problems: the control is
    the velocity of the planning coordinates, ``speed`` along the straight line to the target.

    AO-RRT makes the steered control one of its k candidates (``steer``), as the paper does on
    its 2-D problems; RRT* needs it to connect nodes; AO-EST never uses it.
    """

    columns: np.ndarray
    actuators: np.ndarray
    speed: float
    nu: int

    def steer(self, x_from: np.ndarray, x_to: np.ndarray, dt: float, max_steps: int
              ) -> tuple[np.ndarray, np.ndarray]:
        """Controls (N, nu) and steps (N,) that drive ``x_from`` toward ``x_to`` in a straight
        line, at most ``max_steps`` steps (so a far target is approached, not reached)."""
        d = x_to[..., self.columns] - x_from[..., self.columns]
        dist = np.linalg.norm(d, axis=-1)
        u = np.zeros(d.shape[:-1] + (self.nu,))
        safe = np.where(dist > 0, dist, 1.0)
        u[..., self.actuators] = d / safe[..., None] * self.speed
        steps = np.clip(np.round(dist / (self.speed * dt)), 1, max_steps).astype(np.int64)
        return u, steps


def bundled_problems() -> list[str]:
    """Names of the problems shipped with aomj."""
    root = importlib.resources.files("aomj.models")
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml"))


def _resolve(name_or_path: str | Path) -> Path:
    s = str(name_or_path)
    p = Path(s)
    if p.suffix in (".toml", ".xml") or p.exists() or "/" in s:
        if p.suffix == ".xml":
            p = p.with_suffix(".toml")
        if not p.exists():
            raise ProblemError(f"no such problem file (bundled problems: {', '.join(bundled_problems())})",
                               file=str(p))
        return p
    root = importlib.resources.files("aomj.models")
    cand = root / f"{s}.toml"
    if not cand.is_file():
        raise UnknownNameError("problem", s, bundled_problems())
    return Path(str(cand))


def geoms_can_collide(model: mujoco.MjModel) -> np.ndarray:
    """(ngeom, ngeom) whether MuJoCo's contype/conaffinity filter lets two geoms of different
    bodies collide: a superset of the pairs it tests (it also skips parent-child and welded
    bodies), so where none are set no contact can ever happen."""
    ct, ca = model.geom_contype, model.geom_conaffinity
    can = ((ct[:, None] & ca[None, :]) | (ca[:, None] & ct[None, :])) != 0
    can &= model.geom_bodyid[:, None] != model.geom_bodyid[None, :]
    return can


def problem_digest(spec: dict[str, Any], model: mujoco.MjModel,
                   functions: Sequence[Callable[..., Any]] = ()) -> str:
    """A hash of what a trajectory depends on: the parsed spec, the compiled model (so included
    MJCF files, meshes and other assets count; comments and whitespace do not) and the code of
    the Python functions the spec names (callable costs and heuristics: the source of each
    one's module, so its helpers count too, else its compiled code)."""
    buf = np.zeros(mujoco.mj_sizeModel(model), dtype=np.uint8)
    mujoco.mj_saveModel(model, None, buf)
    h = hashlib.sha256(json.dumps(spec, sort_keys=True, default=str).encode())
    h.update(b"\0")
    h.update(buf.tobytes())
    for f in functions:
        h.update(b"\0")
        h.update(_code_identity(f))
    return h.hexdigest()[:16]


def _code_identity(f: Callable[..., Any]) -> bytes:
    module = inspect.getmodule(f)
    try:
        if module is not None:
            return inspect.getsource(module).encode()
    except (OSError, TypeError):  # no source file (a built-in, an interactive session)
        pass
    code = getattr(f, "__code__", None)
    return marshal.dumps(code) if code is not None else repr(f).encode()


def load_problem(name_or_path: str | Path) -> Problem:
    """Load and validate a bundled problem by name, or a problem spec by path."""
    path = _resolve(name_or_path)
    try:
        raw = path.read_bytes()
        spec = tomllib.loads(raw.decode("utf-8"))
    except (OSError, UnicodeDecodeError) as e:
        raise ProblemError(f"cannot read: {e}", file=str(path)) from None
    except tomllib.TOMLDecodeError as e:
        raise ProblemError(f"malformed TOML: {e}", file=str(path)) from None
    return _Loader(path, spec).build()


class _Loader:
    """Reads one spec, field by field, with errors that name the file and field."""

    def __init__(self, path: Path, spec: dict[str, Any]):
        self.path = path
        self.file = str(path)
        self.spec = spec
        self.functions: list[Callable[..., Any]] = []  # the Python functions the spec names

    # ---- small typed accessors -------------------------------------------------------------
    def err(self, msg: str, fld: str) -> ProblemError:
        return ProblemError(msg, file=self.file, field=fld)

    def table(self, key: str, parent: dict[str, Any] | None = None, fld: str | None = None,
              required: bool = False) -> dict[str, Any]:
        src = self.spec if parent is None else parent
        v = src.get(key)
        fld = fld or key
        if v is None:
            if required:
                raise self.err("missing table", fld)
            return {}
        if not isinstance(v, dict):
            raise self.err(f"expected a table, got {type(v).__name__}", fld)
        return v

    def number(self, v: Any, fld: str) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.err(f"expected a number, got {v!r}", fld)
        if not math.isfinite(v):
            raise self.err(f"must be finite, got {v!r}", fld)
        return float(v)

    def numbers(self, v: Any, fld: str, n: int | None = None) -> np.ndarray:
        if not isinstance(v, list):
            raise self.err(f"expected a list of numbers, got {v!r}", fld)
        arr = np.array([self.number(x, f"{fld}[{i}]") for i, x in enumerate(v)], dtype=float)
        if n is not None and len(arr) != n:
            raise self.err(f"expected {n} numbers, got {len(arr)}", fld)
        return arr

    def range_(self, v: Any, fld: str, allow_equal: bool = False) -> tuple[float, float]:
        lo, hi = self.numbers(v, fld, 2)
        if hi < lo or (hi == lo and not allow_equal):
            raise self.err(f"empty or inverted range [{lo:g}, {hi:g}]", fld)
        return float(lo), float(hi)

    def string(self, v: Any, fld: str) -> str:
        if not isinstance(v, str) or not v:
            raise self.err(f"expected a non-empty string, got {v!r}", fld)
        return v

    def choice(self, v: Any, fld: str, valid: list[str]) -> str:
        if not isinstance(v, str):
            raise self.err(f"expected one of {', '.join(map(repr, valid))}, got {v!r}", fld)
        s = v
        if s not in valid:
            raise UnknownNameError(fld.split(".")[-1], s, valid, file=self.file, field=fld)
        return s

    def callable_(self, v: Any, fld: str) -> Callable[..., Any]:
        s = self.string(v, fld)
        mod, sep, attr = s.partition(":")
        if not sep:
            mod, _, attr = s.rpartition(".")
        if not mod or not attr:
            raise self.err(f"expected 'package.module:function', got {s!r}", fld)
        try:
            m = importlib.import_module(mod)
        except Exception as e:  # ImportError, or whatever the module raises while importing
            raise self.err(f"cannot import module {mod!r}: {type(e).__name__}: {e}", fld) from None
        f = getattr(m, attr, None)
        if not callable(f):
            valid = [a for a in dir(m) if not a.startswith("_") and callable(getattr(m, a))]
            raise UnknownNameError("function", attr, valid, file=self.file, field=fld)
        self.functions.append(f)
        return f

    def check_keys(self, tbl: dict[str, Any], fld: str, valid: set[str]) -> None:
        for k in tbl:
            if k not in valid:
                raise UnknownNameError("key", k, valid, file=self.file, field=fld)

    # ---- build -----------------------------------------------------------------------------
    def build(self) -> Problem:
        self.check_keys(self.spec, "top level", _TOP_KEYS)
        model_rel = self.string(self.spec.get("model"), "model") if "model" in self.spec else None
        if model_rel is None:
            raise self.err("missing: the MJCF file of this problem, relative to the spec", "model")
        model_path = (self.path.parent / model_rel).resolve()
        if not model_path.is_file():
            raise self.err(f"model file not found: {model_path}", "model")
        try:
            mspec = mujoco.MjSpec.from_file(str(model_path))
            base = mspec.compile()
        except Exception as e:  # MuJoCo raises ValueError for malformed or refused MJCF
            msg = str(e).strip().replace("\n", " ")
            raise ProblemError(f"MuJoCo cannot load the model: {msg}", file=str(model_path)) from None
        self.model_path = model_path
        self.base = base
        self.qpos_names, self.qvel_names = coordinate_names(base)
        all_names = self.qpos_names + self.qvel_names
        self.col_of = {n: 1 + i for i, n in enumerate(all_names)}  # FULLPHYSICS: [time, qpos, qvel, ...]

        space = self.build_space()
        obstacles = self.build_obstacles()
        sites: list[str] = []
        goal = self.build_goal(space, sites)
        controls = self.build_controls()
        cost = self.build_cost(space, goal, sites)
        view = self.build_view(space, sites)
        steering = self.build_steering(space, controls)
        self.check_sst()
        planner_defaults = self.build_planner_defaults()

        # append sensors: contact per obstacle geom, framepos per site
        for g in obstacles:
            s = mspec.add_sensor(name=f"aomj_contact_{g}", type=mujoco.mjtSensor.mjSENS_CONTACT,
                                 objtype=mujoco.mjtObj.mjOBJ_GEOM,
                                 objname=mujoco.mj_id2name(base, mujoco.mjtObj.mjOBJ_GEOM, g) or "")
            s.intprm[0] = 1  # data = found
            s.intprm[2] = 1  # num = 1
        if len(obstacles) and any(not mujoco.mj_id2name(base, mujoco.mjtObj.mjOBJ_GEOM, g) for g in obstacles):
            raise self.err("obstacle geoms must be named (aomj attaches contact sensors by name)", "obstacles")
        for s in sites:
            mspec.add_sensor(name=f"aomj_site_{s}", type=mujoco.mjtSensor.mjSENS_FRAMEPOS,
                             objtype=mujoco.mjtObj.mjOBJ_SITE, objname=s)
        model = mspec.compile()
        if not model.npair and not model.nflex and not geoms_can_collide(model).any():
            # no two geoms can ever touch: MuJoCo's collision stage only costs time (12-19 % of
            # a step on dubins, pendulum, double integrator), and skipping it changes no number
            model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
        nbase = base.nsensordata
        contact_sensors = np.arange(nbase, nbase + len(obstacles))
        site_sensors = np.arange(nbase + len(obstacles), nbase + len(obstacles) + 3 * len(sites))

        start = self.build_start(model)
        name = self.spec.get("name", self.path.stem)
        desc = self.spec.get("description", "")
        if not isinstance(desc, str):
            raise self.err(f"expected a string, got {desc!r}", "description")
        digest = problem_digest(self.spec, model, self.functions)
        problem = Problem(
            name=self.string(name, "name"), description=str(desc), spec_path=self.path,
            model_path=model_path, model=model, space=space, controls=controls, goal=goal, cost=cost,
            obstacle_geoms=np.asarray(obstacles, dtype=int), contact_sensors=contact_sensors,
            site_sensors=site_sensors, sites=tuple(sites), start_state=start, view=view,
            digest=digest, spec=self.spec, steering=steering, planner_defaults=planner_defaults,
        )
        self.check_start(problem)
        self.check_goal_in_bounds(problem)
        return problem

    def coord(self, name: Any, fld: str) -> str:
        s = self.string(name, fld)
        if s not in self.col_of:
            raise UnknownNameError("coordinate", s, self.col_of, file=self.file, field=fld)
        return s

    def build_space(self) -> StateSpace:
        st = self.table("state")
        self.check_keys(st, "state", {"coordinates", "wrap", "bounds"})
        all_names = self.qpos_names + self.qvel_names
        if "coordinates" in st:
            if not isinstance(st["coordinates"], list) or not st["coordinates"]:
                raise self.err("expected a non-empty list of coordinate names", "state.coordinates")
            names = [self.coord(c, f"state.coordinates[{i}]") for i, c in enumerate(st["coordinates"])]
            if len(set(names)) != len(names):
                raise self.err("coordinates listed twice", "state.coordinates")
        else:
            names = all_names
        m = self.base
        hinge_free: set[str] = set()
        joint_range: dict[str, tuple[float, float]] = {}
        for j in range(m.njnt):
            jn = self.qpos_names[m.jnt_qposadr[j]]
            if int(m.jnt_type[j]) in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
                if m.jnt_limited[j]:
                    joint_range[jn] = (float(m.jnt_range[j, 0]), float(m.jnt_range[j, 1]))
                elif m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
                    hinge_free.add(jn)
        if "wrap" in st:
            if not isinstance(st["wrap"], list):
                raise self.err("expected a list of coordinate names", "state.wrap")
            wrap = {self.coord(c, f"state.wrap[{i}]") for i, c in enumerate(st["wrap"])}
        else:
            wrap = hinge_free & set(names)
        bounds: dict[str, tuple[float, float]] = dict(joint_range)
        btab = self.table("bounds", st, "state.bounds")
        for k, v in btab.items():
            self.coord(k, f"state.bounds.{k}")
            bounds[k] = self.range_(v, f"state.bounds.{k}")
        lower, upper = [], []
        for n in names:
            if n in wrap:
                lo, hi = bounds.get(n, (-math.pi, math.pi))
            elif n in bounds:
                lo, hi = bounds[n]
            else:
                raise self.err(f"coordinate {n!r} needs a bound (a joint range or an entry here)",
                               "state.bounds")
            lower.append(lo)
            upper.append(hi)
        metric = self.table("metric")
        self.check_keys(metric, "metric", {"weights", "cost_weight"})
        weights = np.ones(len(names))
        for k, v in self.table("weights", metric, "metric.weights").items():
            if k not in names:
                raise UnknownNameError("planning coordinate", k, names, file=self.file, field="metric.weights")
            w = self.number(v, f"metric.weights.{k}")
            if w < 0:
                raise self.err("weights must be >= 0", f"metric.weights.{k}")
            weights[names.index(k)] = w
        self.cost_weight = self.number(metric.get("cost_weight", 1.0), "metric.cost_weight")
        if self.cost_weight < 0:
            raise self.err("must be >= 0", "metric.cost_weight")
        checked = [n for n in bounds if n not in wrap]
        return StateSpace(
            names=tuple(names),
            columns=np.array([self.col_of[n] for n in names], dtype=int),
            wrap=np.array([n in wrap for n in names], dtype=bool),
            lower=np.array(lower), upper=np.array(upper), weights=weights,
            check_columns=np.array([self.col_of[n] for n in checked], dtype=int),
            check_lower=np.array([bounds[n][0] for n in checked]),
            check_upper=np.array([bounds[n][1] for n in checked]),
        )

    def build_obstacles(self) -> list[int]:
        ob = self.table("obstacles")
        self.check_keys(ob, "obstacles", {"groups", "bodies", "prefixes", "names"})
        m = self.base
        gnames = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or "" for g in range(m.ngeom)]
        bnames = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) or "" for b in range(m.nbody)]
        ids: set[int] = set()

        def strings(key: str) -> list[str]:
            v = ob.get(key, [])
            if not isinstance(v, list):
                raise self.err("expected a list", f"obstacles.{key}")
            return [self.string(s, f"obstacles.{key}[{i}]") for i, s in enumerate(v)]

        groups = ob.get("groups", [])
        if not isinstance(groups, list):
            raise self.err("expected a list of geom groups", "obstacles.groups")
        present = sorted({int(g) for g in m.geom_group})
        for i, g in enumerate(groups):
            if isinstance(g, bool) or not isinstance(g, int) or g not in present:
                raise UnknownNameError("geom group", g, present, file=self.file, field=f"obstacles.groups[{i}]")
            ids.update(np.flatnonzero(m.geom_group == g).tolist())
        for i, b in enumerate(strings("bodies")):
            if b not in bnames:
                raise UnknownNameError("body", b, [n for n in bnames if n], file=self.file,
                                       field=f"obstacles.bodies[{i}]")
            ids.update(np.flatnonzero(m.geom_bodyid == bnames.index(b)).tolist())
        for i, p in enumerate(strings("prefixes")):
            hit = [g for g, n in enumerate(gnames) if n.startswith(p)]
            if not hit:
                raise UnknownNameError("geom name prefix", p, [n for n in gnames if n], file=self.file,
                                       field=f"obstacles.prefixes[{i}]")
            ids.update(hit)
        for i, n in enumerate(strings("names")):
            if n not in gnames:
                raise UnknownNameError("geom", n, [g for g in gnames if g], file=self.file,
                                       field=f"obstacles.names[{i}]")
            ids.add(gnames.index(n))
        return sorted(ids)

    def site(self, v: Any, fld: str, sites: list[str]) -> int:
        s = self.string(v, fld)
        names = [mujoco.mj_id2name(self.base, mujoco.mjtObj.mjOBJ_SITE, i) or "" for i in range(self.base.nsite)]
        if s not in names:
            raise UnknownNameError("site", s, [n for n in names if n], file=self.file, field=fld)
        if s not in sites:
            sites.append(s)
        return sites.index(s)

    def planning_columns(self, names: list[Any], fld: str, space: StateSpace) -> np.ndarray:
        """Indices of a list of planning coordinate names; an unknown one lists the valid ones."""
        for i, cn in enumerate(names):
            if cn not in space.names:
                raise UnknownNameError("planning coordinate", cn, space.names, file=self.file,
                                       field=f"{fld}[{i}]")
        return np.array([space.index(cn) for cn in names], dtype=int)

    def named_values(self, tbl: Any, fld: str, space: StateSpace) -> dict[str, float]:
        if not isinstance(tbl, dict) or not tbl:
            raise self.err("expected a table {coordinate = value}", fld)
        out = {}
        for k, v in tbl.items():
            if k not in space.names:
                raise UnknownNameError("planning coordinate", k, space.names, file=self.file, field=fld)
            out[k] = self.number(v, f"{fld}.{k}")
        return out

    def build_goal(self, space: StateSpace, sites: list[str]) -> Goal:
        g = self.table("goal", required=True)
        kind = self.choice(g.get("type"), "goal.type", ["ball", "box", "site"])
        if kind == "site":
            self.check_keys(g, "goal", {"type", "site", "position", "radius"})
            k = self.site(g.get("site"), "goal.site", sites)
            r = self.number(g.get("radius"), "goal.radius")
            if r <= 0:
                raise self.err("must be > 0", "goal.radius")
            return Goal("site", np.arange(3 * k, 3 * k + 3), self.numbers(g.get("position"), "goal.position", 3),
                        radius=r, site=sites[k])
        if kind == "ball":
            self.check_keys(g, "goal", {"type", "center", "radius"})
            c = self.named_values(g.get("center"), "goal.center", space)
            r = self.number(g.get("radius"), "goal.radius")
            if r <= 0:
                raise self.err("must be > 0", "goal.radius")
            cols = np.array([space.index(k) for k in c])
            return Goal("ball", cols, np.array(list(c.values())), radius=r, weights=space.weights[cols],
                        wrap=space.wrap[cols])
        self.check_keys(g, "goal", {"type", "lower", "upper"})
        lo = self.named_values(g.get("lower"), "goal.lower", space)
        hi = self.named_values(g.get("upper"), "goal.upper", space)
        if set(lo) != set(hi):
            raise self.err(f"goal.lower names {sorted(lo)} but goal.upper names {sorted(hi)}", "goal.upper")
        for name in lo:
            if hi[name] < lo[name]:
                raise self.err(f"inverted range for {name}: [{lo[name]:g}, {hi[name]:g}]", "goal.upper")
        cols = np.array([space.index(name) for name in lo])
        l = np.array([lo[name] for name in lo])
        h = np.array([hi[name] for name in lo])
        return Goal("box", cols, (l + h) / 2, half=(h - l) / 2, wrap=space.wrap[cols])

    def build_controls(self) -> ControlSpace:
        c = self.table("controls", required=True)
        self.check_keys(c, "controls", {"type", "lower", "upper", "values", "discrete", "duration",
                                        "max_norm", "min_norm", "samples"})
        m = self.base
        if m.nu == 0:
            raise self.err("the model has no actuators", "controls")
        acts = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, i) or f"actuator{i}" for i in range(m.nu)]
        kind = self.choice(c.get("type", "box"), "controls.type", ["box", "discrete"])
        lower = np.where(m.actuator_ctrllimited, m.actuator_ctrlrange[:, 0], -np.inf)
        upper = np.where(m.actuator_ctrllimited, m.actuator_ctrlrange[:, 1], np.inf)
        values = None
        discrete: list[np.ndarray | None] = [None] * m.nu
        if kind == "discrete":
            v = c.get("values")
            if not isinstance(v, list) or not v:
                raise self.err("expected a non-empty list of control vectors", "controls.values")
            values = np.array([self.numbers(row if isinstance(row, list) else [row], f"controls.values[{i}]", m.nu)
                               for i, row in enumerate(v)])
        else:
            if "lower" in c:
                lower = self.numbers(c["lower"], "controls.lower", m.nu)
            if "upper" in c:
                upper = self.numbers(c["upper"], "controls.upper", m.nu)
            for k, v in self.table("discrete", c, "controls.discrete").items():
                if k not in acts:
                    raise UnknownNameError("actuator", k, acts, file=self.file, field="controls.discrete")
                vals = self.numbers(v, f"controls.discrete.{k}")
                if not len(vals):
                    raise self.err("empty list of values", f"controls.discrete.{k}")
                discrete[acts.index(k)] = vals
            for i in range(m.nu):
                if discrete[i] is None and not (np.isfinite(lower[i]) and np.isfinite(upper[i])):
                    raise self.err(f"actuator {acts[i]!r} has no ctrlrange; give controls.lower/upper",
                                   "controls")
                if discrete[i] is None and upper[i] < lower[i]:
                    raise self.err(f"inverted range for actuator {acts[i]!r}", "controls.upper")
        # MuJoCo clamps ctrl to a limited actuator's ctrlrange: a control outside it would be
        # applied as another one than the planner (and its control-effort cost) believes
        lim = m.actuator_ctrllimited.astype(bool)
        clo, chi = m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1]
        eps = 1e-12 * np.maximum(1.0, np.abs(m.actuator_ctrlrange).max(axis=1))

        def check_range(v: np.ndarray, i: int, fld: str) -> None:
            if lim[i] and ((v < clo[i] - eps[i]).any() or (v > chi[i] + eps[i]).any()):
                raise self.err(f"values {np.asarray(v).tolist()} of actuator {acts[i]!r} lie outside its "
                               f"ctrlrange [{clo[i]:g}, {chi[i]:g}] (MuJoCo would clamp them)", fld)

        if values is not None:
            for i in range(m.nu):
                check_range(values[:, i], i, "controls.values")
        else:
            for i in range(m.nu):
                d_i = discrete[i]
                if d_i is not None:
                    check_range(d_i, i, f"controls.discrete.{acts[i]}")
                else:
                    check_range(np.array([lower[i], upper[i]]), i,
                                "controls.lower" if "lower" in c else "controls.upper")
        max_norm = None
        if "max_norm" in c:
            max_norm = self.number(c["max_norm"], "controls.max_norm")
            if max_norm <= 0:
                raise self.err("must be > 0", "controls.max_norm")
        min_norm = None
        if "min_norm" in c:
            min_norm = self.number(c["min_norm"], "controls.min_norm")
            if max_norm is None or not 0 <= min_norm <= max_norm:
                raise self.err("needs controls.max_norm and 0 <= min_norm <= max_norm", "controls.min_norm")
            if kind == "discrete" or any(v is not None for v in discrete):
                raise self.err("only for continuous box controls", "controls.min_norm")
            # some direction must reach min_norm inside the box, or sampling could never end
            reach = np.sqrt(np.sum(np.maximum(np.abs(lower), np.abs(upper)) ** 2))
            if min_norm > reach:
                raise self.err(f"no control in the box has norm >= {min_norm:g}", "controls.min_norm")
        if "duration" not in c:
            raise self.err("missing: extension duration range [min, max] in seconds", "controls.duration")
        dmin, dmax = self.range_(c["duration"], "controls.duration", allow_equal=True)
        if dmin < 0:
            raise self.err("durations must be >= 0", "controls.duration")
        dt = float(m.opt.timestep)
        max_steps = int(round(dmax / dt))
        if max_steps < 1:
            raise self.err(f"longest duration {dmax:g} s is shorter than the timestep {dt:g} s",
                           "controls.duration")
        min_steps = max(1, int(round(dmin / dt)))
        samples = c.get("samples", 1)
        if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
            raise self.err(f"expected a positive integer, got {samples!r}", "controls.samples")
        return ControlSpace(actuators=tuple(acts), lower=np.asarray(lower, float), upper=np.asarray(upper, float),
                            discrete=tuple(discrete), values=values, max_norm=max_norm,
                            min_steps=min_steps, max_steps=max_steps, dt=dt, samples=samples,
                            min_norm=min_norm)

    def step_cost(self, t: dict[str, Any], fld: str, space: StateSpace, sites: list[str]) -> StepCost:
        kind = self.choice(t.get("type"), f"{fld}.type",
                           ["time", "path_length", "control_effort", "sum", "callable"])
        common = {"type", "weight", "terminal"}
        if kind == "time":
            self.check_keys(t, fld, common)
            return TimeCost()
        if kind == "path_length":
            self.check_keys(t, fld, common | {"coordinates", "site"})
            if "site" in t:
                k = self.site(t["site"], f"{fld}.site", sites)
                return PathLengthCost(np.arange(3 * k, 3 * k + 3), np.zeros(3, bool), True, f"site {sites[k]}")
            coords = t.get("coordinates")
            if not isinstance(coords, list) or not coords:
                raise self.err("path_length needs coordinates = [...] or site = '...'", f"{fld}.coordinates")
            cols = self.planning_columns(coords, f"{fld}.coordinates", space)
            return PathLengthCost(cols, space.wrap[cols], False, ", ".join(coords))
        if kind == "control_effort":
            self.check_keys(t, fld, common | {"weights"})
            nu = self.base.nu
            w = self.numbers(t["weights"], f"{fld}.weights", nu) if "weights" in t else np.ones(nu)
            return ControlEffortCost(w)
        if kind == "callable":
            self.check_keys(t, fld, common | {"function"})
            return CallableCost(self.callable_(t.get("function"), f"{fld}.function"), str(t.get("function")))
        self.check_keys(t, fld, common | {"terms"})
        terms = t.get("terms")
        if not isinstance(terms, list) or not terms:
            raise self.err("sum needs terms = [{type = ..., weight = ...}, ...]", f"{fld}.terms")
        parts, weights = [], []
        for i, sub in enumerate(terms):
            if not isinstance(sub, dict):
                raise self.err("expected a table", f"{fld}.terms[{i}]")
            parts.append(self.step_cost(sub, f"{fld}.terms[{i}]", space, sites))
            weights.append(self.number(sub.get("weight", 1.0), f"{fld}.terms[{i}].weight"))
        return SumCost(parts, weights)

    def build_cost(self, space: StateSpace, goal: Goal, sites: list[str]) -> Cost:
        c = self.table("cost", required=True)
        step = self.step_cost({k: v for k, v in c.items() if k != "quantum"}, "cost", space, sites)
        terminal = self.callable_(c["terminal"], "cost.terminal") if "terminal" in c else None
        quantum = None
        if "quantum" in c:
            quantum = self.number(c["quantum"], "cost.quantum")
            if not (math.isfinite(quantum) and quantum > 0):
                raise self.err(f"must be a positive number (every path's cost a whole multiple of it), "
                               f"got {c['quantum']!r}", "cost.quantum")
        h = self.table("heuristic")
        heuristic: Heuristic | None = None
        consistent = False
        if h:
            kind = self.choice(h.get("type"), "heuristic.type", ["straight_line", "callable"])
            consistent = h.get("consistent", False)
            if not isinstance(consistent, bool):
                raise self.err(f"expected true or false, got {consistent!r}", "heuristic.consistent")
            if kind == "callable":
                self.check_keys(h, "heuristic", {"type", "function", "consistent"})
                heuristic = CallableHeuristic(self.callable_(h.get("function"), "heuristic.function"),
                                              str(h.get("function")))
            else:
                self.check_keys(h, "heuristic", {"type", "coordinates", "site", "scale", "consistent"})
                scale = self.number(h.get("scale", 1.0), "heuristic.scale")
                if "site" in h:
                    self.site(h["site"], "heuristic.site", sites)
                    if goal.kind != "site" or h["site"] != goal.site:
                        raise self.err("a site heuristic needs a site goal on the same site", "heuristic.site")
                    heuristic = StraightLineHeuristic(goal, np.arange(3), scale, True, f"site {h['site']}")
                else:
                    if goal.kind == "site":
                        raise self.err("with a site goal, use heuristic.site", "heuristic.coordinates")
                    coords = h.get("coordinates")
                    if not isinstance(coords, list) or not coords:
                        raise self.err("expected a list of planning coordinates", "heuristic.coordinates")
                    goal_names = [space.names[i] for i in goal.columns]
                    self.planning_columns(coords, "heuristic.coordinates", space)
                    sub = np.array([goal_names.index(cn) for cn in coords if cn in goal_names], dtype=int)
                    heuristic = StraightLineHeuristic(goal, sub, scale, False, ", ".join(coords))
        return Cost(step, terminal, str(c["terminal"]) if terminal else None, heuristic, consistent, quantum)

    def build_view(self, space: StateSpace, sites: list[str]) -> dict[str, Any]:
        v = self.table("view")
        self.check_keys(v, "view", {"workspace", "site"})
        if "site" in v:
            self.site(v["site"], "view.site", sites)
            return {"site": v["site"]}
        ws = v.get("workspace", list(space.names[:3]))
        if not isinstance(ws, list) or not 2 <= len(ws) <= 3:
            raise self.err("expected 2 or 3 planning coordinate names", "view.workspace")
        self.planning_columns(ws, "view.workspace", space)
        return {"workspace": list(ws)}

    def check_sst(self) -> None:
        """[sst]: Stable Sparse RRT's per-problem radii (selection_radius, witness_radius)."""
        st = self.table("sst")
        self.check_keys(st, "sst", {"selection_radius", "witness_radius"})
        for k, v in st.items():
            if self.number(v, f"sst.{k}") <= 0:
                raise self.err("must be > 0", f"sst.{k}")

    def build_planner_defaults(self) -> dict[str, dict[str, Any]]:
        """[planners.NAME]: defaults for planner NAME's settings on this problem (a problem's
        author knows what suits it), each checked against the planner's settings now."""
        # the registry imports the planners, which import this module: look it up on use
        from aomj.planners.registry import get_planner, planners
        from aomj.settings import make_settings

        out: dict[str, dict[str, Any]] = {}
        for name, tbl in self.table("planners").items():
            fld = f"planners.{name}"
            try:
                info = get_planner(name)
            except PlannerError:
                raise UnknownNameError("planner", name, [i.name for i in planners()], file=self.file,
                                       field="planners") from None
            if not isinstance(tbl, dict):
                raise self.err(f"expected a table of setting = value, got {type(tbl).__name__}", fld)
            try:
                make_settings(info.settings, tbl)
            except SettingsError as e:
                raise self.err(str(e), fld) from None
            out[name] = dict(tbl)
        return out

    def build_steering(self, space: StateSpace, controls: ControlSpace) -> "Steering | None":
        st = self.table("steering")
        if not st:
            return None
        self.check_keys(st, "steering", {"type", "coordinates", "actuators", "speed"})
        self.choice(st.get("type"), "steering.type", ["straight_line"])
        coords = st.get("coordinates")
        acts = st.get("actuators")
        if not isinstance(coords, list) or not coords:
            raise self.err("expected a list of planning coordinates", "steering.coordinates")
        if not isinstance(acts, list) or len(acts) != len(coords):
            raise self.err("expected one actuator per steering coordinate", "steering.actuators")
        cols = self.planning_columns(coords, "steering.coordinates", space)
        if len(cols) != space.dim:
            raise self.err("straight-line steering must drive every planning coordinate", "steering.coordinates")
        idx = []
        for i, a in enumerate(acts):
            if a not in controls.actuators:
                raise UnknownNameError("actuator", a, controls.actuators, file=self.file,
                                       field=f"steering.actuators[{i}]")
            idx.append(controls.actuators.index(a))
        speed = self.number(st.get("speed", 1.0), "steering.speed")
        if speed <= 0:
            raise self.err("must be > 0", "steering.speed")
        return Steering(np.array(cols), np.array(idx), speed, controls.dim)

    def build_start(self, model: mujoco.MjModel) -> np.ndarray:
        d = mujoco.MjData(model)
        kid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "start")
        if kid >= 0:
            mujoco.mj_resetDataKeyframe(model, d, kid)
        else:
            mujoco.mj_resetData(model, d)
        st = self.table("start")
        self.check_keys(st, "start", {"qpos", "qvel"})
        if "qpos" in st:
            d.qpos[:] = self.numbers(st["qpos"], "start.qpos", model.nq)
        if "qvel" in st:
            d.qvel[:] = self.numbers(st["qvel"], "start.qvel", model.nv)
        d.time = 0.0
        s = np.zeros(mujoco.mj_stateSize(model, STATE_SPEC))
        mujoco.mj_getState(model, d, s, STATE_SPEC)
        return s

    def check_start(self, p: Problem) -> None:
        s = p.start_state
        if not p.space.in_bounds(s):
            v = s[p.space.check_columns]
            names = {c: n for n, c in self.col_of.items()}
            out = [f"{names[c]}={x:g} not in [{lo:g}, {hi:g}]" for c, x, lo, hi in
                   zip(p.space.check_columns, v, p.space.check_lower, p.space.check_upper) if not lo <= x <= hi]
            raise self.err("start state out of bounds: " + "; ".join(out), "start")
        if len(p.obstacle_geoms):
            d = mujoco.MjData(p.model)
            mujoco.mj_setState(p.model, d, s, STATE_SPEC)
            mujoco.mj_forward(p.model, d)
            obs = set(p.obstacle_geoms.tolist())
            for i in range(d.ncon):
                g1, g2 = int(d.contact.geom1[i]), int(d.contact.geom2[i])
                if g1 in obs or g2 in obs:
                    n1 = mujoco.mj_id2name(p.model, mujoco.mjtObj.mjOBJ_GEOM, g1)
                    n2 = mujoco.mj_id2name(p.model, mujoco.mjtObj.mjOBJ_GEOM, g2)
                    raise self.err(f"start state in collision: geom {n1!r} touches obstacle {n2!r}"
                                   if g2 in obs else f"start state in collision: {n2!r} touches {n1!r}",
                                   "start")

    def check_goal_in_bounds(self, p: Problem) -> None:
        g = p.goal
        if g.kind == "site":
            return
        sp = p.space
        lo, hi = sp.lower[g.columns], sp.upper[g.columns]
        if g.kind == "box":
            assert g.half is not None
            ext = g.half
        else:  # a ball reaches radius / sqrt(w_i) along coordinate i
            assert g.weights is not None
            with np.errstate(divide="ignore"):
                ext = np.where(g.weights > 0, g.radius / np.sqrt(g.weights), np.inf)
        for i, col in enumerate(g.columns):
            if sp.wrap[col]:
                continue
            if g.center[i] + ext[i] < lo[i] or g.center[i] - ext[i] > hi[i]:
                raise self.err(f"goal on {sp.names[col]!r} (centre {g.center[i]:g}) lies outside the state "
                               f"bounds [{lo[i]:g}, {hi[i]:g}]", "goal")
