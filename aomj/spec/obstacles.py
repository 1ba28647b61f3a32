"""``[obstacles]``: which contacts are infeasible, and the contact sensors that detect them.

Geoms are chosen in sets, by ``groups``, ``bodies`` (their own geoms), ``subtrees`` (a body and
its descendants), name ``prefixes`` and ``names``. The top-level sets are obstacles: any contact
with one of their geoms is infeasible. Each ``[[obstacles.pairs]]`` (sets ``a`` and ``b``) makes
only contacts between a geom of ``a`` and a geom of ``b`` infeasible, and each
``[[obstacles.allow]]`` exempts the contacts between its ``a`` and ``b`` from all of these.
Every other contact is ordinary dynamics.

The result is a symmetric (ngeom, ngeom) matrix of infeasible geom pairs, detected by MuJoCo
contact sensors appended to the model (``data = "found"``, one match is enough), chosen to cover
exactly the infeasible pairs that MuJoCo's collision filter can produce with few sensors: a
body or geom all of whose possible contacts are infeasible gets one sensor matching any contact
of it (``body1`` / ``geom1``); then whole body pairs (``body1`` + ``body2``), a geom against a
whole body (``geom1`` + ``body2``), and last single geom pairs (``geom1`` + ``geom2``). Without
pairs and exceptions, each obstacle geom gets its own ``geom1`` sensor, as always.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from aomj.spec.fields import Field
from aomj.spec.model import ModelNames

SET_KEYS = ("groups", "bodies", "subtrees", "prefixes", "names")
_GEOM, _BODY = mujoco.mjtObj.mjOBJ_GEOM, mujoco.mjtObj.mjOBJ_BODY


def geoms_can_collide(model: mujoco.MjModel) -> np.ndarray:
    """(ngeom, ngeom) whether MuJoCo's contype/conaffinity filter lets two geoms of different
    bodies collide: a superset of the pairs it tests (it also skips parent-child and welded
    bodies), so where none are set no contact can ever happen."""
    ct, ca = model.geom_contype, model.geom_conaffinity
    can = ((ct[:, None] & ca[None, :]) | (ca[:, None] & ct[None, :])) != 0
    can &= model.geom_bodyid[:, None] != model.geom_bodyid[None, :]
    return can


def possible_contacts(model: mujoco.MjModel) -> np.ndarray:
    """(ngeom, ngeom): a superset of the geom pairs MuJoCo can report a contact between (the
    filter's pairs and the model's explicit ``<pair>``s)."""
    can = geoms_can_collide(model)
    if model.npair:
        can[model.pair_geom1, model.pair_geom2] = True
        can[model.pair_geom2, model.pair_geom1] = True
    return can


@dataclass(frozen=True)
class ContactSensor:
    """A contact sensor to append: it matches contacts of object 1 (with object 2, if any)."""

    name: str
    objtype: mujoco.mjtObj
    objname: str
    reftype: mujoco.mjtObj | None = None
    refname: str | None = None


@dataclass(frozen=True)
class Obstacles:
    """Infeasible contacts: ``forbidden[i, j]`` for geoms i and j; the obstacle geoms (the
    top-level sets and the ``b`` side of each pair: what is drawn as an obstacle); the sensors."""

    forbidden: np.ndarray
    geoms: np.ndarray
    sensors: list[ContactSensor] = field(default_factory=list)

    def add_sensors(self, spec: mujoco.MjSpec) -> None:
        for c in self.sensors:
            s = spec.add_sensor(name=c.name, type=mujoco.mjtSensor.mjSENS_CONTACT, objtype=c.objtype,
                                objname=c.objname)
            if c.reftype is not None and c.refname is not None:
                s.reftype = c.reftype
                s.refname = c.refname
            s.intprm[0] = 1  # data = found
            s.intprm[2] = 1  # num = 1


def read_geom_set(f: Field, names: ModelNames) -> np.ndarray:
    """The geoms a set table selects, as an (ngeom,) mask."""
    m = names.model
    out = np.zeros(m.ngeom, dtype=bool)
    groups = f["groups"]
    if groups.present and not isinstance(groups.value, list):
        raise groups.err("expected a list of geom groups")
    for g in groups.items():
        if isinstance(g.value, bool) or not isinstance(g.value, int) or g.value not in names.geom_groups:
            raise g.unknown("geom group", g.value, names.geom_groups)
        out |= m.geom_group == g.value
    for key in ("bodies", "subtrees"):
        for b in f[key].items(what="a list"):
            name = b.name(names.named("body"), "body")
            bid = names.bodies.index(name)
            bodies = [bid] if key == "bodies" else names.subtree_bodies(bid).tolist()
            out |= np.isin(m.geom_bodyid, bodies)
    for p in f["prefixes"].items(what="a list"):
        prefix = p.string()
        hit = [g for g, n in enumerate(names.geoms) if n.startswith(prefix)]
        if not hit:
            raise p.unknown("geom name prefix", prefix, names.named("geom"))
        out[hit] = True
    for n in f["names"].items(what="a list"):
        out[names.geoms.index(n.name(names.named("geom"), "geom"))] = True
    return out


def _pairs(f: Field, names: ModelNames) -> list[tuple[np.ndarray, np.ndarray]]:
    out = []
    for item in f.items(what="a list of tables ([[obstacles.pairs]] / [[obstacles.allow]])"):
        item.table().keys({"a", "b"})
        sets = []
        for side in ("a", "b"):
            s = item[side].table(required=True).keys(SET_KEYS)
            mask = read_geom_set(s, names)
            if not mask.any():
                raise s.err("selects no geom")
            sets.append(mask)
        out.append((sets[0], sets[1]))
    return out


def read_obstacles(ob: Field, names: ModelNames) -> Obstacles:
    ob.table().keys(SET_KEYS + ("pairs", "allow"))
    m = names.model
    legacy = read_geom_set(ob, names)
    pairs = _pairs(ob["pairs"], names)
    allow = _pairs(ob["allow"], names)
    forbidden = np.zeros((m.ngeom, m.ngeom), dtype=bool)
    forbidden[legacy, :] = True
    forbidden[:, legacy] = True
    for a, b in pairs:
        forbidden |= np.outer(a, b) | np.outer(b, a)
    for a, b in allow:
        forbidden &= ~(np.outer(a, b) | np.outer(b, a))
    np.fill_diagonal(forbidden, False)
    if not pairs and not allow:
        ids = np.flatnonzero(legacy)
        if any(not names.geoms[g] for g in ids):
            raise ob.err("obstacle geoms must be named (aomj attaches contact sensors by name)")
        return Obstacles(forbidden, ids, [ContactSensor(f"aomj_contact_{g}", _GEOM, names.geoms[g]) for g in ids])
    drawn = legacy.copy()
    for _, b in pairs:
        drawn |= b
    drawn &= forbidden.any(axis=1)
    return Obstacles(forbidden, np.flatnonzero(drawn), _cover(forbidden, possible_contacts(m), names, ob))


def _cover(forbidden: np.ndarray, possible: np.ndarray, names: ModelNames, ob: Field) -> list[ContactSensor]:
    """Contact sensors that match exactly the possible contacts ``forbidden`` marks."""
    m = names.model
    todo = forbidden & possible
    sensors: list[ContactSensor] = []

    def add(objtype: mujoco.mjtObj, objname: str, reftype: mujoco.mjtObj | None = None,
            refname: str | None = None) -> None:
        sensors.append(ContactSensor(f"aomj_contact_{len(sensors)}", objtype, objname, reftype, refname))

    def covers(rows: np.ndarray, cols: np.ndarray) -> bool:
        """Every possible contact between geoms ``rows`` and ``cols`` is infeasible, and some is possible."""
        p = possible[np.ix_(rows, cols)]
        return bool(p.any() and not (p & ~forbidden[np.ix_(rows, cols)]).any())

    every = np.arange(m.ngeom)
    body_geoms = [np.flatnonzero(m.geom_bodyid == b) for b in range(m.nbody)]
    # any contact of a body, or of a geom, is infeasible
    for b, gs in enumerate(body_geoms):
        if len(gs) and names.bodies[b] and todo[gs].any() and covers(gs, every):
            add(_BODY, names.bodies[b])
            todo[gs, :] = todo[:, gs] = False
    for g in range(m.ngeom):
        if names.geoms[g] and todo[g].any() and covers(np.array([g]), every):
            add(_GEOM, names.geoms[g])
            todo[g, :] = todo[:, g] = False
    # whole body pairs
    gb = m.geom_bodyid
    for b1 in range(m.nbody):
        for b2 in range(b1 + 1, m.nbody):
            g1, g2 = body_geoms[b1], body_geoms[b2]
            if len(g1) and len(g2) and names.bodies[b1] and names.bodies[b2] and todo[np.ix_(g1, g2)].any() \
                    and covers(g1, g2):
                add(_BODY, names.bodies[b1], _BODY, names.bodies[b2])
                todo[np.ix_(g1, g2)] = todo[np.ix_(g2, g1)] = False
    # a geom against a whole body, else single pairs
    for a, b in zip(*np.nonzero(np.triu(todo))):
        if not todo[a, b]:
            continue
        for g, other in ((a, b), (b, a)):
            gs = body_geoms[gb[other]]
            if names.geoms[g] and names.bodies[gb[other]] and covers(np.array([g]), gs):
                add(_GEOM, names.geoms[g], _BODY, names.bodies[gb[other]])
                todo[g, gs] = todo[gs, g] = False
                break
        else:
            for g in (a, b):
                if not names.geoms[g]:
                    raise ob.err(f"geom {g} (of body {names.bodies[gb[g]] or gb[g]!r}) must be named: aomj "
                                 "attaches contact sensors by name")
            add(_GEOM, names.geoms[a], _GEOM, names.geoms[b])
            todo[a, b] = todo[b, a] = False
    return sensors
