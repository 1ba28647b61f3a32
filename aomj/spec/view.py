"""``[view]`` (the drawing projection), ``[steering]`` (straight-line steering for kinematic
problems) and ``[sst]`` (Stable Sparse RRT's radii on this problem)."""

from __future__ import annotations

from typing import Any

import numpy as np

from aomj.controls import ControlSpace
from aomj.features import FeatureList
from aomj.space import StateSpace
from aomj.spec.costs import planning_columns
from aomj.spec.fields import Field
from aomj.spec.model import ModelNames
from aomj.steering import Steering


def read_view(v: Field, space: StateSpace, names: ModelNames, features: FeatureList) -> dict[str, Any]:
    v.table().keys({"workspace", "site"})
    if v.has("site"):
        s = v["site"].name(names.named("site"), "site")
        features.columns("site", s, "pos")
        return {"site": s}
    ws = v["workspace"]
    value = ws.value if ws.present else list(space.names[:3])
    if not isinstance(value, list) or not 2 <= len(value) <= 3:
        raise ws.err("expected 2 or 3 planning coordinate names")
    planning_columns(Field(ws.src, ws.path, value), space)
    return {"workspace": list(value)}


def read_steering(st: Field, space: StateSpace, controls: ControlSpace) -> Steering | None:
    if not st.table().table_value():
        return None
    st.keys({"type", "coordinates", "actuators", "speed"})
    st["type"].choice(["straight_line"])
    coords, acts = st["coordinates"], st["actuators"]
    if not isinstance(coords.value, list) or not coords.value:
        raise coords.err("expected a list of planning coordinates")
    if not isinstance(acts.value, list) or len(acts.value) != len(coords.value):
        raise acts.err("expected one actuator per steering coordinate")
    cols = planning_columns(coords, space)
    if len(cols) != space.dim:
        raise coords.err("straight-line steering must drive every planning coordinate")
    idx = [controls.actuators.index(a.name(controls.actuators, "actuator")) for a in acts.items()]
    speed = st["speed"].number(1.0, positive=True)
    return Steering(np.array(cols), np.array(idx), speed, controls.dim)


def check_sst(st: Field) -> None:
    """[sst]: Stable Sparse RRT's per-problem radii (selection_radius, witness_radius)."""
    st.table().keys({"selection_radius", "witness_radius"})
    for _, f in st.entries():
        f.number(positive=True)
