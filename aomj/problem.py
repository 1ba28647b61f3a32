"""Problems are files: an MJCF model plus a TOML sidecar, loaded and validated into a Problem.

``load_problem("pendulum")`` finds a bundled problem; ``load_problem("path/to/spec.toml")``
(or the path of an MJCF with a ``.toml`` of the same stem beside it) loads any other. Every
field is checked, and a bad one raises a :class:`~aomj.errors.ProblemError` that names the
file, the field and the valid choices. The readers of each table live in :mod:`aomj.spec`;
this module compiles the model, runs them in order and appends aomj's sensors. See
``docs/problem-format.md``.
"""

from __future__ import annotations

import hashlib
import importlib.resources
import inspect
import json
import marshal
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from aomj.controls import ControlSpace
from aomj.cost import Cost
from aomj.errors import ProblemError, UnknownNameError
from aomj.features import Feature, FeatureList
from aomj.goal import Goal
from aomj.space import STATE_SPEC, StateSpace
from aomj.spec.controls import read_controls
from aomj.spec.costs import CostReader
from aomj.spec.edits import MocapStage, anchor_holds, read_model_edits, set_anchors
from aomj.spec.fields import Field, Source
from aomj.spec.goals import GoalReader, check_goal_in_bounds, goal_dofs
from aomj.spec.model import ModelNames, load_error
from aomj.spec.obstacles import geoms_can_collide, read_obstacles
from aomj.spec.planners import read_planner_defaults
from aomj.spec.start import check_start, read_start
from aomj.spec.state import read_state
from aomj.spec.view import check_sst, read_steering, read_view
from aomj.steering import Steering

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["Problem", "Steering", "STATE_SPEC", "bundled_problems", "geoms_can_collide", "is_bare_model",
           "load_problem", "problem_digest", "tomllib"]

_TOP_KEYS = {"sst", "steering", "name", "model", "model_edits", "description", "start", "state", "metric", "goal",
             "obstacles", "controls", "cost", "heuristic", "view", "planners"}


@dataclass(eq=False)
class Problem:
    """A validated planning problem over a compiled MuJoCo model.

    The model is the user's MJCF with sensors appended by aomj: contact sensors that detect the
    infeasible contacts (``obstacle_pairs``) and a frame sensor per recorded feature
    (:mod:`aomj.features`). ``sensordata[contact_sensors]`` and ``sensordata[site_sensors]``
    index them. ``digest`` identifies the spec, the compiled model and the code of the Python
    functions the spec names (:func:`problem_digest`); saved trajectories carry it, and replay
    refuses one made on another version.

    Attributes:
        obstacle_geoms: the geoms some infeasible contact involves.
        obstacle_pairs: (ngeom, ngeom) whether a contact between geoms i and j is infeasible.
        contact_sensors: sensordata indices of the contact sensors (any nonzero: infeasible).
        site_sensors: sensordata indices of the features, in feature order.
        features: what each feature column is (:class:`aomj.features.Feature`).
        cost_weight: w_c of the state-cost metric sqrt(d^2 + w_c (c1 - c2)^2) (metric.cost_weight).
        planner_defaults: ``[planners.NAME]``: this problem's own defaults for planner NAME's
            settings, validated at load; :func:`aomj.plan` applies them under the caller's
            ``settings``.
        guessed: the values the spec is silent about that the loader guessed from the model
            (:mod:`aomj.autoconfig`), by field: ``"state.bounds"`` and ``"metric.weights"`` (by
            coordinate), ``"metric.cost_weight"``, ``"controls.duration"``.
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
    features: tuple[Feature, ...]
    start_state: np.ndarray
    view: dict[str, Any]
    digest: str
    spec: dict[str, Any] = field(repr=False)
    obstacle_pairs: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), dtype=bool), repr=False)
    cost_weight: float = 1.0
    steering: Steering | None = None
    planner_defaults: dict[str, dict[str, Any]] = field(default_factory=dict)
    guessed: dict[str, Any] = field(default_factory=dict)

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
    def sites(self) -> tuple[str, ...]:
        """The label of each recorded feature (``site:tip``, ``body:hand.linvel``, ...)."""
        return tuple(f.label for f in self.features)

    @property
    def nfeatures(self) -> int:
        """The width of a state's features (the ``sites`` arrays of trees and extensions)."""
        return int(len(self.site_sensors))

    @property
    def start_x(self) -> np.ndarray:
        return self.space.project(self.start_state)

    def start_sites(self) -> np.ndarray:
        """Features of the start state."""
        return self.site_features(self.start_state[None])[0]

    def site_features(self, states: np.ndarray) -> np.ndarray:
        """Features ``(N, nfeatures)`` of physics states ``(N, nstate)``: the values the
        rollouts' sensors record for them."""
        out = np.zeros((len(states), self.nfeatures))
        if not self.nfeatures:
            return out
        d = mujoco.MjData(self.model)
        for i, s in enumerate(states):
            mujoco.mj_setState(self.model, d, s, STATE_SPEC)
            mujoco.mj_forward(self.model, d)
            out[i] = d.sensordata[self.site_sensors]
        return out

    def features_of(self, data: mujoco.MjData) -> np.ndarray:
        """The features of the state ``data`` holds, from its sensors (after ``mj_forward`` or
        ``mj_step``, which compute them for the state before the step)."""
        return data.sensordata[self.site_sensors].copy()

    def obstacle_contacts(self, data: mujoco.MjData) -> int:
        """How many of the contacts in ``data`` are infeasible."""
        n = 0
        for i in range(data.ncon):
            g1, g2 = int(data.contact.geom1[i]), int(data.contact.geom2[i])
            n += bool(g1 >= 0 and g2 >= 0 and self.obstacle_pairs[g1, g2])
        return n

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
            "guessed": self.guessed,
            "spec": str(self.spec_path),
        }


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


