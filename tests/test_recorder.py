"""Tests for aomj.viz.recorder: record planning runs and replays into .rrd files, read them back
with rerun's RrdReader and compare with the planner's events, its result and MuJoCo."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pytest
import rerun as rr
from rerun.chunk import RrdReader

import aomj
from aomj.cli import main
from aomj.events import ExtensionsAdded, NewBest, NodesPruned
from aomj.space import TWO_PI
from aomj.viz.recorder import PlanRecorder, Recording, record_replay


# ---------------------------------------------------------------------------------- reading back


def _chunks(path: Path, content: str, **kw: Any) -> list[Any]:
    return RrdReader(str(path)).stream().filter(content=content, **kw).to_chunks()


def _entities(path: Path) -> set[str]:
    return {c.entity_path for c in RrdReader(str(path)).stream().to_chunks()}


def _latest_rows(path: Path, content: str, component: str, timeline: str = "iteration") -> dict[str, dict[str, Any]]:
    """For every entity under ``content``: its last row on ``timeline`` (ties: logged last)."""
    best: dict[str, tuple[tuple[int, bytes], dict[str, Any]]] = {}
    for ch in _chunks(path, content, is_static=False):
        b = ch.to_record_batch()
        if component not in b.schema.names:
            continue
        t = b.column(timeline).to_pylist()
        rid = b.column("rerun.controls.RowId").to_pylist()
        cols = {n: b.column(n).to_pylist() for n in b.schema.names if n not in ("log_time", "plan_time", "sim_time")}
        for i in range(b.num_rows):
            if cols[component][i] is None:
                continue
            key = (int(t[i]), rid[i])
            if ch.entity_path not in best or key > best[ch.entity_path][0]:
                best[ch.entity_path] = (key, {n: cols[n][i] for n in cols})
    return {e: row for e, (_, row) in best.items()}


class Listener:
    """Counts events alongside the recorder."""

    def __init__(self) -> None:
        self.events: list[Any] = []

    def __call__(self, ev: Any) -> None:
        self.events.append(ev)

    def alive(self) -> set[int]:
        """Uids in the tree after all events, replaying adds and prunes in order."""
        s: set[int] = set()
        for ev in self.events:
            if isinstance(ev, ExtensionsAdded):
                s.update(int(u) for u in ev.uids)
            elif isinstance(ev, NodesPruned):
                s.difference_update(int(u) for u in ev.uids)
        return s

    def nodes(self) -> dict[int, tuple[np.ndarray, int]]:
        """Last-added (x, parent uid) per uid."""
        out: dict[int, tuple[np.ndarray, int]] = {}
        for ev in self.events:
            if isinstance(ev, ExtensionsAdded):
                for u, x, pu in zip(ev.uids, ev.x, ev.parent_uids):
                    out[int(u)] = (np.asarray(x), int(pu))
        return out

    def last_best(self) -> NewBest:
        return [ev for ev in self.events if isinstance(ev, NewBest)][-1]


def _plan(tmp_path: Path, name: str, iterations: int, seed: int, settings: dict | None = None,
          **rec_kw: Any) -> dict[str, Any]:
    problem = aomj.load_problem(name)
    path = tmp_path / f"{name}.rrd"
    recording = Recording(str(path), name=f"test {name}")
    recorder = PlanRecorder(problem, recording.rec, **rec_kw)
    counter = Listener()
    result = aomj.plan(problem, iterations=iterations, seed=seed, settings=settings, listeners=[counter],
                       recorder=recorder)
    recorder.finish(result)
    recording.close()
    return {"problem": problem, "path": path, "recorder": recorder, "events": counter, "result": result}


@pytest.fixture(scope="module")
def kink(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    # small batches so that there are many flush entities and prunes re-log some of them
    run = _plan(tmp_path_factory.mktemp("kink"), "kink", 300, 0, max_batch=16)
    assert run["result"].solved and run["result"].pruned > 0
    return run


@pytest.fixture(scope="module")
def pendulum(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    run = _plan(tmp_path_factory.mktemp("pendulum"), "pendulum", 2500, 6, max_batch=64)
    assert run["result"].solved
    return run


@pytest.fixture(params=["kink", "pendulum"])
def run(request: pytest.FixtureRequest) -> dict[str, Any]:
    return request.getfixturevalue(request.param)


# ---------------------------------------------------------------------------------- tests


def test_expected_entities(run: dict[str, Any]) -> None:
    ents = _entities(run["path"])
    ws = run["recorder"].ws.root
    assert ws == ("world" if run["problem"].name == "kink" else "workspace")
    need = [f"/{ws}/tree/best", f"/{ws}/tree/best_nodes", "/state_cost/tree/best", "/plots/best_cost",
            "/plots/bound", "/plots/nodes", "/summary", f"/{ws}/start", "/state_cost/start"]
    for e in need:
        assert e in ents, e
    geoms = [e for e in ents if e.startswith("/world/static/") or e.count("/") >= 4 and e.startswith("/world/bodies/")]
    assert len(geoms) >= run["problem"].model.ngeom - 1  # (alpha-0 geoms are not drawn)
    assert any(e.startswith("/plots/ctrl/") for e in ents)
    for root in (ws, "state_cost"):
        assert any(e.startswith(f"/{root}/tree/edges/") for e in ents)
    if run["problem"].name == "kink":  # obstacles are in the scene with their colour and a label
        obs = sorted(e for e in ents if e.startswith("/world/static/obs"))
        assert obs == [f"/world/static/obs{i}{sub}" for i in range(1, 5) for sub in ("", "/label")]


def test_edge_count_matches_events(run: dict[str, Any]) -> None:
    path, ev, rec = run["path"], run["events"], run["recorder"]
    expected = ev.alive()
    added = sum(len(e.uids) for e in ev.events if isinstance(e, ExtensionsAdded))
    assert 0 < len(expected) < added or run["result"].pruned == 0
    for root in (rec.ws.root, "state_cost"):
        rows = _latest_rows(path, f"/{root}/tree/edges/**", "LineStrips3D:strips")
        assert len(rows) == len(rec.flushes) > 1
        logged: list[int] = []
        for row in rows.values():
            strips = row["LineStrips3D:strips"]
            assert len(strips) == len(row["edge_uids"])
            logged.extend(row["edge_uids"])
        assert len(logged) == len(set(logged)) == len(expected)
        assert set(logged) == expected


def _ws_close(a: np.ndarray, b: np.ndarray, wrap_axes: np.ndarray, atol: float = 1e-4) -> bool:
    d = np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64)
    for ax in wrap_axes:
        d[..., ax] = (d[..., ax] + np.pi) % TWO_PI - np.pi
    return bool(np.all(np.abs(d) <= atol))


def test_edges_follow_rollouts(run: dict[str, Any]) -> None:
    """Each logged strip starts at its parent's state and ends at its node's state."""
    path, ev, rec, p = run["path"], run["events"], run["recorder"], run["problem"]
    nodes = ev.nodes()
    wrap = np.flatnonzero(rec.ws.wrap) if rec.ws.kind == "coords" else np.array([], int)
    root_x = p.start_x
    rows = _latest_rows(path, f"/{rec.ws.root}/tree/edges/**", "LineStrips3D:strips")
    checked = 0
    for row in rows.values():
        for strip, uid in zip(row["LineStrips3D:strips"], row["edge_uids"]):
            strip = np.asarray(strip)
            assert strip.shape == (rec.L, 3)
            x, parent = nodes[uid]
            px = root_x if parent == 0 else nodes[parent][0]
            assert _ws_close(strip[-1], rec.ws.points(x[None])[0], wrap)
            assert _ws_close(strip[0], rec.ws.points(px[None])[0], wrap)
            checked += 1
    assert checked == len(ev.alive())


def test_best_path_matches_planner(run: dict[str, Any]) -> None:
    path, ev, rec, p, res = run["path"], run["events"], run["recorder"], run["problem"], run["result"]
    nb = ev.last_best()
    assert nb.cost == pytest.approx(res.cost)
    for vm in (rec.ws, rec.sc):
        wrap = np.flatnonzero(vm.wrap[:2] if vm.kind == "state_cost" else vm.wrap) if vm.kind != "world" \
            else np.array([], int)
        ent = f"/{vm.root}/tree/best_nodes"
        nodes_row = _latest_rows(path, ent, "Points3D:positions")[ent]
        best_row = _latest_rows(path, f"/{vm.root}/tree/best", "LineStrips3D:strips")[f"/{vm.root}/tree/best"]
        logged_nodes = np.asarray(nodes_row["Points3D:positions"])
        strip = np.asarray(best_row["LineStrips3D:strips"][0])
        assert list(best_row["best_uids"]) == [int(u) for u in nb.uids]
        expect = vm.points(nb.x, nb.costs)
        assert logged_nodes.shape == expect.shape
        assert _ws_close(logged_nodes, expect, wrap)
        # the strip runs along the rolled-out edges: L - 1 points per edge, the nodes among them
        k = len(nb.uids) - 1
        assert len(strip) == 1 + k * (rec.L - 1)
        assert np.allclose(strip[:: rec.L - 1], logged_nodes, atol=1e-6)
        # and the nodes are the states of the trajectory the planner returned
        traj_x = p.space.project(res.trajectory.states)
        traj_c = res.trajectory.costs
        assert _ws_close(logged_nodes[1:], vm.points(traj_x, traj_c), wrap)


def test_plots(run: dict[str, Any]) -> None:
    path, ev = run["path"], run["events"]
    bests = [e.cost for e in ev.events if isinstance(e, NewBest)]
    vals = []
    for ch in _chunks(path, "/plots/best_cost", components="Scalars:scalars", is_static=False):
        vals += [v[0] for v in ch.to_record_batch().column("Scalars:scalars").to_pylist()]
    assert vals == pytest.approx(bests + bests[-1:])  # finish() holds the last value to the end
    summary = [c for c in _chunks(path, "/summary")]
    text = summary[0].to_record_batch().column("TextDocument:text").to_pylist()[0][0]
    res = json.loads(text.split("```json", 1)[1].split("```", 1)[0])
    assert res["cost"] == pytest.approx(run["result"].cost)


def _sim_translations(path: Path, entity: str) -> tuple[np.ndarray, np.ndarray]:
    ts, ps = [], []
    for ch in _chunks(path, entity, components="Transform3D:translation", is_static=False):
        b = ch.to_record_batch()
        if "sim_time" not in b.schema.names:
            continue
        ts += [1e-9 * t for t in b.column("sim_time").cast("int64").to_pylist()]
        ps += [v[0] for v in b.column("Transform3D:translation").to_pylist()]
    return np.asarray(ts, dtype=np.float64), np.asarray(ps)


def _check_replay_poses(path: Path, problem: Any, rep: Any) -> None:
    m = problem.model
    d = mujoco.MjData(m)
    moving = [b for b in range(1, m.nbody) if int(m.body_weldid[b]) != 0]
    assert moving
    for b in moving:
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b)
        ts, ps = _sim_translations(path, f"/world/bodies/{rr.escape_entity_path_part(name)}")
        assert len(ts) == len(rep.times)
        for i in np.linspace(0, len(rep.times) - 1, 4).astype(int):
            j = int(np.argmin(np.abs(ts - rep.times[i])))
            assert abs(ts[j] - rep.times[i]) < 1e-6
            d.qpos[:] = rep.qpos[i]
            mujoco.mj_kinematics(m, d)
            assert np.allclose(ps[j], d.xpos[b], atol=1e-5)


def test_finish_logs_replay_of_best(run: dict[str, Any]) -> None:
    rep = aomj.replay(run["problem"], run["result"].trajectory)
    _check_replay_poses(run["path"], run["problem"], rep)


def test_record_replay(tmp_path: Path, pendulum: dict[str, Any]) -> None:
    p = pendulum["problem"]
    rep = aomj.replay(p, pendulum["result"].trajectory)
    path = tmp_path / "replay.rrd"
    with Recording(str(path)) as recording:
        record_replay(p, rep, recording.rec)
    _check_replay_poses(path, p, rep)
    ents = _entities(path)
    assert "/plots/ctrl/torque" in ents or any(e.startswith("/plots/ctrl/") for e in ents)
    assert any(e.startswith("/world/trace/") for e in ents)


def test_recording_is_atomic(tmp_path: Path) -> None:
    path = tmp_path / "sub" / "out.rrd"
    r = Recording(str(path))
    r.rec.log("x", rr.Points3D([[0, 0, 0]]))
    r.rec.flush()
    assert not path.exists()
    temps = list(path.parent.iterdir())
    assert len(temps) == 1 and temps[0].name.endswith(".tmp")
    assert r.close() == path
    assert path.exists() and list(path.parent.iterdir()) == [path]
    assert "/x" in _entities(path)
    # an aborted recording leaves nothing, and does not touch an existing file
    before = path.read_bytes()
    with pytest.raises(RuntimeError):
        with Recording(str(path)) as r2:
            r2.rec.log("y", rr.Points3D([[1, 0, 0]]))
            raise RuntimeError("boom")
    assert list(path.parent.iterdir()) == [path] and path.read_bytes() == before
    with pytest.raises(ValueError):
        Recording(None)


def test_restart_prunes_everything(tmp_path: Path) -> None:
    """M-x restarts the tree (uids start again at 0): the logged tree still matches the events."""
    run = _plan(tmp_path, "kink", 200, 1, settings={"restart": True}, max_batch=16)
    assert run["result"].solved
    rows = _latest_rows(run["path"], "/world/tree/edges/**", "LineStrips3D:strips")
    logged = [u for row in rows.values() for u in row["edge_uids"]]
    assert sorted(logged) == sorted(run["events"].alive())


def test_cli_plan_and_replay(tmp_path: Path) -> None:
    rrd, traj, rrd2 = tmp_path / "plan.rrd", tmp_path / "t.json", tmp_path / "replay.rrd"
    rc = main(["plan", "kink", "--iterations", "200", "--quiet", "--rrd", str(rrd), "--out", str(traj)])
    assert rc == 0 and rrd.exists()
    ents = _entities(rrd)
    assert "/world/tree/best" in ents and any(e.startswith("/state_cost/tree/edges/") for e in ents)
    assert main(["replay", str(traj), "--rrd", str(rrd2)]) == 0
    ents2 = _entities(rrd2)
    assert "/world/bodies/robot" in ents2 and "/world/trace/robot" in ents2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan.rrd", "replay.rrd", "t.json"]


def test_blueprint_has_a_search_and_a_replay_tab(kink: dict[str, Any]) -> None:
    """The default layout: the search tab first (its time panel on plan_time, so the cost plots'
    axis is seconds), then a replay tab whose 3-D view shows the scene without the tree."""
    from aomj.viz.recorder import PLAN_TIME, REPLAY_TAB, SEARCH_TAB

    bp = kink["recorder"].blueprint()
    tabs = bp.root_container
    assert [c.name for c in tabs.contents] == [SEARCH_TAB, REPLAY_TAB]
    assert "plan_time" in SEARCH_TAB and "sim_time" in REPLAY_TAB
    assert bp.time_panel.timeline == PLAN_TIME == "plan_time"
    replay_view = tabs.contents[1].contents[0]
    assert replay_view.origin == "/world" and "- /world/tree/**" in list(replay_view.contents)
    assert {v.origin for v in tabs.contents[1].contents} == {"/world", "/plots/ctrl"}


def test_time_panel_follows_the_installed_rerun(monkeypatch):
    """The blueprint's time panel sets the play state where rerun takes it (0.41) and is still
    built where it does not (0.46 moved it out of the blueprint), on the requested timeline."""
    import rerun.blueprint as rrb

    from aomj.viz import recorder

    calls: list[dict[str, Any]] = []

    class Old:  # rerun 0.41's signature
        def __init__(self, *, timeline: str | None = None, play_state: str | None = None) -> None:
            calls.append({"timeline": timeline, "play_state": play_state})

    class New:  # rerun 0.46's signature
        def __init__(self, *, timeline: str | None = None) -> None:
            calls.append({"timeline": timeline})

    monkeypatch.setattr(rrb, "TimePanel", Old)
    assert isinstance(recorder.time_panel("iteration", "following"), Old)
    monkeypatch.setattr(rrb, "TimePanel", New)
    assert isinstance(recorder.time_panel("sim_time", "playing"), New)
    assert calls == [{"timeline": "iteration", "play_state": "following"}, {"timeline": "sim_time"}]


# ---------------------------------------------------------------------------------- full disks


def _log_a_lot(rec: rr.RecordingStream, n: int = 60) -> None:
    rng = np.random.default_rng(0)
    for i in range(n):
        rec.set_time("i", sequence=i)
        rec.log("p", rr.Points3D(rng.random((500, 3))))


def _fail_writes_after(monkeypatch: pytest.MonkeyPatch, limit: int) -> None:
    """Writes to recordings fail with ENOSPC once ``limit`` bytes are in (what rerun's own file
    sink would meet on a full disk; it then hangs in its flush)."""
    import errno

    from aomj.viz import recording as recording_module

    real_open = open

    class Filling:
        def __init__(self, f: Any):
            self.f, self.n = f, 0

        def write(self, b: bytes) -> int:
            if self.n + len(b) > limit:
                raise OSError(errno.ENOSPC, "No space left on device")
            self.n += len(b)
            return self.f.write(b)

        def __getattr__(self, name: str) -> Any:
            return getattr(self.f, name)

    def opener(file: Any, mode: str = "r", *a: Any, **kw: Any) -> Any:
        f = real_open(file, mode, *a, **kw)
        return Filling(f) if "w" in mode and not isinstance(file, int) else f

    monkeypatch.setattr(recording_module, "open", opener, raising=False)


def test_a_full_disk_is_an_output_error_and_keeps_the_previous_file(tmp_path: Path, monkeypatch) -> None:
    path = tmp_path / "r.rrd"
    path.write_bytes(b"previous")
    _fail_writes_after(monkeypatch, 20_000)
    r = Recording(str(path))
    _log_a_lot(r.rec)
    r.rec.flush()
    with pytest.raises(aomj.OutputError, match="No space left on device"):
        r.check()
    with pytest.raises(aomj.OutputError) as ei:
        r.close()
    assert str(path) in str(ei.value) and "\n" not in str(ei.value)
    assert path.read_bytes() == b"previous" and sorted(p.name for p in tmp_path.iterdir()) == ["r.rrd"]


def test_a_recording_on_a_real_full_filesystem(tmp_path: Path) -> None:
    from fullfs import small_tmpfs

    with small_tmpfs(tmp_path) as fs:
        path = fs / "r.rrd"
        path.write_bytes(b"previous")
        r = Recording(str(path))
        _log_a_lot(r.rec)
        r.rec.flush()
        assert r.error is not None and "No space left on device" in str(r.error)
        with pytest.raises(aomj.OutputError, match="No space left on device"):
            r.close()
        assert path.read_bytes() == b"previous" and sorted(p.name for p in fs.iterdir()) == ["r.rrd"]


def test_the_recorder_on_a_full_disk_stops_planning_with_the_result(tmp_path: Path, monkeypatch) -> None:
    """A PlanRecorder given its Recording raises the write's OutputError from its next flush:
    planning stops (ListenerError) with everything planned until then."""
    _fail_writes_after(monkeypatch, 50_000)
    problem = aomj.load_problem("kink")
    recording = Recording(str(tmp_path / "r.rrd"))
    recorder = PlanRecorder(problem, recording)
    with pytest.raises(aomj.ListenerError) as ei:
        aomj.plan(problem, iterations=3000, seed=0, nthread=1, recorder=recorder)
    assert isinstance(ei.value.__cause__, aomj.OutputError)
    res = ei.value.result
    assert res.stop_reason == "listener failed" and 0 < res.iterations < 3000
    assert recorder.failed is ei.value.__cause__
    recording.abort()
    assert list(tmp_path.iterdir()) == []


def test_a_relayed_recording_reads_back_whole(tmp_path: Path) -> None:
    """Through the relay the file is rerun's own stream, footer included (rrd verify passes)."""
    path = tmp_path / "r.rrd"
    with Recording(str(path)) as r:
        _log_a_lot(r.rec, 30)
    assert _entities(path) >= {"/p"}
    rows = sum(c.to_record_batch().num_rows for c in _chunks(path, "/p", is_static=False))
    assert rows == 30
    import shutil
    import subprocess

    exe = shutil.which("rerun")
    if exe:
        v = subprocess.run([exe, "rrd", "verify", str(path)], capture_output=True, text=True, timeout=60,
                           env={**__import__("os").environ, "RERUN_ANALYTICS": "0"})
        assert v.returncode == 0, v.stderr


