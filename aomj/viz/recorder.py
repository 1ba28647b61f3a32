"""Rerun recordings of a planning run (the growing tree, best paths, cost plots) and of replays.

``PlanRecorder`` is an :mod:`aomj.events` listener that draws the search; ``record_replay``
animates a replayed trajectory. Both write to a stream of their own (``Recording``, from
:mod:`aomj.viz.recording`, says where it goes: a file, viewers, standard output). Used by
``aomj plan|replay --rrd/--spawn/...``.

Recording layout (entity paths)::

    world/**                    the MuJoCo scene (aomj.viz.log_scene, static; obstacles in
                                OBSTACLE_RGBA) and, after a solved run, the replay animation:
                                world/bodies/<body> Transform3D on ``sim_time``, world/trace/<x>
    <ws>/tree/edges/<k>         tree edges in the workspace view, one LineStrips3D per flush k
                                (+ AnyValues ``edge_uids``: the node uid each strip leads to)
    <ws>/tree/best              the best path so far (one thick strip, + ``best_uids``)
    <ws>/tree/best_nodes        its nodes (Points3D)
    <ws>/start, <ws>/goal       start point; goal region (sampled points, or a site-goal sphere)
    state_cost/tree/edges/<k>   the same edges in state-cost space: two planning coordinates and
    state_cost/tree/best        the accumulated cost as the third axis (the paper's Figure 1)
    state_cost/start|goal|axes  start point; goal region projected on the c = 0 plane; labelled axes
    plots/best_cost             Scalars: best cost (at NewBest)
    plots/bound                 Scalars: the cost bound cbar (at BoundChanged, finite values)
    plots/nodes                 Scalars: tree size (at Progress)
    plots/ctrl/<actuator>       replayed controls on ``sim_time`` (aomj.viz.log_replay)
    summary                     TextDocument (markdown): the result JSON and layout notes

``<ws>`` is ``world`` when the workspace coordinates are world positions (slide or free joints
along world axes, e.g. kink, quadrotor; checked numerically with forward kinematics) or for a
``view.site`` view: the tree is then drawn inside the scene. Otherwise (e.g. the pendulum's
``hinge``/``hinge.vel``) ``<ws>`` is ``workspace``: an abstract 3-D view of the planning
coordinates (2-D padded with z = 0), with the sampling box and labelled axes, and the scene gets
its own view.

Timelines: the search is logged on ``iteration`` (sequence) and ``plan_time`` (duration, planner
seconds); the replay on ``sim_time``. The blueprint has two tabs: the search, with the time panel
on ``plan_time`` (the cost plots' axis in seconds), and the replay of the best path.

How edges are drawn: every ``ExtensionsAdded`` edge is drawn along its rolled-out intermediate
states (``paths[i, :lengths[i] + 1]``), resampled to at most ``points_per_edge`` evenly spaced
rollout states that always include both end points (edges of straight-line problems are drawn
exactly; curved ones lose detail only between the kept states). Angles are unwrapped along each
edge from its parent, so an edge crossing +-pi continues past the seam instead of being drawn
across the whole range. For a ``view.site`` view the site positions of those states come from
``mj_kinematics`` when the planning coordinates include every qpos entry; otherwise the site
cannot be computed from planning states and the recorder falls back to an abstract view of the
first planning coordinates (said in ``summary``).

Batching and pruning: events are buffered and flushed as one ``(N, L, 3)`` float32 LineStrips3D
per view every ``flush_interval`` planner seconds (growing with elapsed time so long runs stay at
a few hundred entities), when ``max_batch`` edges are waiting, and before every prune, best path
and ``finish``. Each flush is its own entity ``tree/edges/<k>`` logged at the iteration of the
flush. On ``NodesPruned`` (at that iteration) every edges entity holding a pruned edge is
re-logged empty and the surviving edges of those entities are logged together as one new entity
``tree/edges/<k'>``; so the latest state of ``tree/edges/*`` is exactly the current tree,
scrubbing the timeline shows it grow and shrink, and each entity is emptied at most once (the cost
of a prune stays proportional to what changed since the last one, not to the number of flushes).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from aomj.events import BoundChanged, ExtensionsAdded, NewBest, NodesPruned, Progress
from aomj.goal import PositionGoal
from aomj.problem import STATE_SPEC, Problem
from aomj.space import TWO_PI

from .recording import Recording
from .replay import TIMELINE as SIM_TIMELINE
from .replay import log_replay
from .scene import _is_static_body, body_path, body_poses, log_scene

__all__ = ["PlanRecorder", "Recording", "ViewMap", "record_replay", "view_map"]

#: Sequence timeline of the search.
ITERATION = "iteration"

#: Duration timeline of the search (planner seconds).
PLAN_TIME = "plan_time"

#: Names of the blueprint's two tabs.
SEARCH_TAB = "Search (timeline plan_time)"
REPLAY_TAB = "Replay (timeline sim_time)"

EDGE_RGBA = (90, 140, 200, 255)
EDGE_SC_RGBA = (120, 120, 220, 255)
BEST_RGBA = (255, 200, 0, 255)
START_RGBA = (40, 200, 60, 255)
GOAL_RGBA = (40, 220, 90, 255)
BOUNDS_RGBA = (160, 160, 160, 255)
EDGE_RADIUS = -0.6   # negative radii are UI points: the same width at any zoom and scale
BEST_RADIUS = -2.5


def time_panel(timeline: str, play_state: str, **kw: Any) -> rrb.TimePanel:
    """The blueprint's time panel on ``timeline``. rerun 0.41 also takes the play state
    (``"following"`` while planning, ``"playing"`` for a replay); 0.46 moved the play state out of
    the blueprint (it is the live viewer's to set), so it is passed only where accepted."""
    try:
        return rrb.TimePanel(timeline=timeline, play_state=play_state, **kw)  # type: ignore[call-arg, arg-type]
    except TypeError:
        return rrb.TimePanel(timeline=timeline, **kw)


# --------------------------------------------------------------------------------------------
# Views: planning states -> 3-D points
# --------------------------------------------------------------------------------------------


def _qpos_columns(model: mujoco.MjModel) -> np.ndarray:
    """Column of each qpos entry in the FULLPHYSICS state vector."""
    d = mujoco.MjData(model)
    d.qpos[:] = 1000.0 + np.arange(model.nq)
    d.qvel[:] = -1.0
    d.time = -5.0
    s = np.empty(mujoco.mj_stateSize(model, STATE_SPEC))
    mujoco.mj_getState(model, d, s, STATE_SPEC)
    cols = np.empty(model.nq, dtype=np.int64)
    for j in range(model.nq):
        hit = np.flatnonzero(s == 1000.0 + j)
        cols[j] = hit[0]
    return cols


@dataclass
class ViewMap:
    """How planning states become 3-D points in one view.

    ``kind`` is ``"world"`` (an affine map of workspace coordinates onto a body's world
    position), ``"site"`` (forward kinematics of a site), ``"coords"`` (planning coordinates
    drawn as they are, z = 0 when two) or ``"state_cost"`` (two coordinates and the cost).
    """

    kind: str
    root: str
    coords: np.ndarray            # planning-coordinate indices used (k,)
    names: list[str]
    wrap: np.ndarray              # which of coords are angles (k,)
    offset: np.ndarray            # (3,) affine offset (world / coords)
    matrix: np.ndarray            # (3, k) affine matrix (world / coords)
    note: str = ""
    cost_scale: float = 1.0
    site_id: int = -1
    body_id: int = -1

    def points(self, x: np.ndarray, cost: np.ndarray | None = None, *, problem: Problem | None = None,
               unwrap_axis: int | None = None) -> np.ndarray:
        """3-D float32 points of planning states ``x (..., n)`` (and costs ``(...)``).

        ``unwrap_axis``: unwrap angle coordinates along that axis of ``x`` first (a polyline).
        """
        v = np.asarray(x, dtype=np.float64)
        if self.kind == "site":
            assert problem is not None
            return _site_points(problem, v, self.site_id).astype(np.float32)
        v = v[..., self.coords]
        if unwrap_axis is not None and self.wrap.any():
            v = v.copy()
            v[..., self.wrap] = np.unwrap(v[..., self.wrap], axis=unwrap_axis, period=TWO_PI)
        if self.kind == "state_cost":
            assert cost is not None
            out = np.empty(v.shape[:-1] + (3,), dtype=np.float32)
            out[..., :2] = v[..., :2]
            out[..., 2] = np.asarray(cost) * self.cost_scale
            return out
        return (self.offset + v @ self.matrix.T).astype(np.float32)


def _site_points(problem: Problem, x: np.ndarray, site_id: int) -> np.ndarray:
    """Site positions of planning states ``x (..., n)`` (the other state entries from the start)."""
    m = problem.model
    flat = x.reshape(-1, x.shape[-1])
    d = mujoco.MjData(m)
    state = problem.start_state.copy()
    cols = problem.space.columns
    out = np.empty((len(flat), 3))
    for i, xi in enumerate(flat):
        state[cols] = xi
        mujoco.mj_setState(m, d, state, STATE_SPEC)
        mujoco.mj_kinematics(m, d)
        out[i] = d.site_xpos[site_id]
    return out.reshape(x.shape[:-1] + (3,))


def _world_map(problem: Problem, coords: np.ndarray) -> tuple[int, np.ndarray, np.ndarray] | None:
    """(body, offset, matrix) if the coordinates move some body's world position rigidly along
    orthonormal world directions (slide joints along world axes, a free joint's x/y/z)."""
    m = problem.model
    qcols = _qpos_columns(m)
    scols = problem.space.columns[coords]
    if not np.isin(scols, qcols).all():
        return None
    d = mujoco.MjData(m)

    def xpos(state: np.ndarray) -> np.ndarray:
        mujoco.mj_setState(m, d, state, STATE_SPEC)
        mujoco.mj_kinematics(m, d)
        return d.xpos.copy()

    s0 = problem.start_state.copy()
    p0 = xpos(s0)
    k = len(coords)
    J = np.empty((k, m.nbody, 3))
    delta = 0.1
    for i, c in enumerate(scols):
        s = s0.copy()
        s[c] += delta
        J[i] = (xpos(s) - p0) / delta
    rng = np.random.default_rng(0)
    for b in range(1, m.nbody):
        if _is_static_body(m, b):
            continue
        A = J[:, b, :].T  # (3, k)
        if not np.allclose(A.T @ A, np.eye(k), atol=1e-6):
            continue
        x0 = s0[scols]
        ok = True
        for _ in range(2):  # affine check at other points
            s = s0.copy()
            dx = rng.uniform(-0.5, 0.5, size=k)
            s[scols] = x0 + dx
            if not np.allclose(xpos(s)[b], p0[b] + A @ dx, atol=1e-6):
                ok = False
                break
        if ok:
            return b, p0[b] - A @ x0, A
    return None


def view_map(problem: Problem) -> tuple[ViewMap, ViewMap]:
    """The (workspace, state-cost) view maps of a problem (module docstring)."""
    sp = problem.space
    names = list(sp.names)
    view = problem.view or {}
    notes = []
    ws: ViewMap | None = None
    site = view.get("site")
    if site is not None:
        m = problem.model
        sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, site)
        covers = np.isin(_qpos_columns(m), sp.columns).all()
        if sid >= 0 and covers:
            ws = ViewMap("site", "world", np.arange(sp.dim), names, sp.wrap.copy(), np.zeros(3),
                         np.zeros((3, sp.dim)), note=f"workspace view: site {site!r} by forward kinematics",
                         site_id=sid)
        else:
            notes.append(f"view.site {site!r}: the planning coordinates do not determine qpos, so the "
                         "site cannot be computed from planning states; showing planning coordinates")
        coords = np.arange(min(3, sp.dim))
    else:
        coords = np.array([sp.index(c) for c in view.get("workspace", names[:3])])
    if ws is None:
        hit = _world_map(problem, coords)
        if hit is not None and site is None:
            b, off, A = hit
            ws = ViewMap("world", "world", coords, [names[c] for c in coords], sp.wrap[coords].copy(), off, A,
                         note=f"workspace view: {', '.join(names[c] for c in coords)} as the world position "
                              f"of body {mujoco.mj_id2name(problem.model, mujoco.mjtObj.mjOBJ_BODY, b)!r}",
                         body_id=b)
        else:
            k = len(coords)
            A = np.zeros((3, k))
            A[np.arange(k), np.arange(k)] = 1.0
            ws = ViewMap("coords", "workspace", coords, [names[c] for c in coords], sp.wrap[coords].copy(),
                         np.zeros(3), A, note="; ".join(notes + [
                             f"workspace view: planning coordinates {', '.join(names[c] for c in coords)}"
                             + (" (z = 0)" if k == 2 else "")]))
    sc_coords = ws.coords[:2] if ws.kind != "site" else np.arange(min(2, sp.dim))
    if len(sc_coords) < 2:  # a 1-D planning space: pad with the same coordinate
        sc_coords = np.array([sc_coords[0], sc_coords[0]])
    sc = ViewMap("state_cost", "state_cost", sc_coords, [names[c] for c in sc_coords], sp.wrap[sc_coords].copy(),
                 np.zeros(3), np.zeros((3, 2)),
                 note=f"state-cost view: {names[sc_coords[0]]}, {names[sc_coords[1]]}, cost")
    return ws, sc