def problem_digest(spec: dict[str, Any], model: mujoco.MjModel,
                   functions: Sequence[Callable[..., Any]] = ()) -> str:
    """A hash of what a trajectory depends on: the parsed spec, the compiled model (so included
    MJCF files, meshes and other assets count; comments and whitespace do not) and the code of
    the Python functions the spec names (callable costs, heuristics and goals: the source of
    each one's module, so its helpers count too, else its compiled code)."""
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


def is_bare_model(name_or_path: str | Path) -> bool:
    """Whether ``name_or_path`` names an MJCF file with no spec of the same stem beside it (a
    missing one too: loading it then says the model file is missing)."""
    p = Path(str(name_or_path))
    return p.suffix == ".xml" and not p.with_suffix(".toml").exists()


def load_problem(name_or_path: str | Path) -> Problem:
    """Load and validate a bundled problem by name, a problem spec by path, or a bare MJCF
    (``model.xml`` with no ``model.toml`` beside it: planned between its keyframes ``start``
    and ``goal``, see :func:`aomj.scaffold.bare_toml`)."""
    if is_bare_model(name_or_path):
        bare = Path(str(name_or_path))
        if not bare.is_file():
            raise ProblemError("no such model file (nor a spec of that name beside it)", file=str(bare))
        from aomj.scaffold import load_bare  # a bare MJCF: the spec its keyframes imply

        return load_bare(bare)[0]
    path = _resolve(name_or_path)
    try:
        raw = path.read_bytes()
        spec = tomllib.loads(raw.decode("utf-8"))
    except (OSError, UnicodeDecodeError) as e:
        raise ProblemError(f"cannot read: {e}", file=str(path)) from None
    except tomllib.TOMLDecodeError as e:
        raise ProblemError(f"malformed TOML: {e}", file=str(path)) from None
    return build_problem(path, spec)


