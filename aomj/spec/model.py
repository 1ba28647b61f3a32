"""What a spec can name in its model: coordinates, joints, actuators, keyframes, geom groups,
and the entities ``site:NAME``, ``body:NAME`` and ``geom:NAME`` (a bare name is a site).

:class:`ModelNames` is built once from the compiled MJCF (before aomj appends its sensors) and
answers every name lookup of the loader, so an unknown name always lists the valid ones of
its kind.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from aomj.space import coordinate_names
from aomj.spec.fields import Field

def load_error(exc: BaseException, model_path: str | Path) -> str:
    """The one-line reason MuJoCo refused ``model_path``: its own message, and where a file it
    could not open (a mesh, a texture, an include) names a relative path, the absolute path that
    MuJoCo tried: the model's folder joined with it (and so with the compiler's ``meshdir``,
    ``texturedir`` or ``assetdir``, which MuJoCo's message already includes)."""
    msg = " ".join(str(exc).split())
    hit = re.search(r"Error opening file '([^']+)'", msg)
    if hit and not Path(hit.group(1)).is_absolute():
        tried = (Path(model_path).resolve().parent / hit.group(1)).resolve()
        if not tried.exists():
            msg += (f" (no file {tried}: MuJoCo reads a relative path from the model's folder; copy or link the "
                    "missing files there, or set the compiler's meshdir / texturedir / assetdir)")
    return msg


#: the entity kinds a spec can name, and MuJoCo's object type for each
ENTITY_TYPES = {"site": mujoco.mjtObj.mjOBJ_SITE, "body": mujoco.mjtObj.mjOBJ_BODY, "geom": mujoco.mjtObj.mjOBJ_GEOM}


@dataclass(frozen=True)
class Entity:
    """A site, body or geom of the model, as a spec names it."""

    kind: str  # "site" | "body" | "geom"
    name: str
    id: int

    @property
    def label(self) -> str:
        """``kind:name`` (the spec's way of writing it)."""
        return f"{self.kind}:{self.name}"


def subtree_mask(model: mujoco.MjModel, body: int) -> np.ndarray:
    """(nbody,) mask of ``body`` and all its descendants."""
    inside = np.zeros(model.nbody, dtype=bool)
    inside[body] = True
    for b in range(body + 1, model.nbody):  # MuJoCo numbers a parent before its children
        inside[b] = inside[model.body_parentid[b]]
    return inside


def entity_body(model: mujoco.MjModel, ref: str) -> int:
    """The body of ``site:NAME``, ``body:NAME``, ``geom:NAME`` or a bare site name (a site's or a
    geom's body); -1 where ``ref`` names none of these (no error: :meth:`ModelNames.entity`
    is the lookup that explains)."""
    kind, sep, name = ref.partition(":")
    if not sep:
        kind, name = "site", ref
    if kind not in ENTITY_TYPES:
        return -1
    i = mujoco.mj_name2id(model, ENTITY_TYPES[kind], name)
    if i < 0:
        return -1
    return i if kind == "body" else int(model.site_bodyid[i] if kind == "site" else model.geom_bodyid[i])


def _names(model: mujoco.MjModel, obj: mujoco.mjtObj, n: int) -> list[str]:
    return [mujoco.mj_id2name(model, obj, i) or "" for i in range(n)]


class ModelNames:
    """Names of a compiled model's coordinates and objects, and lookups that list the valid
    ones of a kind when a name is unknown."""

    def __init__(self, model: mujoco.MjModel):
        m = model
        self.model = m
        self.qpos_names, self.qvel_names = coordinate_names(m)
        #: every coordinate name -> its column in MuJoCo's FULLPHYSICS state [time, qpos, qvel, ...]
        self.col_of = {n: 1 + i for i, n in enumerate(self.qpos_names + self.qvel_names)}
        self.joints = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) or f"joint{j}" for j in range(m.njnt)]
        self.actuators = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, i) or f"actuator{i}"
                          for i in range(m.nu)]
        self.keyframes = [n for n in _names(m, mujoco.mjtObj.mjOBJ_KEY, m.nkey)]
        self.sites = _names(m, mujoco.mjtObj.mjOBJ_SITE, m.nsite)
        self.bodies = _names(m, mujoco.mjtObj.mjOBJ_BODY, m.nbody)
        self.geoms = _names(m, mujoco.mjtObj.mjOBJ_GEOM, m.ngeom)
        self.geom_groups = sorted({int(g) for g in m.geom_group})

    # ---- coordinates ---------------------------------------------------------------------------
    def coordinate(self, f: Field) -> str:
        """A qpos or qvel coordinate name (see the problem-format doc)."""
        return f.name(list(self.col_of), "coordinate")

    def joint_type(self, j: int) -> int:
        return int(self.model.jnt_type[j])

    def hinge_or_slide(self, j: int) -> bool:
        return self.joint_type(j) in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))

    def joint_of_qpos(self) -> dict[str, int]:
        """qpos coordinate name -> its joint."""
        out = {}
        m = self.model
        for j in range(m.njnt):
            a = int(m.jnt_qposadr[j])
            b = int(m.jnt_qposadr[j + 1]) if j + 1 < m.njnt else m.nq
            for k in range(a, b):
                out[self.qpos_names[k]] = j
        return out

    # ---- entities --------------------------------------------------------------------------------
    def named(self, kind: str) -> list[str]:
        """The named sites, bodies or geoms (unnamed ones cannot be written in a spec)."""
        return [n for n in {"site": self.sites, "body": self.bodies, "geom": self.geoms}[kind] if n]

    def entity(self, f: Field) -> Entity:
        """``site:NAME``, ``body:NAME``, ``geom:NAME`` or a bare site name."""
        s = f.string()
        kind, sep, name = s.partition(":")
        if not sep:
            kind, name = "site", s
        if kind not in ENTITY_TYPES:
            raise f.err(f"expected 'site:NAME', 'body:NAME' or 'geom:NAME' (a bare name is a site), got {s!r}")
        valid = self.named(kind)
        if not name or name not in valid:
            raise f.unknown(kind, name, valid)
        return Entity(kind, name, {"site": self.sites, "body": self.bodies, "geom": self.geoms}[kind].index(name))

    def body_geoms(self, body: int) -> np.ndarray:
        return np.flatnonzero(self.model.geom_bodyid == body)

    def subtree_bodies(self, body: int) -> np.ndarray:
        """``body`` and all its descendants."""
        return np.flatnonzero(subtree_mask(self.model, body))
