"""The README's worked examples run as written (the slider problem file, the Python tour, a
user planner), and so do examples/*.py and examples/tour.ipynb, with small budgets."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

import aomj

ROOT = Path(__file__).resolve().parent.parent


def test_readme_shows_the_slider_spec_verbatim():
    readme = (ROOT / "README.md").read_text()
    spec = (ROOT / "examples" / "slider.toml").read_text()
    block = re.search(r"```toml\n(.*?)```", readme, re.S).group(1)
    # the README shows the file without its first comment lines (how to run it)
    lines = spec.splitlines()
    while lines[0].startswith("#"):
        lines.pop(0)
    assert block.strip() == "\n".join(lines).strip()


def test_slider_example_plans_and_replays():
    problem = aomj.load_problem(ROOT / "examples" / "slider.toml")
    result = aomj.plan(problem, "ao-rrt", iterations=1500, seed=0)
    assert result.solved
    rep = aomj.replay(problem, result.trajectory)
    assert rep.reached_goal and rep.obstacle_contacts == 0
    assert abs(rep.cost - result.cost) < 1e-9
    # the block cannot do better than bang-bang at 1 m/s^2 with |v| <= 1 m/s over ~1 m
    assert result.cost >= 1.8


def _python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), re.S)


def _deterministic_plan(monkeypatch, iterations: int | None = None) -> list[dict]:
    """aomj.plan as the README calls it, on one rollout thread and, where ``iterations`` is
    given, with that budget in place of the block's time budget: the same calls, the same
    asserts, deterministic and a few times faster (the README's 5-s plan took 5 s of the suite)."""
    real = aomj.plan
    calls: list[dict] = []

    def plan(*args, **kw):
        calls.append(dict(kw))
        kw.setdefault("nthread", 1)
        if iterations is not None and kw.get("time_limit") is not None:
            kw["time_limit"] = None
            kw["iterations"] = iterations
        return real(*args, **kw)

    monkeypatch.setattr(aomj, "plan", plan)
    return calls


def test_readme_python_example_runs_as_written(tmp_path, monkeypatch):
    block = _python_blocks()[0]
    assert "aomj.plan(" in block and "aomj.replay(" in block
    monkeypatch.chdir(tmp_path)  # it saves pendulum.json in the working directory
    calls = _deterministic_plan(monkeypatch, iterations=2500)
    ns: dict = {}
    exec(compile(block, "README.md (Python)", "exec"), ns)  # its own asserts: goal reached, no contact, cost
    assert calls and calls[0]["time_limit"] == 5.0  # the README's own call
    assert ns["result"].solved
    saved = aomj.Trajectory.load(tmp_path / "pendulum.json")
    assert abs(saved.cost - ns["result"].cost) < 1e-12


def test_readme_entity_goal_excerpt_is_the_acceptance_specs():
    """The README's second TOML block is an excerpt of acceptance/tasks/gym_pusher.toml: each of
    its lines (comments aside) is a line of that spec, so the README cannot drift from a spec the
    acceptance suite loads and plans."""
    blocks = re.findall(r"```toml\n(.*?)```", (ROOT / "README.md").read_text(), re.S)
    assert len(blocks) >= 2
    spec = {ln.split("#")[0].strip() for ln in (ROOT / "acceptance" / "tasks" / "gym_pusher.toml").read_text().splitlines()}
    lines = [ln.split("#")[0].strip() for ln in blocks[1].splitlines()]
    assert [ln for ln in lines if ln and ln not in spec] == []
    assert sum(1 for ln in lines if ln) >= 8


# ---- examples/*.py and the notebook, run with small budgets ------------------------------------
EXAMPLES = ROOT / "examples"


def _example(name: str, monkeypatch):
    """Import examples/<name>.py as the module ``name`` (what `python examples/<name>.py` runs
    under ``__main__``); its ``main(argv)`` is the script."""
    import importlib.util
    import sys

    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, name, mod)
    spec.loader.exec_module(mod)
    return mod


