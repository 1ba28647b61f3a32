"""Log a MuJoCo model's geometry to a rerun recording.

Entity layout (``root`` defaults to ``"world"``)::

    root                              ViewCoordinates RIGHT_HAND_Z_UP
    root/static/<geom>                geoms welded to the world, posed in the world frame
    root/bodies/<body>                one entity per moving body; its Transform3D is the
                                      body's world pose, set over time by ``log_replay``
    root/bodies/<body>/<geom>         that body's geoms, posed relative to the body
    .../<geom>/label                  an obstacle's name: one Points3D label, light text on
                                      the viewer's dark label box, at the top of the geom

``<body>`` / ``<geom>`` are the MuJoCo names (escaped for rerun) or ``body_<id>`` /
``geom_<id>`` when unnamed. Each geom entity carries a static ``Transform3D`` for its pose
and one shape archetype (Boxes3D, Ellipsoids3D, Capsules3D, Cylinders3D or Mesh3D) in the
geom frame.

A moving body's entity gets no Transform3D here on purpose: in rerun, a static component
shadows every temporal value of that component on the same entity, so a static body pose
would freeze the replay.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable

import mujoco
import numpy as np
import rerun as rr

__all__ = ["LABEL_RGBA", "OBSTACLE_RGBA", "body_path", "body_poses", "log_scene"]

#: Colour (RGBA, 0-255) given to obstacle geoms.
OBSTACLE_RGBA: tuple[int, int, int, int] = (255, 64, 0, 255)
#: Colour of the obstacles' labels (rerun draws a label's text in its entity's colour, on a dark
#: box: the obstacle's own colour on top of the obstacle was hard to read).
LABEL_RGBA: tuple[int, int, int, int] = (235, 235, 235, 255)

_DEFAULT_GEOM_RGBA = np.array([0.5, 0.5, 0.5, 1.0], dtype=np.float32)
_SOLID = rr.components.FillMode.Solid


def _name(model: mujoco.MjModel, obj: mujoco.mjtObj, idx: int, prefix: str) -> str:
    name = mujoco.mj_id2name(model, obj, idx)
    return rr.escape_entity_path_part(name) if name else f"{prefix}_{idx}"


def body_path(model: mujoco.MjModel, body_id: int, root: str = "world") -> str:
    """Entity path of a moving body: ``root/bodies/<body name or body_<id>>``."""
    return f"{root}/bodies/{_name(model, mujoco.mjtObj.mjOBJ_BODY, body_id, 'body')}"


def _geom_name(model: mujoco.MjModel, geom_id: int) -> str:
    return _name(model, mujoco.mjtObj.mjOBJ_GEOM, geom_id, "geom")


def _is_static_body(model: mujoco.MjModel, body_id: int) -> bool:
    """True if the body is rigidly attached to the world (mocap bodies are not)."""
    return int(model.body_weldid[body_id]) == 0


def _geom_rgba(model: mujoco.MjModel, geom_id: int) -> np.ndarray:
    """RGBA in [0, 1] the way MuJoCo's renderer picks it.

    A material's colour is used when the geom has a material and its own rgba is left at
    MuJoCo's default (0.5, 0.5, 0.5, 1); an explicit geom rgba wins, as in MuJoCo.
    """
    rgba = np.asarray(model.geom_rgba[geom_id], dtype=np.float32)
    matid = int(model.geom_matid[geom_id])
    if matid >= 0 and np.allclose(rgba, _DEFAULT_GEOM_RGBA):
        rgba = np.asarray(model.mat_rgba[matid], dtype=np.float32)
    return rgba


def _to_u8(rgba: np.ndarray | Iterable[float]) -> list[int]:
    return [int(round(255 * float(np.clip(c, 0.0, 1.0)))) for c in rgba]


def _vertex_normals(verts: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted per-vertex normals (unit length; zero-area fallbacks point +z)."""
    fn = np.cross(verts[faces[:, 1]] - verts[faces[:, 0]], verts[faces[:, 2]] - verts[faces[:, 0]])
    vn = np.zeros_like(verts)
    for k in range(3):
        np.add.at(vn, faces[:, k], fn)
    norm = np.linalg.norm(vn, axis=1, keepdims=True)
    out = np.where(norm > 1e-12, vn / np.maximum(norm, 1e-12), np.array([0.0, 0.0, 1.0]))
    return out.astype(np.float32)