POINT_XML = """<mujoco>
  <worldbody>
    <body name="ball">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <geom type="sphere" size="0.03" mass="1"/>
    </body>
    <body name="target" pos="0.5 0.3 0.02"><geom type="sphere" size="0.02" contype="0" conaffinity="0"/></body>
  </worldbody>
  <actuator>
    <motor joint="x" ctrlrange="-1 1"/>
    <motor joint="y" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
"""

POINT_TOML = """name = "point"
model = "point.xml"
[state.bounds]
x = [-1.0, 1.0]
y = [-1.0, 1.0]
"x.vel" = [-2.0, 2.0]
"y.vel" = [-2.0, 2.0]
[goal]
type = "position"
entity = "body:ball"
target = "body:target"
radius = 0.1
axes = ["x", "y"]
[controls]
duration = [0.05, 0.3]
[cost]
type = "time"
[view]
workspace = ["x", "y"]
"""


def test_an_entity_goal_is_drawn_around_its_target(tmp_path: Path) -> None:
    """A goal on another entity is an ellipsoid around that entity at the start, of the goal's
    radius on the axes that count and as long as the model on the others."""
    (tmp_path / "point.xml").write_text(POINT_XML)
    (tmp_path / "point.toml").write_text(POINT_TOML)
    problem = aomj.load_problem(tmp_path / "point.toml")
    path = tmp_path / "point.rrd"
    recording = Recording(str(path))
    recorder = PlanRecorder(problem, recording.rec)
    assert recorder.ws.kind == "world"
    recorder.finish(aomj.plan(problem, iterations=5, seed=0, nthread=1, recorder=recorder))
    recording.close()
    [chunk] = [c for c in _chunks(path, "/world/goal", is_static=True)]
    b = chunk.to_record_batch()
    centers = b.column("Ellipsoids3D:centers").to_pylist()[0]
    half = b.column("Ellipsoids3D:half_sizes").to_pylist()[0]
    np.testing.assert_allclose(centers[0], [0.5, 0.3, 0.02], atol=1e-6)
    np.testing.assert_allclose(half[0][:2], [0.1, 0.1], atol=1e-6)
    assert half[0][2] >= problem.model.stat.extent - 1e-6
