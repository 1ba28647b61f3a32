"""The loader's validation vocabulary (aomj.spec.fields) and its layout: one reader module per
concept, none of which imports the planners (they import the problem)."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pytest

import aomj
from aomj.errors import ProblemError, UnknownNameError
from aomj.spec.fields import Field, Source
from aomj.spec.planners import use_planner_catalog

from test_problem import edited, load_err, write_spec

AOMJ = Path(aomj.__file__).resolve().parent


def field(value, path="goal.radius"):
    return Field(Source("spec.toml"), path, value)


def test_numbers_and_their_errors_name_file_and_field():
    assert field(2).number() == 2.0 and isinstance(field(2).number(), float)
    assert field(None if False else 0.5).number(positive=True) == 0.5
    for bad, words in [(True, "expected a number"), ("1", "expected a number"), (math.nan, "finite"),
                       (math.inf, "finite"), (0.0, "> 0")]:
        with pytest.raises(ProblemError) as ei:
            field(bad).number(positive=True)
        assert "spec.toml" in str(ei.value) and "[goal.radius]" in str(ei.value) and words in str(ei.value)
    with pytest.raises(ProblemError, match="missing"):
        Source("spec.toml").root({})["goal"]["radius"].number()
    assert Source("spec.toml").root({})["goal"]["radius"].number(0.1) == 0.1


def test_lists_ranges_and_names():
    np.testing.assert_array_equal(field([1, 2.5]).numbers(2), [1.0, 2.5])
    with pytest.raises(ProblemError, match=r"expected 3 numbers, got 2"):
        field([1, 2]).numbers(3)
    with pytest.raises(ProblemError, match=r"\[goal.radius\[1\]\]"):  # the element's own field
        field([1, "x"]).numbers()
    assert field([0, 1]).range() == (0.0, 1.0)
    with pytest.raises(ProblemError, match="inverted"):
        field([1, 0]).range()
    with pytest.raises(UnknownNameError) as ei:
        field("elbw", "goal.entity").name(["elbow", "shoulder"], "joint")
    assert ei.value.valid == ["elbow", "shoulder"] and "unknown joint 'elbw'" in str(ei.value)
    with pytest.raises(UnknownNameError) as ei:
        field("dots", "goal.type").choice(["box", "ball"])
    assert ei.value.valid == ["ball", "box"] and ei.value.field == "goal.type"


def test_tables_keys_and_entries():
    root = Source("spec.toml").root({"goal": {"type": "box", "radus": 1}})
    with pytest.raises(UnknownNameError) as ei:
        root["goal"].keys({"type", "radius"})
    assert ei.value.field == "goal" and ei.value.valid == ["radius", "type"]
    assert [k for k, _ in root["goal"].entries()] == ["type", "radus"]
    assert root["goal"]["type"].path == "goal.type"
    with pytest.raises(ProblemError, match="expected a table"):
        root["goal"]["type"].table()


def test_the_loader_does_not_import_the_planners():
    """aomj.problem and the readers import no planner module: the [planners.NAME] tables are
    checked against a catalog the package installs (no import cycle)."""
    modules = [AOMJ / "problem.py", AOMJ / "goal.py", AOMJ / "cost.py", AOMJ / "space.py", AOMJ / "controls.py",
               AOMJ / "features.py", AOMJ / "steering.py", *sorted((AOMJ / "spec").glob("*.py"))]
    for path in modules:
        for node in ast.walk(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            for n in names:
                assert not (n.startswith("aomj.planners") or n in ("aomj.plan", "aomj.propagate")), (path.name, n)


def test_without_a_catalog_planner_tables_are_checked_for_shape_only(tmp_path):
    spec = edited(planners={"ao-esst": {"goal_bias": 0.05}})
    load_err(tmp_path, spec, kind=UnknownNameError)  # the package's catalog knows the planners
    try:
        use_planner_catalog(None)
        p = aomj.load_problem(write_spec(tmp_path, spec))
        assert p.planner_defaults == {"ao-esst": {"goal_bias": 0.05}}
        assert "expected a table" in str(load_err(tmp_path, edited(planners={"ao-est": 1.0})))
    finally:
        use_planner_catalog(lambda: {i.name: i.settings for i in aomj.planners()})
