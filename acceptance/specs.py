"""The acceptance tasks' specs: where they are, which problem-file forms they use, and a check
that every name they give exists in their model.

The names check needs only the TOML and MuJoCo, so it also covers specs written in forms that
the installed loader may not read yet (entity goals, obstacle pairs, start by name).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import mujoco

from aomj.space import coordinate_names

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

HERE = Path(__file__).resolve().parent
TASKS = HERE / "tasks"

#: the problem-file forms agreed for issue 28 (goals on entities, unions, callables, pairs,
#: start by name, path length over an entity)
NEW_GOALS = {"position", "state", "any", "all", "callable"}
_OBJ = {"site": mujoco.mjtObj.mjOBJ_SITE, "body": mujoco.mjtObj.mjOBJ_BODY, "geom": mujoco.mjtObj.mjOBJ_GEOM}


def task_paths(names: list[str] | None = None) -> list[Path]:
    """The task specs, all or those named (by file stem); an unknown name raises SystemExit
    listing the valid ones."""
    every = sorted(TASKS.glob("*.toml"))
    if not names:
        return every
    by = {p.stem: p for p in every}
    missing = [n for n in names if n not in by]
    if missing:
        raise SystemExit(f"unknown task(s) {', '.join(missing)}; valid: {', '.join(by)}")
    return [by[n] for n in names]


def read(path: Path) -> dict[str, Any]:
    with open(path, "rb") as f:
        return tomllib.load(f)


def model_path(spec_path: Path, spec: dict[str, Any]) -> Path:
    return (spec_path.parent / spec["model"]).resolve()


def new_forms(spec: dict[str, Any]) -> list[str]:
    """Which of issue 28's new problem-file forms a spec uses ([] for today's syntax only)."""
    out: list[str] = []

    def goal(g: dict[str, Any], where: str) -> None:
        if g.get("type") in NEW_GOALS:
            out.append(f"{where}.type = {g['type']!r}")
        for i, sub in enumerate(g.get("of", [])):
            goal(sub, f"{where}.of[{i}]")

    goal(spec.get("goal", {}), "goal")
    start = spec.get("start", {})
    if "keyframe" in start or any(isinstance(start.get(k), dict) for k in ("qpos", "qvel")):
        out.append("[start] by name")
    ob = spec.get("obstacles", {})
    for k in ("pairs", "allow"):
        if k in ob:
            out.append(f"obstacles.{k}")
    if "entity" in spec.get("cost", {}):
        out.append("cost.entity")
    return out


class _Names:
    """The names a model defines, by kind."""

    def __init__(self, m: mujoco.MjModel):
        def names(obj: Any, n: int) -> set[str]:
            return {s for s in (mujoco.mj_id2name(m, obj, i) for i in range(n)) if s}

        self.m = m
        self.site = names(mujoco.mjtObj.mjOBJ_SITE, m.nsite)
        self.body = names(mujoco.mjtObj.mjOBJ_BODY, m.nbody)
        self.geom = names(mujoco.mjtObj.mjOBJ_GEOM, m.ngeom)
        self.joint = names(mujoco.mjtObj.mjOBJ_JOINT, m.njnt)
        self.actuator = names(mujoco.mjtObj.mjOBJ_ACTUATOR, m.nu)
        self.key = names(mujoco.mjtObj.mjOBJ_KEY, m.nkey)
        self.groups = {int(g) for g in m.geom_group}
        q, v = coordinate_names(m)
        self.coordinate = set(q + v)


def check_names(spec_path: Path) -> list[str]:
    """Every name in the spec that its model lacks, one line each (empty: all exist)."""
    spec = read(spec_path)
    mp = model_path(spec_path, spec)
    if not mp.is_file():
        return [f"model: {mp} does not exist (run acceptance/fetch.py)"]
    n = _Names(mujoco.MjModel.from_xml_path(str(mp)))
    bad: list[str] = []

    def need(kind: str, name: Any, where: str) -> None:
        valid: set[str] = getattr(n, kind)
        if name not in valid:
            bad.append(f"{where}: no {kind} {name!r} (valid: {', '.join(sorted(valid))})")

    def entity(ref: Any, where: str) -> None:
        if not isinstance(ref, str):
            return
        kind, sep, name = ref.partition(":")
        if not sep:
            kind, name = "site", ref
        if kind not in _OBJ:
            bad.append(f"{where}: {ref!r} is not site:/body:/geom:NAME")
            return
        need(kind, name, where)

    def coords(names: Any, where: str) -> None:
        for c in names or []:
            need("coordinate", c, where)

    def geom_set(s: dict[str, Any], where: str) -> None:
        for k, v in s.items():
            kind = {"bodies": "body", "subtrees": "body", "names": "geom", "groups": "groups"}.get(k)
            if k == "prefixes":
                for p in v:
                    if not any(g.startswith(p) for g in n.geom):
                        bad.append(f"{where}.prefixes: no geom name starts with {p!r}")
            elif kind is None:
                bad.append(f"{where}: unknown set key {k!r}")
            else:
                for x in v:
                    need(kind, x, f"{where}.{k}")

    def goal(g: dict[str, Any], where: str) -> None:
        t = g.get("type")
        if t == "position":
            entity(g.get("entity"), f"{where}.entity")
            entity(g.get("target"), f"{where}.target")
            for k in ("orientation", "yaw"):
                if isinstance(g.get(k), dict):
                    entity(g[k].get("target"), f"{where}.{k}.target")
            for a in g.get("axes", []):
                if a not in ("x", "y", "z"):
                    bad.append(f"{where}.axes: {a!r} is not x, y or z")
        elif t == "site":
            need("site", g.get("site"), f"{where}.site")
        elif t in ("box", "ball", "state"):
            for k in ("lower", "upper", "center", "target", "tolerance"):
                if isinstance(g.get(k), dict):
                    coords(g[k], f"{where}.{k}")
        for i, sub in enumerate(g.get("of", [])):
            goal(sub, f"{where}.of[{i}]")

    start = spec.get("start", {})
    if "keyframe" in start:
        need("key", start["keyframe"], "start.keyframe")
    for k in ("qpos", "qvel"):
        if isinstance(start.get(k), dict):
            for j in start[k]:
                need("joint", j, f"start.{k}")
    st = spec.get("state", {})
    coords(st.get("coordinates"), "state.coordinates")
    coords(st.get("wrap"), "state.wrap")
    coords(st.get("bounds", {}).keys(), "state.bounds")
    coords(spec.get("metric", {}).get("weights", {}).keys(), "metric.weights")
    goal(spec.get("goal", {}), "goal")
    ob = spec.get("obstacles", {})
    for g in ob.get("groups", []):
        need("groups", g, "obstacles.groups")
    geom_set({k: ob[k] for k in ("bodies", "names", "prefixes") if k in ob}, "obstacles")
    for k in ("pairs", "allow"):
        for i, pair in enumerate(ob.get(k, [])):
            for side in ("a", "b"):
                geom_set(pair.get(side, {}), f"obstacles.{k}[{i}].{side}")
    for a in spec.get("controls", {}).get("discrete", {}):
        need("actuator", a, "controls.discrete")
    cost = spec.get("cost", {})
    for c in [cost] + list(cost.get("terms", [])):
        entity(c.get("entity"), "cost.entity")
        if "site" in c:
            need("site", c["site"], "cost.site")
        coords(c.get("coordinates"), "cost.coordinates")
    h = spec.get("heuristic", {})
    if "site" in h:
        need("site", h["site"], "heuristic.site")
    coords(h.get("coordinates"), "heuristic.coordinates")
    v = spec.get("view", {})
    if "site" in v:
        need("site", v["site"], "view.site")
    coords(v.get("workspace"), "view.workspace")
    return bad