# --------------------------------------------------------------------------------------------
# The plan recorder
# --------------------------------------------------------------------------------------------


@dataclass
class _Flush:
    """One logged batch of edges: its points in both views and which are still in the tree."""

    ws: np.ndarray      # (N, L, 3) float32
    sc: np.ndarray      # (N, L, 3) float32
    uids: np.ndarray    # (N,)
    alive: np.ndarray   # (N,) bool


class PlanRecorder:
    """An :mod:`aomj.events` listener that records the search into ``rec`` (module docstring).

    Args:
        problem: the problem being planned.
        rec: the stream to write to, or a :class:`Recording` (then a failed write of its file, a
            full disk, raises :class:`aomj.OutputError` from the next flush, which stops planning).
        points_per_edge: rollout states kept per edge (>= 2; both end points always kept).
        flush_interval: planner seconds between flushes (grows to 1 % of elapsed time).
        max_batch: flush when this many edges are waiting.
        cost_scale: factor on the cost axis of the state-cost view.
        replay: on a solved ``finish``, also log the replayed best trajectory.
        send_blueprint: send :meth:`blueprint` as the recording's default layout.

    ``overhead`` / ``overhead_cpu`` accumulate the wall / CPU seconds spent inside the recorder's
    event calls (not ``finish``; rerun encodes and writes in its own threads, not counted here).
    """

    def __init__(self, problem: Problem, rec: rr.RecordingStream | Recording, *, points_per_edge: int = 9,
                 flush_interval: float = 0.25, max_batch: int = 20000, cost_scale: float = 1.0,
                 replay: bool = True, send_blueprint: bool = True):
        if points_per_edge < 2:
            raise ValueError(f"points_per_edge must be >= 2, got {points_per_edge}")
        if not flush_interval > 0 or max_batch < 1:
            raise ValueError("flush_interval must be > 0 and max_batch >= 1")
        self.problem = problem
        self.recording = rec if isinstance(rec, Recording) else None
        self.rec = rec.rec if isinstance(rec, Recording) else rec
        #: the exception an event call raised (the recording then stops being reliable)
        self.failed: BaseException | None = None
        self.L = int(points_per_edge)
        self.flush_interval = float(flush_interval)
        self.max_batch = int(max_batch)
        self.replay = replay
        self.send_blueprint = send_blueprint
        self.ws, self.sc = view_map(problem)
        self.sc.cost_scale = float(cost_scale)
        self.flushes: list[_Flush] = []
        self._pending: list[ExtensionsAdded] = []
        self._npending = 0
        self._uid_flush = np.full(1024, -1, dtype=np.int64)
        self._uid_row = np.zeros(1024, dtype=np.int64)
        self._started = False
        self._last_flush_t = 0.0
        self._it = 0
        self._t = 0.0
        self.best_uids: np.ndarray | None = None
        self.best_cost = math.inf
        self.bound = math.inf
        self.overhead = 0.0
        self.overhead_cpu = 0.0
        self.events = 0

    # ---- entity paths
    def edges_path(self, view: str, k: int) -> str:
        return f"{self._root(view)}/tree/edges/{k}"

    def _root(self, view: str) -> str:
        return self.ws.root if view == "ws" else self.sc.root

    # ---- listener
    def __call__(self, ev: Any) -> None:
        t0 = time.perf_counter()
        c0 = time.thread_time()
        try:
            self.events += 1
            if not self._started:
                self._start()
            if isinstance(ev, ExtensionsAdded):
                if len(ev.uids):
                    self._pending.append(ev)
                    self._npending += len(ev.uids)
                self._it, self._t = ev.iteration, ev.time
                if self._npending >= self.max_batch or ev.time - self._last_flush_t >= self._interval(ev.time):
                    self._flush()
            elif isinstance(ev, NodesPruned):
                self._flush()
                self._set_time(ev.iteration, ev.time)
                self._prune(ev.uids)
            elif isinstance(ev, NewBest):
                self._flush()
                self._set_time(ev.iteration, ev.time)
                self._log_best(ev.uids, ev.x, ev.costs)
                self.best_cost = float(ev.cost)
                self.rec.log("plots/best_cost", rr.Scalars(ev.cost))
            elif isinstance(ev, BoundChanged):
                self.bound = float(ev.bound)
                if math.isfinite(ev.bound):
                    self._set_time(ev.iteration, ev.time)
                    self.rec.log("plots/bound", rr.Scalars(ev.bound))
            elif isinstance(ev, Progress):
                self._set_time(ev.iteration, ev.time)
                self.rec.log("plots/nodes", rr.Scalars(float(ev.nodes)))
                if self._pending and ev.time - self._last_flush_t >= self._interval(ev.time):
                    self._flush()
        except Exception as e:
            self.failed = e
            raise
        finally:
            self.overhead += time.perf_counter() - t0
            self.overhead_cpu += time.thread_time() - c0

    def _interval(self, t: float) -> float:
        return max(self.flush_interval, 0.01 * t)

    def _set_time(self, it: int, t: float) -> None:
        self.rec.set_time(ITERATION, sequence=int(it))
        self.rec.set_time(PLAN_TIME, duration=float(t))

    # ---- scene, blueprint, static helpers
    def _start(self) -> None:
        self._started = True
        p = self.problem
        log_scene(self.rec, p.model, "world", set(p.obstacle_geoms.tolist()))
        if self.send_blueprint:
            self.rec.send_blueprint(self.blueprint(), make_active=True, make_default=True)
        self._set_time(0, 0.0)
        # bodies at the start pose on the search timelines (the replay animates them on sim_time)
        pos, mat = body_poses(p.model, p.start_state[_qpos_columns(p.model)])
        for b in range(1, p.model.nbody):
            if not _is_static_body(p.model, b):
                self.rec.log(body_path(p.model, b), rr.Transform3D(translation=pos[0, b], mat3x3=mat[0, b]))
        self._log_static()

    def _log_static(self) -> None:
        p = self.problem
        step = rr.components.InterpolationMode.StepAfter
        self.rec.log("plots/best_cost", rr.SeriesLines(names=["best cost"], colors=[BEST_RGBA], widths=[2.0],
                                                       interpolation_mode=step), static=True)
        self.rec.log("plots/bound", rr.SeriesLines(names=["bound"], colors=[(230, 90, 60, 255)], widths=[2.0],
                                                   interpolation_mode=step), static=True)
        self.rec.log("plots/nodes", rr.SeriesLines(names=["nodes"], colors=[EDGE_RGBA]), static=True)
        rng = np.random.default_rng(0)
        x0 = p.start_x[None]
        for vm in (self.ws, self.sc):
            cost0 = np.zeros(1)
            if vm.root != "world":
                self.rec.log(vm.root, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
            self.rec.log(f"{vm.root}/start", rr.Points3D(vm.points(x0, cost0, problem=p), radii=[-5.0],
                                                         colors=[START_RGBA], labels=["start"]), static=True)
            if vm.kind in ("coords", "state_cost"):
                self._log_axes(vm)
            goal = p.goal
            if isinstance(goal, PositionGoal):
                if vm.kind in ("site", "world"):
                    self._log_position_goal(vm, goal)
                continue
            if vm.kind == "site":
                continue  # a state-space goal has no single site position to draw
            gx = goal.sample(rng, 600, p.space.lower, p.space.upper)
            # only the view's coordinates matter: fix the rest at the start state
            other = np.setdiff1d(np.arange(p.space.dim), np.concatenate([vm.coords, goal.columns]))
            gx[:, other] = p.start_x[other]
            pts = vm.points(gx, np.zeros(len(gx)), problem=p)
            self.rec.log(f"{vm.root}/goal", rr.Points3D(pts, radii=[-1.5], colors=[GOAL_RGBA]), static=True)

    def _log_position_goal(self, vm: ViewMap, goal: PositionGoal) -> None:
        """An entity goal as the region its position must reach: an ellipsoid of the goal's
        radius on the axes that count, and as long as the model on the others, around the fixed
        target or the target entity's position at the start state (a moving target moves on)."""
        p = self.problem
        center = goal.center if goal.target_columns is None else p.start_sites()[goal.target_columns]
        half = np.where(goal.axes, goal.radius, max(float(p.model.stat.extent), goal.radius))
        self.rec.log(f"{vm.root}/goal", rr.Ellipsoids3D(
            centers=[center], half_sizes=[half], colors=[(40, 220, 90, 90)], labels=["goal"]), static=True)

    def _log_axes(self, vm: ViewMap) -> None:
        """Sampling box outline and labelled axes for abstract views."""
        sp = self.problem.space
        lo, hi = sp.lower[vm.coords], sp.upper[vm.coords]
        k = 2 if vm.kind == "state_cost" else len(vm.coords)
        lo3 = np.zeros(3)
        hi3 = np.zeros(3)
        lo3[:k], hi3[:k] = lo[:k], hi[:k]
        if vm.kind == "state_cost":
            span = float(max(hi3[0] - lo3[0], hi3[1] - lo3[1]))
            hi3[2] = 0.5 * span
        corners = np.array([[lo3[0], lo3[1]], [hi3[0], lo3[1]], [hi3[0], hi3[1]], [lo3[0], hi3[1]], [lo3[0], lo3[1]]])
        rect = np.column_stack([corners, np.full(5, lo3[2])]).astype(np.float32)
        self.rec.log(f"{vm.root}/bounds", rr.LineStrips3D([rect], colors=[BOUNDS_RGBA], radii=[-0.7]), static=True)
        labels = list(vm.names[:k]) + (["cost"] if vm.kind == "state_cost" else [])
        vecs = np.diag(hi3 - lo3)[: len(labels)]
        if vm.kind == "state_cost":
            vecs[2] = [0.0, 0.0, hi3[2]]
        self.rec.log(f"{vm.root}/axes", rr.Arrows3D(vectors=vecs, origins=[lo3] * len(labels), labels=labels,
                                                    colors=[(200, 80, 80, 255), (80, 200, 80, 255),
                                                            (80, 80, 220, 255)][: len(labels)],
                                                    radii=[-1.0]), static=True)

    def views(self, cost_max: float | None = None) -> dict[str, Any]:
        """The blueprint's views by name: ``workspace``, ``scene`` (only when the workspace is
        abstract), ``state_cost``, ``best_cost``, ``bound``, ``nodes``, ``summary`` (the search)
        and ``replay``, ``controls`` (the replay of the best path, on ``sim_time``).
        ``cost_max`` (e.g. the first solution's cost) aims the state-cost camera."""
        out: dict[str, Any] = {}
        out["workspace"] = rrb.Spatial3DView(
            name="Workspace" if self.ws.root == "world" else f"Workspace ({', '.join(self.ws.names)})",
            origin=f"/{self.ws.root}", eye_controls=self._eye())
        if self.ws.root != "world":
            out["scene"] = rrb.Spatial3DView(name="Scene", origin="/world", eye_controls=self._scene_eye())
        out["state_cost"] = rrb.Spatial3DView(
            name=f"State-cost ({self.sc.names[0]}, {self.sc.names[1]}, cost)", origin="/state_cost",
            eye_controls=self._sc_eye(cost_max))
        whole = rrb.TimeAxis(view_range=rrb.TimeRange(start=rrb.TimeRangeBoundary.infinite(),
                                                      end=rrb.TimeRangeBoundary.infinite()))
        out["best_cost"] = rrb.TimeSeriesView(name="Best cost", origin="/plots/best_cost", axis_x=whole)
        out["bound"] = rrb.TimeSeriesView(name="Cost bound", origin="/plots/bound", axis_x=whole)
        out["nodes"] = rrb.TimeSeriesView(name="Tree size", origin="/plots/nodes", axis_x=whole)
        out["summary"] = rrb.TextDocumentView(name="Summary", origin="/summary")
        # the scene without the tree, so the replayed bodies and their trace stand out
        out["replay"] = rrb.Spatial3DView(name="Replay of the best path", origin="/world",
                                          contents=["+ $origin/**", "- /world/tree/**"],
                                          eye_controls=self._eye() if self.ws.root == "world" else self._scene_eye())
        out["controls"] = rrb.TimeSeriesView(name="Controls", origin="/plots/ctrl")
        return out

    def blueprint(self, cost_max: float | None = None) -> rrb.Blueprint:
        """The default layout, two tabs: the search (workspace (+ scene), state-cost, cost plots,
        summary) and the replay of the best path with its controls. The time panel is on
        ``plan_time`` (so the cost plots' axis is planner seconds), following the newest data;
        the replay plays on the ``sim_time`` timeline, which its tab's name says."""
        v = self.views(cost_max)
        left: Any = v["workspace"]
        if "scene" in v:
            left = rrb.Vertical(v["workspace"], v["scene"], row_shares=[3, 2])
        right = rrb.Vertical(v["best_cost"], v["bound"], v["nodes"], v["summary"])
        search = rrb.Horizontal(left, v["state_cost"], right, column_shares=[3, 3, 2], name=SEARCH_TAB)
        replay = rrb.Horizontal(v["replay"], v["controls"], column_shares=[3, 2], name=REPLAY_TAB)
        return rrb.Blueprint(
            rrb.Tabs(search, replay, active_tab=0),
            time_panel(PLAN_TIME, "following"),
            collapse_panels=True,
        )

    def _box(self, vm: ViewMap) -> tuple[np.ndarray, np.ndarray]:
        """World/view corners of the sampling box over a view's first two coordinates."""
        sp = self.problem.space
        c = vm.coords[:2]
        lo, hi = sp.lower[c], sp.upper[c]
        if vm.kind == "world":
            return vm.offset + vm.matrix[:, :2] @ lo, vm.offset + vm.matrix[:, :2] @ hi
        return np.array([lo[0], lo[1], 0.0]), np.array([hi[0], hi[1], 0.0])

    def _eye(self) -> rrb.EyeControls3D | None:
        """Top-down camera for 2-D workspaces (kink, car, the pendulum's phase plane, ...)."""
        if self.ws.kind not in ("world", "coords") or len(self.ws.coords) != 2:
            return None
        a, b = self._box(self.ws)
        c = 0.5 * (a + b)
        span = float(np.max(np.abs(b - a)))
        return rrb.EyeControls3D(position=c + np.array([0.0, -0.2 * span, 1.15 * span]), look_target=c,
                                 eye_up=[0.0, 0.0, 1.0])

    def _scene_eye(self) -> rrb.EyeControls3D:
        """A front (-y), slightly raised camera on the first moving body's start position (the
        pivot of a pendulum or acrobot, a cart), at 1.5 x the model's extent (mjModel.stat)."""
        m = self.problem.model
        pos, _ = body_poses(m, self.problem.start_state[_qpos_columns(m)])
        moving = [b for b in range(1, m.nbody) if not _is_static_body(m, b)]
        c = pos[0, moving[0]] if moving else np.asarray(m.stat.center, dtype=np.float64)
        d = 1.5 * max(float(m.stat.extent), 1e-3)
        return rrb.EyeControls3D(position=c + d * np.array([0.25, -1.0, 0.3]), look_target=c,
                                 eye_up=[0.0, 0.0, 1.0])

    def _sc_eye(self, cost_max: float | None) -> rrb.EyeControls3D | None:
        """An oblique camera on the state-cost box when the cost range is known."""
        if cost_max is None or not math.isfinite(cost_max) or self.sc.kind != "state_cost":
            return None
        a, b = self._box(self.sc)
        top = float(cost_max) * self.sc.cost_scale
        c = 0.5 * (a + b) + np.array([0.0, 0.0, 0.5 * top])
        span = float(max(np.max(np.abs(b - a)), top))
        return rrb.EyeControls3D(position=c + span * np.array([0.55, -1.0, 0.6]), look_target=c,
                                 eye_up=[0.0, 0.0, 1.0])

    # ---- edges
    def _flush(self) -> None:
        if not self._pending:
            return
        evs, self._pending, self._npending = self._pending, [], 0
        L = self.L
        frac = np.linspace(0.0, 1.0, L)
        ws_parts, sc_parts, uid_parts = [], [], []
        for ev in evs:
            lengths = np.asarray(ev.lengths, dtype=np.int64)
            idx = np.rint(frac[None, :] * lengths[:, None]).astype(np.int64)   # (B, L)
            rows = np.arange(len(lengths))[:, None]
            X = ev.paths[rows, idx]                                             # (B, L, n)
            C = ev.path_costs[rows, idx]                                        # (B, L)
            ws_parts.append(self.ws.points(X, C, problem=self.problem, unwrap_axis=1))
            sc_parts.append(self.sc.points(X, C, unwrap_axis=1))
            uid_parts.append(np.asarray(ev.uids, dtype=np.int64))
        uids = np.concatenate(uid_parts)
        self._set_time(self._it, self._t)
        self._add_flush(np.concatenate(ws_parts), np.concatenate(sc_parts), uids)
        self._last_flush_t = self._t
        if self.recording is not None:
            self.recording.check()

    def _add_flush(self, ws: np.ndarray, sc: np.ndarray, uids: np.ndarray) -> None:
        """Log a new edges entity (at the current time) and index its uids."""
        k = len(self.flushes)
        self.flushes.append(_Flush(ws, sc, uids, np.ones(len(uids), dtype=bool)))
        top = int(uids.max()) + 1
        if top > len(self._uid_flush):
            cap = max(top, 2 * len(self._uid_flush))
            self._uid_flush = np.concatenate([self._uid_flush, np.full(cap - len(self._uid_flush), -1, np.int64)])
            self._uid_row = np.concatenate([self._uid_row, np.zeros(cap - len(self._uid_row), np.int64)])
        self._uid_flush[uids] = k
        self._uid_row[uids] = np.arange(len(uids))
        self._log_flush(k)

    def _log_flush(self, k: int) -> None:
        f = self.flushes[k]
        a = f.alive
        ws, sc, uids = (f.ws, f.sc, f.uids) if a.all() else (f.ws[a], f.sc[a], f.uids[a])
        self.rec.log(self.edges_path("ws", k), rr.LineStrips3D(ws, colors=[EDGE_RGBA], radii=[EDGE_RADIUS]),
                     rr.AnyValues(edge_uids=uids))
        self.rec.log(self.edges_path("sc", k), rr.LineStrips3D(sc, colors=[EDGE_SC_RGBA], radii=[EDGE_RADIUS]),
                     rr.AnyValues(edge_uids=uids))

    def _prune(self, uids: np.ndarray) -> None:
        """Remove pruned edges: every affected edges entity is re-logged empty and their
        surviving edges are logged together as one new entity (so later prunes touch few)."""
        u = np.asarray(uids, dtype=np.int64)
        u = u[(u >= 0) & (u < len(self._uid_flush))]
        fl = self._uid_flush[u]
        known = fl >= 0
        u, fl = u[known], fl[known]
        if len(u) == 0:
            return
        rows = self._uid_row[u]
        self._uid_flush[u] = -1
        ws_parts, sc_parts, uid_parts = [], [], []
        for k in np.unique(fl).tolist():
            f = self.flushes[k]
            f.alive[rows[fl == k]] = False
            if f.alive.any():
                ws_parts.append(f.ws[f.alive])
                sc_parts.append(f.sc[f.alive])
                uid_parts.append(f.uids[f.alive])
            self.flushes[k] = _Flush(f.ws[:0], f.sc[:0], f.uids[:0], f.alive[:0])
            self._log_flush(k)
        if uid_parts:
            self._add_flush(np.concatenate(ws_parts), np.concatenate(sc_parts), np.concatenate(uid_parts))

    # ---- best path
    def _edge_points(self, uid: int) -> tuple[np.ndarray, np.ndarray] | None:
        if not 0 <= uid < len(self._uid_flush) or self._uid_flush[uid] < 0:
            return None
        f = self.flushes[int(self._uid_flush[uid])]
        r = int(self._uid_row[uid])
        return f.ws[r], f.sc[r]

    def _log_best(self, uids: np.ndarray, x: np.ndarray, costs: np.ndarray) -> None:
        p = self.problem
        ws_nodes = self.ws.points(x, costs, problem=p)
        sc_nodes = self.sc.points(x, costs)
        ws_pts, sc_pts = [ws_nodes[:1]], [sc_nodes[:1]]
        node_idx = [0]
        for i, u in enumerate(np.asarray(uids)[1:], start=1):
            e = self._edge_points(int(u))
            if e is None:  # not recorded (should not happen): a chord between the nodes
                ws_pts.append(ws_nodes[i: i + 1])
                sc_pts.append(sc_nodes[i: i + 1])
            else:
                ws_pts.append(e[0][1:])
                sc_pts.append(e[1][1:])
            node_idx.append(node_idx[-1] + len(ws_pts[-1]))
        ws_line = np.concatenate(ws_pts)
        sc_line = np.concatenate(sc_pts)
        # continuous across the +-pi seam along the whole path (edges were unwrapped from their parents)
        for vm, line in ((self.ws, ws_line), (self.sc, sc_line)):
            if vm.kind != "site" and vm.wrap.any():
                axes = np.flatnonzero(vm.wrap) if vm.kind != "state_cost" else np.flatnonzero(vm.wrap[:2])
                for a in axes:
                    line[:, a] = np.unwrap(line[:, a], period=TWO_PI)
        self.best_uids = np.asarray(uids).copy()
        self.rec.log(f"{self.ws.root}/tree/best", rr.LineStrips3D([ws_line], colors=[BEST_RGBA], radii=[BEST_RADIUS]),
                     rr.AnyValues(best_uids=self.best_uids))
        self.rec.log(f"{self.ws.root}/tree/best_nodes",
                     rr.Points3D(ws_line[node_idx], colors=[BEST_RGBA], radii=[-3.0]))
        self.rec.log(f"{self.sc.root}/tree/best", rr.LineStrips3D([sc_line], colors=[BEST_RGBA], radii=[BEST_RADIUS]),
                     rr.AnyValues(best_uids=self.best_uids))
        self.rec.log(f"{self.sc.root}/tree/best_nodes",
                     rr.Points3D(sc_line[node_idx], colors=[BEST_RGBA], radii=[-3.0]))

    # ---- end of the run
    def finish(self, result: Any) -> None:
        """Flush, log the summary (result JSON) and, if solved, the replayed trajectory."""
        if not self._started:
            self._start()
        self._flush()
        self._set_time(max(self._it, int(getattr(result, "iterations", self._it))),
                       float(getattr(result, "wall_time", self._t)))
        self.rec.log("plots/nodes", rr.Scalars(float(getattr(result, "nodes", 0))))
        if math.isfinite(self.best_cost):  # hold the last best cost until the end of the run
            self.rec.log("plots/best_cost", rr.Scalars(self.best_cost))
        if math.isfinite(self.bound):
            self.rec.log("plots/bound", rr.Scalars(self.bound))
        rep = None
        if self.replay and getattr(result, "solved", False) and result.trajectory is not None:
            from aomj.trajectory import replay

            rep = replay(self.problem, result.trajectory)
            record_replay(self.problem, rep, self.rec, scene=False, blueprint=False)
        self._set_time(max(self._it, int(getattr(result, "iterations", self._it))),
                       float(getattr(result, "wall_time", self._t)))
        self.rec.log("summary", rr.TextDocument(self.summary(result, rep), media_type="text/markdown"))

    def summary(self, result: Any, rep: Any = None) -> str:
        """Markdown text of the summary document."""
        res = result.to_json() if hasattr(result, "to_json") else {}
        wall = float(res.get("wall_time") or 0.0)
        lines = [f"# aomj plan {self.problem.name}", ""]
        if res:
            state = f"cost **{res['cost']:.6g}**" if res.get("solved") else "**no solution**"
            lines.append(f"{res.get('planner', '')}: {state}, {res.get('iterations')} iterations, "
                         f"{res.get('nodes')} nodes, {wall:.2f} s")
        if rep is not None:
            r = rep.report()
            lines.append(f"replay (mj_step): reached goal {r['reached_goal']}, {r['obstacle_contacts']} obstacle "
                         f"contacts, cost {r['cost']:.6g}")
        lines += ["", "## Views", f"- {self.ws.note}", f"- {self.sc.note}",
                  f"- edges: rolled-out states, {self.L} per edge; {len(self.flushes)} flush entities; "
                  f"recorder time {self.overhead:.3f} s wall, {self.overhead_cpu:.3f} s CPU"
                  + (f" ({100 * self.overhead / wall:.1f} % / {100 * self.overhead_cpu / wall:.1f} % of the "
                     "planning time)" if wall > 0 else ""),
                  "", "## Result", "```json", json.dumps(res, indent=1, default=_json_default), "```"]
        return "\n".join(lines)


def _json_default(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    return str(o)


# --------------------------------------------------------------------------------------------
# Replays
# --------------------------------------------------------------------------------------------


def record_replay(problem: Problem, rep: Any, rec: rr.RecordingStream, *, scene: bool = True,
                  blueprint: bool = True) -> None:
    """Log a replayed trajectory (``aomj.trajectory.Replay``): scene, body poses on ``sim_time``
    (one send_columns call per body), the traced path (the view's site, else the last named site
    on a moving body, else the first moving body) and the controls."""
    m = problem.model
    if scene:
        log_scene(rec, m, "world", set(problem.obstacle_geoms.tolist()))
    site = (problem.view or {}).get("site")
    if site is None:
        # a body's origin can sit still (a pendulum's pivot): prefer a site on a moving body
        moving = [i for i in range(m.nsite) if m.body_weldid[m.site_bodyid[i]] != 0]
        if moving:
            site = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SITE, moving[-1]) or None
    log_replay(rec, m, rep.times, rep.qpos, rep.ctrl, root="world", trace_site=site)
    if blueprint:
        rec.send_blueprint(rrb.Blueprint(
            rrb.Horizontal(rrb.Spatial3DView(name="Replay", origin="/world"),
                           rrb.TimeSeriesView(name="Controls", origin="/plots/ctrl"), column_shares=[3, 2]),
            time_panel(SIM_TIMELINE, "playing"),
            collapse_panels=True), make_active=True, make_default=True)