def _plane_half_extent(model: mujoco.MjModel, size: float) -> float:
    """Half extent of a plane along one axis; MuJoCo's size 0 means infinite."""
    if size > 0:
        return float(size)
    return float(max(5.0, 2.0 * model.stat.extent))


def _geom_archetype(
    model: mujoco.MjModel, geom_id: int, color: list[int], label: str | None
) -> rr.AsComponents | None:
    """Shape archetype for one geom, expressed in the geom's own frame."""
    gtype = int(model.geom_type[geom_id])
    size = np.asarray(model.geom_size[geom_id], dtype=np.float64)
    labels = [label] if label else None
    G = mujoco.mjtGeom
    if gtype == G.mjGEOM_BOX:
        return rr.Boxes3D(half_sizes=[size], colors=[color], labels=labels, fill_mode=_SOLID)
    if gtype == G.mjGEOM_SPHERE:
        return rr.Ellipsoids3D(
            half_sizes=[[size[0]] * 3], colors=[color], labels=labels, fill_mode=_SOLID
        )
    if gtype == G.mjGEOM_ELLIPSOID:
        return rr.Ellipsoids3D(half_sizes=[size], colors=[color], labels=labels, fill_mode=_SOLID)
    if gtype == G.mjGEOM_CAPSULE:
        # rerun capsules run from z = 0 to z = length; MuJoCo's are centred.
        r, h = size[0], size[1]
        return rr.Capsules3D(
            lengths=[2 * h],
            radii=[r],
            translations=[[0.0, 0.0, -h]],
            colors=[color],
            labels=labels,
            fill_mode=_SOLID,
        )
    if gtype == G.mjGEOM_CYLINDER:
        r, h = size[0], size[1]
        return rr.Cylinders3D(
            lengths=[2 * h], radii=[r], colors=[color], labels=labels, fill_mode=_SOLID
        )
    if gtype == G.mjGEOM_PLANE:
        hx = _plane_half_extent(model, size[0])
        hy = _plane_half_extent(model, size[1])
        verts = np.array([[-hx, -hy, 0], [hx, -hy, 0], [hx, hy, 0], [-hx, hy, 0]], np.float32)
        return rr.Mesh3D(
            vertex_positions=verts,
            triangle_indices=np.array([[0, 1, 2], [0, 2, 3]], np.uint32),
            vertex_normals=np.tile(np.array([0, 0, 1], np.float32), (4, 1)),
            albedo_factor=color,
        )
    if gtype == G.mjGEOM_MESH:
        mid = int(model.geom_dataid[geom_id])
        va, vn = int(model.mesh_vertadr[mid]), int(model.mesh_vertnum[mid])
        fa, fnum = int(model.mesh_faceadr[mid]), int(model.mesh_facenum[mid])
        verts = np.asarray(model.mesh_vert[va : va + vn], dtype=np.float32)
        faces = np.asarray(model.mesh_face[fa : fa + fnum], dtype=np.uint32)
        return rr.Mesh3D(
            vertex_positions=verts,
            triangle_indices=faces,
            vertex_normals=_vertex_normals(verts.astype(np.float64), faces.astype(np.int64)),
            albedo_factor=color,
        )
    warnings.warn(
        f"aomj.viz: geom {geom_id} has unsupported type {mujoco.mjtGeom(gtype).name}; skipped",
        stacklevel=3,
    )
    return None


def _label_offset(model: mujoco.MjModel, geom_id: int) -> list[float]:
    """Where a geom's label goes in the geom's frame: the middle of its top (+z) face for
    boxes, spheres, capsules and cylinders, the frame's origin otherwise."""
    gtype = int(model.geom_type[geom_id])
    size = np.asarray(model.geom_size[geom_id], dtype=np.float64)
    G = mujoco.mjtGeom
    top = {G.mjGEOM_BOX: size[2], G.mjGEOM_SPHERE: size[0], G.mjGEOM_ELLIPSOID: size[2],
           G.mjGEOM_CAPSULE: size[1] + size[0], G.mjGEOM_CYLINDER: size[1]}.get(gtype, 0.0)
    return [0.0, 0.0, float(top)]


