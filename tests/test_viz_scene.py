"""Tests for aomj.viz: log a model and a replay headless, read the .rrd back, check it."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest
import rerun as rr
from rerun.chunk import RrdReader

from aomj.viz import LABEL_RGBA, OBSTACLE_RGBA, body_poses, log_replay, log_scene

ALL_GEOMS_XML = """
<mujoco>
  <asset>
    <mesh name="tet" vertex="0 0 0  0.2 0 0  0 0.2 0  0 0 0.2"/>
    <material name="green" rgba="0 1 0 1"/>
  </asset>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 0.1" rgba="0.2 0.3 0.4 1"/>
    <geom name="pad" type="plane" size="1 2 0.1" pos="0 0 0.01"/>
    <geom name="wall" type="box" size="0.1 0.5 0.3" pos="1 0 0.3" rgba="0.9 0.9 0.9 1"/>
    <geom name="ball" type="sphere" size="0.1" pos="0 1 0.5" material="green"/>
    <geom name="egg" type="ellipsoid" size="0.1 0.2 0.3" pos="0 -1 0.5"/>
    <geom name="pill" type="capsule" size="0.05 0.2" pos="-1 0 0.5" euler="90 0 0"/>
    <geom name="can" type="cylinder" size="0.05 0.2" pos="-1 1 0.5"/>
    <geom name="rock" type="mesh" mesh="tet" pos="2 2 0"/>
    <body name="fixed" pos="0 0 2">
      <geom name="lamp" type="sphere" size="0.05"/>
    </body>
    <body name="arm" pos="0 0 1">
      <joint name="hinge" type="hinge" axis="0 1 0"/>
      <geom name="rod" type="capsule" fromto="0 0 0 0 0 -0.5" size="0.02"/>
      <body name="tip" pos="0 0 -0.5">
        <joint name="hinge2" type="hinge" axis="1 0 0"/>
        <geom name="bob" type="mesh" mesh="tet"/>
        <site name="tipsite" pos="0 0 -0.1"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="m1" joint="hinge"/>
    <motor joint="hinge2"/>
  </actuator>