def _compile_model(top: Field, path: Path) -> tuple[Path, mujoco.MjSpec, mujoco.MjModel, list[MocapStage]]:
    """The MJCF's path, its MjSpec with ``[model_edits]`` applied, that spec compiled, and the
    mocap stages it has."""
    mf = top["model"]
    if not mf.present:
        raise mf.err("missing: the MJCF file of this problem, relative to the spec")
    model_path = (path.parent / mf.string()).resolve()
    if not model_path.is_file():
        raise mf.err(f"model file not found: {model_path}")
    try:
        mspec = mujoco.MjSpec.from_file(str(model_path))
        base = mspec.compile()
    except Exception as e:  # MuJoCo raises ValueError for malformed or refused MJCF
        raise ProblemError(f"MuJoCo cannot load the model: {load_error(e, model_path)}", file=str(model_path)) from None
    stages = read_model_edits(top["model_edits"], mspec, base)
    if stages:
        try:
            base = mspec.compile()
        except Exception as e:
            raise ProblemError(f"MuJoCo cannot compile the model with its mocap stages: {load_error(e, model_path)}",
                               file=str(model_path), field="model_edits") from None
    return model_path, mspec, base, stages


def _start_qpos(start: Field, model: mujoco.MjModel, names: ModelNames) -> np.ndarray | None:
    """The start's qpos, for the guesses' accelerations; None where ``[start]`` is malformed
    (read_start raises its error once the rest of the spec has been read)."""
    try:
        s = read_start(start, model, names)
    except ProblemError:
        return None
    d = mujoco.MjData(model)
    mujoco.mj_setState(model, d, s, STATE_SPEC)
    return d.qpos.copy()


def build_problem(path: Path, spec: dict[str, Any]) -> Problem:
    """Validate a parsed spec (the TOML file at ``path``) into a Problem."""
    src = Source(str(path))
    top = src.root(spec).keys(_TOP_KEYS)
    model_path, mspec, base, stages = _compile_model(top, path)
    names = ModelNames(base)
    features = FeatureList()

    start_qpos = _start_qpos(top["start"], base, names)
    anchors = anchor_holds(base, stages, start_qpos) if stages and start_qpos is not None else {}
    state = read_state(top["state"], top["metric"], names, start_qpos, goal_dofs(top["goal"].value, names))
    space = state.space
    guessed = dict(state.guessed)
    obstacles = read_obstacles(top["obstacles"], names)
    goal = GoalReader(space, names, features).read(top["goal"])
    guess_duration = state.guess.duration if state.guess is not None else None
    controls = read_controls(top["controls"], names, guess_duration)
    if not top["controls"].has("duration") and guess_duration is not None:
        guessed["controls.duration"] = list(guess_duration)
    cost = CostReader(space, names, features).cost(top["cost"], top["heuristic"], goal)
    view = read_view(top["view"], space, names, features)
    steering = read_steering(top["steering"], space, controls)
    check_sst(top["sst"])
    planner_defaults = read_planner_defaults(top["planners"])

    # contact sensors first, then one frame sensor per feature
    obstacles.add_sensors(mspec)
    features.add_sensors(mspec)
    model = mspec.compile()
    set_anchors(model, anchors)
    if not model.npair and not model.nflex and not geoms_can_collide(model).any():
        # no two geoms can ever touch: MuJoCo's collision stage only costs time, and skipping
        # it changes no number
        model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    nbase, ncontact = base.nsensordata, len(obstacles.sensors)
    contact_sensors = np.arange(nbase, nbase + ncontact)
    site_sensors = np.arange(nbase + ncontact, nbase + ncontact + features.width)

    start = read_start(top["start"], model, names)
    name = top["name"].string(path.stem)
    desc = top["description"]
    if desc.present and not isinstance(desc.value, str):
        raise desc.err(f"expected a string, got {desc.value!r}")
    problem = Problem(
        name=name, description=str(desc.value) if desc.present else "", spec_path=path, model_path=model_path,
        model=model, space=space, controls=controls, goal=goal, cost=cost,
        obstacle_geoms=obstacles.geoms, contact_sensors=contact_sensors, site_sensors=site_sensors,
        features=tuple(features.features), start_state=start, view=view,
        digest=problem_digest(spec, model, src.functions), spec=spec, obstacle_pairs=obstacles.forbidden,
        cost_weight=state.cost_weight, steering=steering, planner_defaults=planner_defaults, guessed=guessed,
    )
    check_start(start, space, model, obstacles.forbidden, names, top["start"])
    check_goal_in_bounds(goal, space, top["goal"])
    return problem