def test_plan_and_record_example(tmp_path, monkeypatch):
    from rerun.chunk import RrdReader

    res = _example("plan_and_record", monkeypatch).main(["--iterations", "400", "--out-dir", str(tmp_path)])
    assert res.solved
    assert sorted(p.name for p in tmp_path.iterdir()) == ["kink.csv", "kink.json", "kink.rrd"]
    traj = aomj.Trajectory.load(tmp_path / "kink.json")
    assert traj.cost == res.cost
    lines = (tmp_path / "kink.csv").read_text().splitlines()
    assert lines[0] == "time,x,y,x.vel,y.vel,vx.ctrl,vy.ctrl" and len(lines) == traj.steps.sum() + 2
    ents = {c.entity_path for c in RrdReader(str(tmp_path / "kink.rrd")).stream().to_chunks()}
    assert "/world/tree/best" in ents and "/summary" in ents


def test_custom_cost_example(monkeypatch):
    """The spec's callable is the cost the planner used: every answer's cost is its duration
    plus the weight times its effort, recomputed from a plain mj_step replay."""
    mod = _example("custom_cost", monkeypatch)
    monkeypatch.setattr(mod, "EFFORT", mod.EFFORT)  # main() sets the module's weight
    out = mod.main(["--iterations", "3000", "--effort", "0.05"])
    plain, mine = out["double_integrator"], out["double_integrator_effort"]
    assert plain["cost"] == pytest.approx(plain["time"], rel=1e-9)
    assert mine["cost"] == pytest.approx(mine["time"] + 0.05 * mine["effort"], rel=1e-9)
    assert mine["effort"] > 0


def test_custom_cost_example_runs_as_a_script(tmp_path):
    """As `python examples/custom_cost.py`, where the spec's `custom_cost:` module is the
    script itself."""
    import os
    import subprocess
    import sys

    r = subprocess.run([sys.executable, str(EXAMPLES / "custom_cost.py"), "--iterations", "1500"],
                       capture_output=True, text=True, timeout=120, cwd=tmp_path,
                       env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert r.returncode == 0, r.stderr
    assert "double_integrator_effort" in r.stdout and "effort" in r.stdout


def test_custom_planner_example(monkeypatch):
    from aomj.planners import registry

    try:
        out = _example("custom_planner", monkeypatch).main(["--iterations", "800"])
    finally:
        registry._REGISTRY.pop("ao-small-rrt", None)
    mine = out["ao-small-rrt"]
    assert mine.solved and mine.planner == "ao-small-rrt" and mine.iterations == 800
    costs = [c for _, _, c in mine.history]
    assert len(costs) >= 2 and costs == sorted(costs, reverse=True) and len(set(costs)) == len(costs)


def test_bench_example(tmp_path, monkeypatch):
    import csv

    from aomj.trajectory import report_verified

    outcome = _example("bench_from_python", monkeypatch).main(
        ["--out", str(tmp_path / "b"), "--trials", "2", "--iterations", "200", "--workers", "0"])
    assert outcome.ran == 4 and outcome.skipped == 0 and not outcome.errors
    assert {(r["planner"], r["seed"]) for r in outcome.records} == {(p, s) for p in ("ao-rrt", "ao-est") for s in (0, 1)}
    assert all(report_verified(r["replay"]) for r in outcome.records if r["solved"])
    with open(tmp_path / "b" / "summary.csv", newline="") as f:
        assert {row["planner"] for row in csv.DictReader(f)} == {"ao-rrt", "ao-est"}


def test_notebook_runs(tmp_path, monkeypatch):
    """examples/tour.ipynb, its code cells executed in order in one namespace (as a kernel
    would), with the budget of its parameters cell lowered."""
    import json

    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.chdir(tmp_path)
    nb = json.loads((EXAMPLES / "tour.ipynb").read_text())
    assert nb["nbformat"] == 4
    cells = [c for c in nb["cells"] if c["cell_type"] == "code"]
    assert "parameters" in cells[0]["metadata"].get("tags", [])
    ns: dict = {}
    for i, cell in enumerate(cells):
        src = "".join(cell["source"])
        assert not any(line.lstrip().startswith(("%", "!")) for line in src.splitlines()), "no magics"
        exec(compile(src, f"tour.ipynb cell {i}", "exec"), ns)
        if i == 0:
            ns.update(time_limit=None, iterations=1200)
    assert ns["result"].solved and ns["check"].reached_goal
    assert ns["table"].names == ["time", "hinge", "hinge.vel", "torque.ctrl"]
    assert ns["rrd"].stat().st_size > 0
    import matplotlib.pyplot as plt

    plt.close("all")
