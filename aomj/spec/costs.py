"""``[cost]`` and ``[heuristic]``: the step cost (time, path length over coordinates or an
entity, control effort, weighted sums, a callable), the terminal cost, the cost quantum, and the
admissible heuristic (straight line over coordinates or the goal's entity, or a callable).
"""

from __future__ import annotations

import numpy as np

from aomj.cost import (CallableCost, CallableHeuristic, ControlEffortCost, Cost, Heuristic, PathLengthCost,
                       StepCost, StraightLineHeuristic, SumCost, TimeCost)
from aomj.features import FeatureList
from aomj.goal import Goal, PositionGoal
from aomj.space import StateSpace
from aomj.spec.fields import Field
from aomj.spec.model import Entity, ModelNames

COST_TYPES = ["time", "path_length", "control_effort", "sum", "callable"]


def planning_columns(f: Field, space: StateSpace) -> np.ndarray:
    """Indices of a list of planning coordinate names; an unknown one lists the valid ones."""
    cols = []
    for item in f.items():
        if item.value not in space.names:
            raise item.unknown("planning coordinate", item.value, space.names)
        cols.append(space.index(item.value))
    return np.array(cols, dtype=int)


def _entity_field(t: Field) -> Field | None:
    """The entity a table names by ``entity = ...`` or (as earlier specs do) ``site = ...``."""
    if t.has("entity") and t.has("site"):
        raise t["site"].err("give entity or site, not both")
    return t["entity"] if t.has("entity") else t["site"] if t.has("site") else None


def _entity_label(e: Entity) -> str:
    return f"site {e.name}" if e.kind == "site" else f"{e.kind} {e.name}"


class CostReader:
    """Reads ``[cost]`` and ``[heuristic]``."""

    def __init__(self, space: StateSpace, names: ModelNames, features: FeatureList):
        self.space = space
        self.names = names
        self.features = features

    def step(self, t: Field) -> StepCost:
        kind = t["type"].choice(COST_TYPES)
        common = {"type", "weight", "terminal"}
        if kind == "time":
            t.keys(common)
            return TimeCost()
        if kind == "path_length":
            t.keys(common | {"coordinates", "site", "entity"})
            ef = _entity_field(t)
            if ef is not None:
                e = self.names.entity(ef)
                return PathLengthCost(self.features.columns(e.kind, e.name, "pos"), np.zeros(3, bool), True,
                                      _entity_label(e))
            coords = t["coordinates"]
            if not isinstance(coords.value, list) or not coords.value:
                raise coords.err("path_length needs coordinates = [...], or entity = '...' (a site, body or geom)")
            cols = planning_columns(coords, self.space)
            return PathLengthCost(cols, self.space.wrap[cols], False, ", ".join(coords.value))
        if kind == "control_effort":
            t.keys(common | {"weights"})
            nu = self.names.model.nu
            w = t["weights"].numbers(nu) if t.has("weights") else np.ones(nu)
            return ControlEffortCost(w)
        if kind == "callable":
            t.keys(common | {"function"})
            return CallableCost(t["function"].function(), t["function"].string())
        t.keys(common | {"terms"})
        terms = t["terms"]
        if not isinstance(terms.value, list) or not terms.value:
            raise terms.err("sum needs terms = [{type = ..., weight = ...}, ...]")
        parts, weights = [], []
        for sub in terms.items():
            if not isinstance(sub.value, dict):
                raise sub.err("expected a table")
            parts.append(self.step(sub))
            weights.append(sub["weight"].number(1.0))
        return SumCost(parts, weights)

    def cost(self, c: Field, h: Field, goal: Goal) -> Cost:
        c.table(required=True)
        step = self.step(Field(c.src, c.path, {k: v for k, v in c.value.items() if k != "quantum"}))
        terminal = c["terminal"].function() if c.has("terminal") else None
        quantum = None
        if c.has("quantum"):
            q = c["quantum"]
            if isinstance(q.value, bool) or not isinstance(q.value, (int, float)):
                raise q.err(f"expected a number, got {q.value!r}")
            if not (q.value > 0 and np.isfinite(q.value)):
                raise q.err(f"must be a positive number (every path's cost a whole multiple of it), got {q.value!r}")
            quantum = float(q.value)
        heuristic, consistent = self.heuristic(h, goal)
        return Cost(step, terminal, c["terminal"].string() if terminal else None, heuristic, consistent, quantum)

    def heuristic(self, h: Field, goal: Goal) -> tuple[Heuristic | None, bool]:
        if not h.table().table_value():
            return None, False
        kind = h["type"].choice(["straight_line", "callable"])
        consistent = h["consistent"].boolean(False)
        if kind == "callable":
            h.keys({"type", "function", "consistent"})
            return CallableHeuristic(h["function"].function(), h["function"].string()), consistent
        h.keys({"type", "coordinates", "site", "entity", "scale", "consistent"})
        scale = h["scale"].number(1.0)
        ef = _entity_field(h)
        if ef is not None:
            e = self.names.entity(ef)
            if not isinstance(goal, PositionGoal) or goal.target_columns is not None \
                    or not np.array_equal(goal.columns, self.features.columns(e.kind, e.name, "pos")):
                raise ef.err(f"a straight-line heuristic on {e.label!r} needs a site or position goal on the same "
                             "entity with a fixed target point")
            return StraightLineHeuristic(goal, np.arange(3), scale, True, _entity_label(e)), consistent
        if isinstance(goal, PositionGoal):
            raise h["coordinates"].err(f"with a {goal.kind} goal, use heuristic.entity (the goal's entity)")
        coords = h["coordinates"]
        if not isinstance(coords.value, list) or not coords.value:
            raise coords.err("expected a list of planning coordinates")
        planning_columns(coords, self.space)
        if goal.kind not in ("box", "ball"):
            raise coords.err(f"a straight-line heuristic over coordinates needs a box, ball or state goal, "
                             f"not {goal.kind!r}")
        goal_names = [self.space.names[i] for i in goal.columns]
        sub = np.array([goal_names.index(cn) for cn in coords.value if cn in goal_names], dtype=int)
        return StraightLineHeuristic(goal, sub, scale, False, ", ".join(coords.value)), consistent
