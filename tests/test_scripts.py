"""The benchmark scripts' geometry: the visibility graph behind kink's and box's optima, and
`scripts/path_excess.py`'s per-node excess over the shortest way."""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest

import aomj

SCRIPTS = Path(__file__).resolve().parent.parent / "scripts"


def _load(name: str):
    if str(SCRIPTS) not in sys.path:
        sys.path.insert(0, str(SCRIPTS))
    spec = importlib.util.spec_from_file_location(name, SCRIPTS / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def kink():
    return aomj.load_problem("kink")


def test_kink_optimum_is_the_corner_to_corner_path(kink):
    """The optimum by hand: start, the inflated corners the corridor bends round, then straight
    for the goal ball's centre, stopping at its boundary (kink.xml's obstacles, robot radius 1e-3)."""
    bench = _load("bench_ao")
    r = 1e-3
    corners = [(0.06, 0.25), (0.3 - r, 0.21 - r), (0.49 + r, 0.21 - r), (0.51 - r, 0.29 + r), (0.7 + r, 0.29 + r)]
    length = sum(math.dist(a, b) for a, b in zip(corners, corners[1:]))
    length += math.dist(corners[-1], (0.94, 0.25)) - 0.1
    assert bench.visibility_optimum(kink, r) == pytest.approx(length, abs=1e-9)


def test_shortest_distance_is_straight_when_visible_and_longer_behind_a_wall(kink):
    graph = _load("bench_ao").VisibilityGraph(kink, 1e-3)
    start = kink.start_x[:2]
    seen = np.array([0.25, 0.3])
    assert graph.distance_to(seen) == pytest.approx(float(np.linalg.norm(seen - start)), abs=1e-12)
    hidden = np.array([0.6, 0.3])  # in the second leg of the corridor, behind the walls
    assert graph.distance_to(hidden) > float(np.linalg.norm(hidden - start)) + 0.05


def test_path_excess_never_falls_and_ends_at_the_planners_cost(kink):
    """Shortest distance is 1-Lipschitz along a collision-free segment, so the excess of a
    feasible path can only grow; the last node's cost is the planner's."""
    excess_table = _load("path_excess").excess_table
    r = aomj.plan(kink, "ao-rrt", iterations=1500, seed=0)
    assert r.solved
    rows = excess_table(kink, r.trajectory)
    assert len(rows) == len(r.trajectory.steps) + 1
    assert rows[0]["excess"] == 0.0
    assert all(row["added"] >= -1e-9 for row in rows)
    assert rows[-1]["cost"] == pytest.approx(r.cost)
    assert rows[-1]["excess"] == pytest.approx(sum(row["added"] for row in rows))


@pytest.mark.parametrize("script, args", [
    ("first_solution.py", ["--problems", "nosuch", "--seeds", "1", "--time", "1"]),
    ("refine_checkpoints.py", ["nosuch", "ao-rrt", "1", "100", "file:"]),
    ("bench_ao.py", ["--problems", "kink", "--planners", "ao-rrt", "--seeds", "1", "--time", "0.1",
                     "--workers", "1", "--set", "ao-rrt:refine=maybe"]),
])
def test_a_script_reports_bad_input_in_one_line(tmp_path, script, args):
    """Bad input to a script is one line naming it and exit status 2, as for the CLI (no traceback)."""
    import subprocess

    root = Path(__file__).resolve().parent.parent
    p = subprocess.run([sys.executable, str(root / "scripts" / script), *args, *(
        ["--out", str(tmp_path / "out")] if script == "bench_ao.py" else [])],
        capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert p.returncode == 2, p.stderr
    assert "Traceback" not in p.stderr
    lines = [line for line in p.stderr.splitlines() if "error" in line]
    assert len(lines) == 1 and lines[0].startswith(f"{script}: error: "), p.stderr
    assert ("nosuch" in lines[0] and "kink" in lines[0]) or ("'refine'" in lines[0] and "on / off" in lines[0])