</mujoco>
"""

STATIC_GEOMS = ["floor", "pad", "wall", "ball", "egg", "pill", "can", "rock", "lamp"]


def _geom_id(model: mujoco.MjModel, name: str) -> int:
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)


def _rgba_u32(rgba: tuple[int, int, int, int]) -> int:
    r, g, b, a = rgba
    return (r << 24) | (g << 16) | (b << 8) | a


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(ALL_GEOMS_XML)


@pytest.fixture(scope="module")
def trajectory(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    times = np.linspace(0.0, 2.0, 41)
    qpos = np.stack([np.sin(2 * times), 0.5 * np.cos(3 * times)], axis=1)
    ctrl = np.stack([np.cos(times), -times], axis=1)
    return times, qpos, ctrl


@pytest.fixture(scope="module")
def rrd(tmp_path_factory: pytest.TempPathFactory, model, trajectory) -> Path:
    path = tmp_path_factory.mktemp("viz") / "x.rrd"
    rec = rr.RecordingStream("aomj-test")
    rec.save(path)
    obstacles = {_geom_id(model, "wall"), _geom_id(model, "rock"), _geom_id(model, "bob")}
    log_scene(rec, model, obstacle_geoms=obstacles)
    times, qpos, ctrl = trajectory
    log_replay(rec, model, times, qpos, ctrl, trace_site="tipsite")
    rec.disconnect()  # flushes and writes the footer
    return path


def _chunks(path: Path, **filt) -> list:
    return RrdReader(path).stream().filter(**filt).to_chunks()


def _column(path: Path, entity: str, component: str) -> list:
    """All values of one component on one entity, concatenated over chunks."""
    out: list = []
    for c in _chunks(path, content=entity, components=component):
        out.extend(c.to_record_batch().column(component).to_pylist())
    return out


def test_entity_paths(rrd: Path) -> None:
    entities = {c.entity_path for c in RrdReader(rrd).stream().to_chunks()}
    expected = {
        "/world",
        *(f"/world/static/{g}" for g in STATIC_GEOMS),
        "/world/bodies/arm/rod",
        "/world/bodies/tip/bob",
        "/world/bodies/arm",
        "/world/bodies/tip",
        "/world/trace/tipsite",
        "/plots/ctrl/m1",
        "/plots/ctrl/actuator_1",
    }
    assert expected <= entities, expected - entities


def test_shape_archetypes(rrd: Path) -> None:
    comps: dict[str, set[str]] = {}
    for c in RrdReader(rrd).stream().to_chunks():
        comps.setdefault(c.entity_path, set()).update(c.to_record_batch().schema.names)
    assert "Mesh3D:vertex_positions" in comps["/world/static/floor"]
    assert "Boxes3D:half_sizes" in comps["/world/static/wall"]
    assert "Ellipsoids3D:half_sizes" in comps["/world/static/ball"]
    assert "Ellipsoids3D:half_sizes" in comps["/world/static/egg"]
    assert "Capsules3D:lengths" in comps["/world/static/pill"]
    assert "Cylinders3D:lengths" in comps["/world/static/can"]
    assert "Mesh3D:triangle_indices" in comps["/world/static/rock"]
    assert "Capsules3D:radii" in comps["/world/bodies/arm/rod"]
    # Moving bodies carry no static pose that would shadow the replay.
    for c in _chunks(rrd, content="/world/bodies/arm", is_static=True):
        assert c.entity_path != "/world/bodies/arm"


def test_colours(rrd: Path, model: mujoco.MjModel) -> None:
    obstacle = _rgba_u32(OBSTACLE_RGBA)
    assert _column(rrd, "/world/static/wall", "Boxes3D:colors") == [[obstacle]]
    assert _column(rrd, "/world/static/rock", "Mesh3D:albedo_factor") == [[obstacle]]
    assert _column(rrd, "/world/bodies/tip/bob", "Mesh3D:albedo_factor") == [[obstacle]]
    # every obstacle, meshes too, is named by a label entity in a light colour (rerun draws a
    # label's text in its entity's colour: orange on the orange obstacle was hard to read)
    light = _rgba_u32(LABEL_RGBA)
    for path, name in (("/world/static/wall", "wall"), ("/world/static/rock", "rock"),
                       ("/world/bodies/tip/bob", "bob")):
        assert _column(rrd, f"{path}/label", "Points3D:labels") == [[name]]
        assert _column(rrd, f"{path}/label", "Points3D:colors") == [[light]]
    assert _column(rrd, "/world/static/wall", "Boxes3D:labels") == []
    # the wall's label sits on its top face (half height 0.3), in the wall's frame
    assert np.allclose(_column(rrd, "/world/static/wall/label", "Points3D:positions"), [[[0, 0, 0.3]]])
    assert _column(rrd, "/world/static/ball/label", "Points3D:labels") == []
    # Non-obstacles keep MuJoCo's colour; the material colour applies when rgba is default.
    green, grey = _rgba_u32((0, 255, 0, 255)), _rgba_u32((128, 128, 128, 255))
    assert _column(rrd, "/world/static/ball", "Ellipsoids3D:colors") == [[green]]
    assert _column(rrd, "/world/static/can", "Cylinders3D:colors") == [[grey]]
    assert _column(rrd, "/world/static/ball", "Ellipsoids3D:labels") == []


def test_static_geometry(rrd: Path, model: mujoco.MjModel) -> None:
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    # Welded body geom sits at its world pose.
    (t,) = _column(rrd, "/world/static/lamp", "Transform3D:translation")
    np.testing.assert_allclose(t[0], data.geom_xpos[_geom_id(model, "lamp")], atol=1e-6)
    # Capsule: centred in MuJoCo, z = 0..length in rerun.
    assert _column(rrd, "/world/static/pill", "Capsules3D:lengths") == [[pytest.approx(0.4)]]
    (shift,) = _column(rrd, "/world/static/pill", "Capsules3D:translations")
    np.testing.assert_allclose(shift[0], [0, 0, -0.2], atol=1e-6)
    # Rotated capsule: rerun stores mat3x3 column-major.
    (m,) = _column(rrd, "/world/static/pill", "Transform3D:mat3x3")
    np.testing.assert_allclose(
        np.array(m[0]).reshape(3, 3).T,
        data.geom_xmat[_geom_id(model, "pill")].reshape(3, 3),
        atol=1e-6,
    )
    # Infinite plane got a finite quad, a sized one its size.
    floor = np.array(_column(rrd, "/world/static/floor", "Mesh3D:vertex_positions")[0])
    assert floor.shape == (4, 3) and floor[:, 0].max() >= 5.0
    pad = np.array(_column(rrd, "/world/static/pad", "Mesh3D:vertex_positions")[0])
    np.testing.assert_allclose(pad[:, :2].max(axis=0), [1.0, 2.0])
    # Mesh: the model's vertices and faces.
    mid = model.geom_dataid[_geom_id(model, "rock")]
    verts = np.array(_column(rrd, "/world/static/rock", "Mesh3D:vertex_positions")[0])
    va = model.mesh_vertadr[mid]
    np.testing.assert_allclose(verts, model.mesh_vert[va : va + model.mesh_vertnum[mid]], atol=1e-6)
    (faces,) = _column(rrd, "/world/static/rock", "Mesh3D:triangle_indices")
    assert len(faces) == model.mesh_facenum[mid]
    # Moving-body geom is posed relative to its body (wxyz -> xyzw).
    rod = _geom_id(model, "rod")
    (tr,) = _column(rrd, "/world/bodies/arm/rod", "Transform3D:translation")
    np.testing.assert_allclose(tr[0], model.geom_pos[rod], atol=1e-6)
    (qt,) = _column(rrd, "/world/bodies/arm/rod", "Transform3D:quaternion")
    w, x, y, z = model.geom_quat[rod]
    np.testing.assert_allclose(qt[0], [x, y, z, w], atol=1e-6)


def _temporal(rrd: Path, entity: str, component: str) -> tuple[np.ndarray, list]:
    (chunk,) = _chunks(rrd, content=entity, components=component, is_static=False)
    rb = chunk.to_record_batch()
    secs = np.array([td.total_seconds() for td in rb.column("sim_time").to_pylist()])
    return secs, rb.column(component).to_pylist()


def test_replay_matches_mujoco(rrd: Path, model: mujoco.MjModel, trajectory) -> None:
    times, qpos, _ = trajectory
    data = mujoco.MjData(model)
    tip = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "tip")
    secs, trans = _temporal(rrd, "/world/bodies/tip", "Transform3D:translation")
    _, mats = _temporal(rrd, "/world/bodies/tip", "Transform3D:mat3x3")
    np.testing.assert_allclose(secs, times, atol=1e-9)
    for k in [0, 7, 20, 40]:
        data.qpos[:] = qpos[k]
        mujoco.mj_kinematics(model, data)
        np.testing.assert_allclose(trans[k][0], data.xpos[tip], atol=1e-6)
        rot = np.array(mats[k][0]).reshape(3, 3).T  # stored column-major
        np.testing.assert_allclose(rot, data.xmat[tip].reshape(3, 3), atol=1e-6)
    # Static geometry is never replayed.
    assert not _chunks(rrd, content="/world/static/**", is_static=False)


def test_trace_and_ctrl(rrd: Path, model: mujoco.MjModel, trajectory) -> None:
    times, qpos, ctrl = trajectory
    data = mujoco.MjData(model)
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tipsite")
    (strips,) = _column(rrd, "/world/trace/tipsite", "LineStrips3D:strips")
    strip = np.array(strips[0])
    assert strip.shape == (len(times), 3)
    data.qpos[:] = qpos[13]
    mujoco.mj_kinematics(model, data)
    np.testing.assert_allclose(strip[13], data.site_xpos[site], atol=1e-6)
    secs, vals = _temporal(rrd, "/plots/ctrl/actuator_1", "Scalars:scalars")
    np.testing.assert_allclose(secs, times, atol=1e-9)
    np.testing.assert_allclose([v[0] for v in vals], ctrl[:, 1])
    assert _column(rrd, "/plots/ctrl/m1", "SeriesLines:names") == [["m1"]]


def test_body_poses(model: mujoco.MjModel, trajectory) -> None:
    _, qpos, _ = trajectory
    pos, mat = body_poses(model, qpos)
    assert pos.shape == (len(qpos), model.nbody, 3) and mat.shape == (len(qpos), model.nbody, 3, 3)
    data = mujoco.MjData(model)
    data.qpos[:] = qpos[5]
    mujoco.mj_kinematics(model, data)
    np.testing.assert_allclose(pos[5], data.xpos)
    np.testing.assert_allclose(mat[5], data.xmat.reshape(-1, 3, 3))


def test_default_trace_and_errors(tmp_path: Path, model: mujoco.MjModel, trajectory) -> None:
    times, qpos, _ = trajectory
    rec = rr.RecordingStream("aomj-test")
    rec.save(tmp_path / "y.rrd")
    log_replay(rec, model, times, qpos, root="r")
    with pytest.raises(ValueError):
        log_replay(rec, model, times, qpos[:, :1])
    with pytest.raises(ValueError):
        log_replay(rec, model, times, qpos, trace_site="nope")
    with pytest.raises(ValueError):
        log_scene(rec, model, obstacle_geoms={model.ngeom})
    rec.disconnect()
    entities = {c.entity_path for c in RrdReader(tmp_path / "y.rrd").stream().to_chunks()}
    assert "/r/trace/arm" in entities and "/r/bodies/arm" in entities
    assert not any(e.startswith("/plots") for e in entities)
