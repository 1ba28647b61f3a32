"""Animate a MuJoCo trajectory in a rerun recording.

``log_replay`` takes plain arrays (times, qpos, optional ctrl), so it works for any
trajectory source. It sends, on the ``sim_time`` duration timeline (seconds):

* ``root/bodies/<body>``: Transform3D (translation + mat3x3) of every moving body, one
  ``send_columns`` call per body; pairs with the geoms logged by ``log_scene``;
* ``root/trace/<site or body>``: the traced point's path as one static LineStrips3D;
* ``plots/ctrl/<actuator>``: one Scalars series per actuator (``send_columns``).
"""

from __future__ import annotations

import mujoco
import numpy as np
import rerun as rr

from .scene import _is_static_body, _kinematics, _name, body_path

__all__ = ["TIMELINE", "TRACE_RGBA", "log_replay"]

#: Name of the duration timeline the replay is logged on.
TIMELINE = "sim_time"
#: Colour (RGBA, 0-255) of the traced path.
TRACE_RGBA: tuple[int, int, int, int] = (0, 160, 255, 255)


def _trace_target(
    model: mujoco.MjModel, trace_site: str | None, trace_body: str | None
) -> tuple[str, int | None, int | None]:
    """(entity name, site id, body id) of the traced point; exactly one id is set."""
    if trace_site is not None and trace_body is not None:
        raise ValueError("give at most one of trace_site and trace_body")
    if trace_site is not None:
        sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, trace_site)
        if sid < 0:
            raise ValueError(f"no site named {trace_site!r}")
        return _name(model, mujoco.mjtObj.mjOBJ_SITE, sid, "site"), sid, None
    if trace_body is not None:
        bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, trace_body)
        if bid < 0:
            raise ValueError(f"no body named {trace_body!r}")
    else:
        moving = [b for b in range(1, model.nbody) if not _is_static_body(model, b)]
        if not moving:
            raise ValueError("model has no moving body to trace")
        bid = moving[0]
    return _name(model, mujoco.mjtObj.mjOBJ_BODY, bid, "body"), None, bid


def log_replay(
    rec: rr.RecordingStream,
    model: mujoco.MjModel,
    times: np.ndarray,
    qpos: np.ndarray,
    ctrl: np.ndarray | None = None,
    root: str = "world",
    trace_site: str | None = None,
    trace_body: str | None = None,
) -> None:
    """Log a trajectory: body poses, a traced path and control plots (module docstring).

    ``times`` (T,) in seconds, ``qpos`` (T, nq), ``ctrl`` (T, nu) or None. The traced
    point is ``trace_site``, else ``trace_body``, else the first moving body. Call
    ``log_scene`` with the same ``root`` to get the geometry the poses move.
    """
    t = np.asarray(times, dtype=np.float64)
    if t.ndim != 1:
        raise ValueError(f"times must have shape (T,), got {t.shape}")
    T = t.shape[0]
    q = np.asarray(qpos, dtype=np.float64)
    if q.shape != (T, model.nq):
        raise ValueError(f"qpos must have shape ({T}, {model.nq}), got {q.shape}")
    u = None
    if ctrl is not None:
        u = np.asarray(ctrl, dtype=np.float64)
        if u.shape != (T, model.nu):
            raise ValueError(f"ctrl must have shape ({T}, {model.nu}), got {u.shape}")

    trace_name, site_id, trace_bid = _trace_target(model, trace_site, trace_body)
    pos, mat, sites = _kinematics(model, q, [site_id] if site_id is not None else [])
    index = [rr.TimeColumn(TIMELINE, duration=t)]

    for b in range(1, model.nbody):
        if _is_static_body(model, b):
            continue
        rec.send_columns(
            body_path(model, b, root),
            indexes=index,
            columns=rr.Transform3D.columns(translation=pos[:, b], mat3x3=mat[:, b]),
        )

    path = sites[:, 0] if site_id is not None else pos[:, trace_bid]
    rec.log(
        f"{root}/trace/{trace_name}",
        rr.LineStrips3D([path.astype(np.float32)], colors=[TRACE_RGBA], radii=[0.005]),
        static=True,
    )

    if u is not None:
        for a in range(model.nu):
            name = _name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a, "actuator")
            entity = f"plots/ctrl/{name}"
            rec.log(entity, rr.SeriesLines(names=[name]), static=True)
            rec.send_columns(entity, indexes=index, columns=rr.Scalars.columns(scalars=u[:, a]))