def _quat_xyzw(wxyz: np.ndarray) -> list[float]:
    return [float(wxyz[1]), float(wxyz[2]), float(wxyz[3]), float(wxyz[0])]


def log_scene(
    rec: rr.RecordingStream,
    model: mujoco.MjModel,
    root: str = "world",
    obstacle_geoms: set[int] | frozenset[int] = frozenset(),
    static: bool = True,
) -> None:
    """Log every geom of ``model`` under ``root`` (layout in the module docstring).

    Geoms welded to the world are placed at their world pose for ``model.qpos0``; the
    geoms of moving bodies are placed relative to ``root/bodies/<body>``, whose pose
    ``aomj.viz.log_replay`` animates. Geoms in ``obstacle_geoms`` (geom ids) are drawn
    in :data:`OBSTACLE_RGBA` and labelled with their name (a ``label`` child entity, text in
    :data:`LABEL_RGBA`); all others use their MuJoCo colour. Geoms with alpha 0 that are not
    obstacles are skipped, as MuJoCo does not draw them.

    With ``static=True`` (default) everything is logged as static data; otherwise it is
    logged at the recording's current time.
    """
    obstacles = {int(g) for g in obstacle_geoms}
    bad = [g for g in obstacles if not 0 <= g < model.ngeom]
    if bad:
        raise ValueError(f"obstacle geom ids out of range [0, {model.ngeom}): {sorted(bad)}")

    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)

    rec.log(root, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    for g in range(model.ngeom):
        is_obstacle = g in obstacles
        name = _geom_name(model, g)
        if is_obstacle:
            color = list(OBSTACLE_RGBA)
        else:
            rgba = _geom_rgba(model, g)
            if rgba[3] <= 0.0:
                continue
            color = _to_u8(rgba)
        shape = _geom_archetype(model, g, color, None)
        if shape is None:
            continue
        b = int(model.geom_bodyid[g])
        if _is_static_body(model, b):
            path = f"{root}/static/{name}"
            pose = rr.Transform3D(
                translation=data.geom_xpos[g].copy(), mat3x3=data.geom_xmat[g].reshape(3, 3)
            )
        else:
            path = f"{body_path(model, b, root)}/{name}"
            pose = rr.Transform3D(
                translation=model.geom_pos[g].copy(), quaternion=rr.Quaternion(xyzw=_quat_xyzw(model.geom_quat[g]))
            )
        rec.log(path, pose, shape, static=static)
        if is_obstacle:
            rec.log(f"{path}/label", rr.Points3D([_label_offset(model, g)], radii=[-0.5], colors=[LABEL_RGBA],
                                                labels=[mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or name],
                                                show_labels=True), static=static)


def body_poses(model: mujoco.MjModel, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World poses of all bodies along a trajectory.

    ``qpos`` is (T, nq) (or a single (nq,) configuration, treated as T = 1). Returns
    ``positions`` (T, nbody, 3) and rotation matrices ``mat3x3`` (T, nbody, 3, 3), from
    ``mj_kinematics`` on a private MjData (mocap bodies stay at their default pose).
    """
    pos, mat, _ = _kinematics(model, qpos, [])
    return pos, mat


def _kinematics(
    model: mujoco.MjModel, qpos: np.ndarray, site_ids: list[int]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Body positions (T, nbody, 3), body rotations (T, nbody, 3, 3), site positions (T, S, 3)."""
    q = np.asarray(qpos, dtype=np.float64)
    if q.ndim == 1:
        q = q[None, :]
    if q.ndim != 2 or q.shape[1] != model.nq:
        raise ValueError(f"qpos must have shape (T, {model.nq}), got {np.shape(qpos)}")
    T = q.shape[0]
    data = mujoco.MjData(model)
    pos = np.empty((T, model.nbody, 3))
    mat = np.empty((T, model.nbody, 9))
    sites = np.empty((T, len(site_ids), 3))
    for t in range(T):
        data.qpos[:] = q[t]
        mujoco.mj_kinematics(model, data)
        pos[t] = data.xpos
        mat[t] = data.xmat
        if site_ids:
            sites[t] = data.site_xpos[site_ids]
    return pos, mat.reshape(T, model.nbody, 3, 3), sites
