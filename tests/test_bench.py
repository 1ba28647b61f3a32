"""``aomj bench``: records, summary.csv against the records, figures, resume (skipped runs,
a cut-off last line), failed runs, interrupts, the Dask executor against the local one, name
validation and the CLI entry point. Iteration budgets keep every record deterministic.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import math
import statistics
from pathlib import Path

import pytest

import aomj
from aomj import bench
from aomj.bench import BenchConfig, RunLog, run_bench
from aomj.cli import main
from aomj.errors import AomjError, PlannerError, SettingsError

PNG = b"\x89PNG\r\n\x1a\n"
HAVE_MPL = importlib.util.find_spec("matplotlib") is not None  # the aomj[bench] extra
# kink/ao-rrt solves within ~120 iterations for seeds 0 and 1; the others stay unsolved here
CONFIG = dict(problems=["kink", "pendulum"], planners=["ao-rrt", "ao-est"], trials=2, iterations=160)


def key(r):
    return (r["problem"], r["planner"], r["seed"])


def lines(path: Path) -> list[dict]:
    return [json.loads(x) for x in path.read_text().splitlines()]


@pytest.fixture(scope="module")
def local(tmp_path_factory):
    """The reference benchmark: 2 problems x 2 planners x 2 seeds over 2 worker processes."""
    out = tmp_path_factory.mktemp("bench") / "local"
    res = run_bench(BenchConfig(**CONFIG), out, workers=2, progress=None, plot=HAVE_MPL)
    return out, res


class Counting:
    """A runner that counts (and can sabotage) the runs it is given, in this process."""

    def __init__(self, fail_seed=None, interrupt_after=None):
        self.calls = []
        self.fail_seed = fail_seed
        self.interrupt_after = interrupt_after

    def __call__(self, spec):
        if self.interrupt_after is not None and len(self.calls) >= self.interrupt_after:
            raise KeyboardInterrupt()
        self.calls.append(spec.key)
        return bench.run_one(spec)


def small(trials=2, **kw):
    return BenchConfig(["kink"], ["ao-rrt"], trials=trials, iterations=kw.pop("iterations", 50), **kw)


# ---------------------------------------------------------------------------------------------


def test_records_are_complete(local):
    out, res = local
    recs = lines(out / "runs.jsonl")
    assert len(recs) == 8 and len({key(r) for r in recs}) == 8
    assert {key(r) for r in recs} == {(p, pl, s) for p in CONFIG["problems"] for pl in CONFIG["planners"]
                                     for s in (0, 1)}
    assert res.exit_code == 0 and res.ran == 8 and not res.errors
    for r in recs:
        assert r["error"] is None
        assert r["counters"]["iterations"] == 160
        for k in ("nodes", "pruned", "rollout_steps", "physics_time", "wall_time"):
            assert k in r["counters"]
        assert set(r["versions"]) == {"aomj", "mujoco", "numpy", "python"}
        assert r["hostname"] and r["started"] <= r["ended"]
        assert r["budget"] == {"time_limit": None, "iterations": 160}
        assert "goal_bias" in r["settings"] or "grid_size" in r["settings"]
        costs = [h[2] for h in r["history"]]
        assert costs == sorted(costs, reverse=True)
        if r["solved"]:
            assert r["cost"] == costs[-1] and r["time_to_first"] == r["history"][0][0]
            rep = r["replay"]
            assert rep["reached_goal"] and rep["obstacle_contacts"] == 0
            assert rep["cost"] == pytest.approx(r["cost"], rel=1e-9, abs=1e-9)
            traj = aomj.Trajectory.load(out / r["trajectory_file"])
            assert traj.cost == pytest.approx(r["cost"])
        else:
            assert r["cost"] is None and r["replay"] is None and r["history"] == []
    solved = {key(r) for r in recs if r["solved"]}
    assert ("kink", "ao-rrt", 0) in solved and ("kink", "ao-rrt", 1) in solved


def _cost_at(r, it):
    best = math.inf
    for t, i, c in r["history"]:
        if i <= it:
            best = min(best, c)
    return best


def test_summary_matches_records(local):
    out, _ = local
    recs = lines(out / "runs.jsonl")
    with open(out / "summary.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 4
    for row in rows:
        rs = [r for r in recs if (r["problem"], r["planner"]) == (row["problem"], row["planner"])]
        assert int(row["runs"]) == len(rs) == 2 and int(row["errors"]) == 0
        assert row["budget_axis"] == "iterations" and float(row["budget"]) == 160
        assert "solved runs only" in row["cost_stats_over"]
        assert float(row["success_rate"]) == sum(r["solved"] for r in rs) / 2
        assert float(row["mean_iterations"]) == 160
        n_solved = sum(r["solved"] for r in rs)
        assert row["replay_verified"] == f"{n_solved}/{n_solved}"
        for p, frac in (("10", 0.1), ("25", 0.25), ("50", 0.5), ("100", 1.0)):
            assert float(row[f"at_{p}"]) == pytest.approx(160 * frac)
            costs = [c for c in (_cost_at(r, 160 * frac) for r in rs) if math.isfinite(c)]
            assert int(row[f"solved_{p}"]) == len(costs)
            assert float(row[f"success_{p}"]) == len(costs) / 2
            if costs:
                assert float(row[f"median_cost_{p}"]) == pytest.approx(statistics.median(costs))
                assert float(row[f"mean_cost_{p}"]) == pytest.approx(statistics.mean(costs))
            else:
                assert row[f"median_cost_{p}"] == row[f"mean_cost_{p}"] == ""
            if len(costs) == 2:
                assert float(row[f"std_cost_{p}"]) == pytest.approx(statistics.stdev(costs))
            else:
                assert row[f"std_cost_{p}"] == ""
        firsts = [r["time_to_first"] for r in rs if r["solved"]]
        if firsts:
            assert float(row["median_time_to_first"]) == pytest.approx(statistics.median(firsts))
    kink = next(r for r in rows if (r["problem"], r["planner"]) == ("kink", "ao-rrt"))
    assert float(kink["success_100"]) == 1.0 and float(kink["success_10"]) == 0.0


@pytest.mark.skipif(not HAVE_MPL, reason="figures need matplotlib (aomj[bench])")
def test_figures_are_pngs(local):
    out, res = local
    names = ["kink-box.png", "kink.png", "pendulum-box.png", "pendulum.png"]
    assert sorted(p.name for p in res.figures) == names
    for name in names:
        data = (out / name).read_bytes()
        assert data[:8] == PNG and len(data) > 5000
    assert not list(out.glob(".*.tmp"))  # atomic writes leave no temporaries


def test_dask_gives_the_same_records(local, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        res = run_bench(BenchConfig(**CONFIG), tmp_path / "dask", scheduler=cluster.scheduler_address,
                        plot=False, progress=None)
        # progress comes back from the workers as Dask events
        specs = bench.validate(BenchConfig(["kink"], ["ao-rrt"], trials=2, iterations=40))[0]
        with distributed.Client(cluster.scheduler_address) as client:
            msgs = []
            recs = [r for r in bench.execute_dask(specs, client, on_message=msgs.append, tick=0.2) if r]
    assert sorted(m["key"][2] for m in msgs if m["kind"] == "start") == [0, 1]
    assert [r["seed"] for r in recs] == [0, 1] and all(r["error"] is None for r in recs)
    assert res.exit_code == 0
    assert [(r["problem"], r["planner"]) for r in res.rows] == [(p, pl) for p in CONFIG["problems"]
                                                                for pl in CONFIG["planners"]]
    ref = {key(r): r for r in lines(local[0] / "runs.jsonl")}
    got = {key(r): r for r in lines(tmp_path / "dask" / "runs.jsonl")}
    assert set(got) == set(ref)
    for k, r in got.items():
        a = ref[k]
        assert (r["solved"], r["cost"], r["counters"]["iterations"], r["counters"]["nodes"]) == \
               (a["solved"], a["cost"], a["counters"]["iterations"], a["counters"]["nodes"]), k
        assert [h[1:] for h in r["history"]] == [h[1:] for h in a["history"]], k
        assert r["replay"] == a["replay"] and r["settings"] == a["settings"]


def test_resume_skips_finished_runs(tmp_path):
    out = tmp_path / "b"
    first = Counting()
    res = run_bench(small(), out, workers=0, runner=first, plot=False, progress=None)
    assert len(first.calls) == 2 and res.ran == 2
    before = lines(out / "runs.jsonl")
    again = Counting()
    res = run_bench(small(), out, workers=0, runner=again, plot=False, progress=None)
    assert again.calls == [] and res.skipped == 2 and res.exit_code == 0
    assert lines(out / "runs.jsonl") == before  # untouched: same start timestamps
    more = Counting()
    run_bench(small(trials=3), out, workers=0, runner=more, plot=False, progress=None)
    assert more.calls == [("kink", "ao-rrt", 2)]
    assert [r["seed"] for r in lines(out / "runs.jsonl")] == [0, 1, 2]


def test_resume_refuses_runs_of_an_edited_problem(tmp_path):
    models = Path(__file__).resolve().parent.parent / "models"
    spec = tmp_path / "p" / "kink.toml"
    spec.parent.mkdir()
    (tmp_path / "p" / "kink.xml").write_bytes((models / "kink.xml").read_bytes())
    spec.write_text((models / "kink.toml").read_text())
    cfg = BenchConfig([str(spec)], ["ao-est"], trials=1, iterations=40)
    out = tmp_path / "b"
    run_bench(cfg, out, workers=0, plot=False, progress=None)
    rec = lines(out / "runs.jsonl")[0]
    assert rec["problem_digest"] == aomj.load_problem(spec).digest
    # the same problem: resumed, nothing rerun
    assert run_bench(cfg, out, workers=0, runner=Counting(), plot=False, progress=None).skipped == 1
    spec.write_text(spec.read_text() + "\n[planners.m-rrt]\ngoal_bias = 0.2\n")
    redo = Counting()
    with pytest.raises(AomjError, match="another version of that problem"):
        run_bench(cfg, out, workers=0, runner=redo, plot=False, progress=None)
    assert redo.calls == []


def test_resume_with_a_cut_off_last_line(tmp_path):
    out = tmp_path / "b"
    run_bench(small(trials=3), out, workers=0, plot=False, progress=None)
    path = out / "runs.jsonl"
    text = path.read_text().splitlines(keepends=True)
    lost = json.loads(text[-1])
    path.write_text("".join(text[:-1]) + text[-1][: len(text[-1]) // 2])  # killed mid-write
    assert len(RunLog(path).read()) == 2
    redo = Counting()
    res = run_bench(small(trials=3), out, workers=0, runner=redo, plot=False, progress=None)
    assert redo.calls == [key(lost)] and res.exit_code == 0
    recs = lines(path)  # every line parses: the fragment is gone
    assert sorted(key(r) for r in recs) == [("kink", "ao-rrt", s) for s in range(3)]
    redone = next(r for r in recs if key(r) == key(lost))
    assert redone["counters"]["nodes"] == lost["counters"]["nodes"] and redone["started"] != lost["started"]
    assert [h[1:] for h in redone["history"]] == [h[1:] for h in lost["history"]]


def test_damaged_middle_line_is_an_error(tmp_path):
    out = tmp_path / "b"
    run_bench(small(), out, workers=0, plot=False, progress=None)
    path = out / "runs.jsonl"
    ls = path.read_text().splitlines(keepends=True)
    path.write_text("{garbage\n" + "".join(ls))
    with pytest.raises(AomjError, match="runs.jsonl:1"):
        run_bench(small(), out, workers=0, plot=False, progress=None)


def test_failing_run_is_recorded_and_retried(tmp_path, monkeypatch, capsys):
    real_plan = aomj.plan

    def plan(problem, planner, **kw):
        if kw.get("seed") == 1:
            raise RuntimeError("boom in the planner")
        return real_plan(problem, planner, **kw)

    monkeypatch.setattr(aomj, "plan", plan)
    out = tmp_path / "b"
    argv = ["bench", "--problems", "kink", "--planners", "ao-rrt", "--trials", "2", "--iterations", "50",
            "--out", str(out), "--workers", "0", "--no-plot"]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert "FAILED kink ao-rrt seed 1: RuntimeError: boom in the planner" in err
    recs = lines(out / "runs.jsonl")
    bad = next(r for r in recs if r["seed"] == 1)
    assert bad["error"]["type"] == "RuntimeError" and bad["error"]["message"] == "boom in the planner"
    assert "Traceback" in bad["error"]["traceback"] and "boom in the planner" in bad["error"]["traceback"]
    assert not bad["solved"]
    with open(out / "summary.csv") as f:
        row = next(csv.DictReader(f))
    assert row["runs"] == "1" and row["errors"] == "1"
    # fixed: the rerun retries only the failed run, and then all is well
    monkeypatch.setattr(aomj, "plan", real_plan)
    assert main(argv) == 0
    cur = bench.load_records(out)
    assert sorted(r["seed"] for r in cur) == [0, 1] and all(r["error"] is None for r in cur)
    assert len(lines(out / "runs.jsonl")) == 3  # the failure stays on file


def test_interrupt_keeps_finished_runs(tmp_path):
    out = tmp_path / "b"
    stop = Counting(interrupt_after=1)
    res = run_bench(small(trials=3), out, workers=0, runner=stop, plot=False, progress=None)
    assert res.interrupted and res.exit_code == 130
    assert [r["seed"] for r in lines(out / "runs.jsonl")] == [0]
    rest = Counting()
    res = run_bench(small(trials=3), out, workers=0, runner=rest, plot=False, progress=None)
    assert rest.calls == [("kink", "ao-rrt", 1), ("kink", "ao-rrt", 2)] and res.exit_code == 0


def test_changed_budget_in_same_dir_is_refused(tmp_path):
    out = tmp_path / "b"
    run_bench(small(), out, workers=0, plot=False, progress=None)
    with pytest.raises(AomjError, match="new --out"):
        run_bench(small(iterations=60), out, workers=0, plot=False, progress=None)


def test_bad_names_list_the_valid_ones(tmp_path):
    with pytest.raises(AomjError, match="valid: .*kink"):
        bench.validate(BenchConfig(["kink", "nope"], ["ao-rrt"], iterations=10))
    with pytest.raises(PlannerError, match="valid: .*ao-rrt"):
        bench.validate(BenchConfig(["kink"], ["ao-rrt", "nope"], iterations=10))
    with pytest.raises(SettingsError, match="valid: .*goal_bias"):
        bench.validate(BenchConfig(["kink"], ["ao-rrt"], iterations=10, settings={"ao-rrt": {"bogus": "1"}}))
    with pytest.raises(SettingsError, match="ao-est"):
        bench.validate(BenchConfig(["kink"], ["ao-rrt", "ao-est"], iterations=10,
                                   settings={"*": {"cost_weight": "2"}}))
    with pytest.raises(PlannerError, match="budget"):
        bench.validate(BenchConfig(["kink"], ["ao-rrt"]))
    with pytest.raises(SettingsError, match="not benchmarked"):
        bench.parse_sets(["ao-est:goal_bias=0.2"], ["ao-rrt"])
    assert bench.parse_sets(["ao-rrt:goal_bias=0.2", "prune=false"], ["ao-rrt"]) == \
        {"ao-rrt": {"goal_bias": "0.2"}, "*": {"prune": "false"}}
    # nothing ran, nothing was written
    assert not (tmp_path / "x").exists()


def test_cli_bad_input_exits_2(tmp_path, capsys):
    out = tmp_path / "x"
    assert main(["bench", "--problems", "kink", "--planners", "nope", "--iterations", "5",
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown planner 'nope'" in err[0] and "ao-rrt" in err[0]
    assert main(["bench", "--problems", "kink", "--planners", "ao-rrt", "--out", str(out)]) == 2
    assert not out.exists()


def test_cli_end_to_end(tmp_path, capsys):
    out = tmp_path / "cli"
    argv = ["bench", "--problems", "kink", "--planners", "ao-rrt", "--trials", "1", "--iterations", "300",
            "--out", str(out), "--workers", "0", "--set", "ao-rrt:goal_bias=0.2", "--log-time"]
    if not HAVE_MPL:
        argv.append("--no-plot")
    assert main(argv) == 0
    cap = capsys.readouterr()
    table = cap.out.splitlines()
    assert table[0].split()[:3] == ["problem", "planner", "success"]
    assert table[1].split()[:3] == ["kink", "ao-rrt", "1/1"]
    assert "1/1 runs" in cap.err  # plain progress lines when stderr is not a terminal
    rec = lines(out / "runs.jsonl")[0]
    assert rec["overrides"] == {"goal_bias": "0.2"} and rec["settings"]["goal_bias"] == 0.2
    assert (out / "summary.csv").exists()
    if HAVE_MPL:
        assert (out / "kink.png").read_bytes()[:8] == PNG


def test_optional_extras_missing(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "matplotlib", None)
    with pytest.raises(AomjError, match=r"pip install aomj\[bench\]"):
        bench.require_matplotlib()
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(AomjError, match=r"pip install aomj\[cluster\]"):
        bench.dask_client("tcp://127.0.0.1:1")


# --------------------------------------------------------------------------------------------
# OMPL's benchmark database, --report-only, --json, --debug, configuration order


OMPL_EXPERIMENT_COLUMNS = ["id", "name", "totaltime", "timelimit", "memorylimit", "runcount", "version",
                           "hostname", "cpuinfo", "date", "seed", "setup"]


def _table(conn, name):
    cur = conn.execute(f"SELECT * FROM {name}")
    cols = [d[0] for d in cur.description]
    return cols, [dict(zip(cols, row)) for row in cur.fetchall()]


def test_ompl_database_matches_the_records(local, tmp_path, capsys):
    """`--report-only --db`: OMPL's benchmark database of the folder's runs, read back with
    sqlite3 and checked against runs.jsonl; nothing is rerun."""
    import shutil
    import sqlite3

    out = tmp_path / "b"
    shutil.copytree(local[0], out)
    before = (out / "runs.jsonl").read_bytes()
    db = tmp_path / "ompl.db"
    assert main(["bench", "--out", str(out), "--report-only", "--db", str(db), "--no-plot", "--quiet"]) == 0
    assert (out / "runs.jsonl").read_bytes() == before
    assert str(db) in capsys.readouterr().out
    recs = {key(r): r for r in lines(out / "runs.jsonl")}
    conn = sqlite3.connect(db)
    cols, exps = _table(conn, "experiments")
    assert cols == OMPL_EXPERIMENT_COLUMNS  # Planner Arena reads the 12 columns of OMPL's script
    assert [e["name"] for e in exps] == ["kink", "pendulum"]
    for e in exps:
        assert e["version"] == f"aomj {aomj.__version__}" and e["runcount"] == 2 and e["seed"] == 0
        assert e["timelimit"] is None and "iteration limit = 160" in e["setup"] and e["totaltime"] > 0
    _, enums = _table(conn, "enums")
    assert [(x["name"], x["value"]) for x in enums] == [("status", i) for i in range(10)]
    assert enums[6]["description"] == "Exact solution" and enums[4]["description"] == "Timeout"
    _, configs = _table(conn, "plannerConfigs")
    assert {c["name"] for c in configs} == {"control_ao-rrt", "control_ao-est"}
    cols, runs = _table(conn, "runs")
    assert cols[:3] == ["id", "experimentid", "plannerid"]
    for prop in ("time", "status", "solved", "best_cost", "graph_states", "graph_motions", "iterations",
                 "correct_solution", "time_to_first_solution"):
        assert prop in cols
    exp_name = {e["id"]: e["name"] for e in exps}
    cfg = {c["id"]: c for c in configs}
    assert len(runs) == len(recs) == 8
    by_key = {}
    for row in runs:
        k = (exp_name[row["experimentid"]], cfg[row["plannerid"]]["name"].removeprefix("control_"), row["seed"])
        r = by_key[k] = recs[k]
        assert row["solved"] == int(r["solved"]) and row["status"] == (6 if r["solved"] else 4)
        assert row["best_cost"] == r["cost"] and row["time_to_first_solution"] == r["time_to_first"]
        assert row["iterations"] == r["counters"]["iterations"] == 160
        assert row["graph_states"] == r["counters"]["nodes"] and row["time"] == r["counters"]["wall_time"]
        assert row["correct_solution"] == (1 if r["solved"] else None)
        settings = cfg[row["plannerid"]]["settings"]
        assert all(f"{n} = {v}\n;" in settings for n, v in r["settings"].items())
    assert set(by_key) == set(recs)
    _, prog = _table(conn, "progress")
    for row in runs:
        k = (exp_name[row["experimentid"]], cfg[row["plannerid"]]["name"].removeprefix("control_"), row["seed"])
        r, mine = recs[k], sorted((p for p in prog if p["runid"] == row["id"]), key=lambda p: p["time"])
        assert len(mine) >= 100 and mine[-1]["time"] <= r["counters"]["wall_time"] + 1e-9
        at = {p["time"]: p for p in mine}
        for t, it, c in r["history"]:  # every improvement, exactly
            assert at[t]["best_cost"] == c and at[t]["iterations"] == it
        for p in mine:  # between them the best cost so far, NULL before the first solution
            best = min((c for t, _, c in r["history"] if t <= p["time"]), default=None)
            assert p["best_cost"] == best
        if r["solved"]:
            assert mine[-1]["best_cost"] == r["cost"]
    conn.close()


def test_json_prints_one_object(tmp_path, capsys):
    out = tmp_path / "j"
    argv = ["bench", "--problems", "kink", "--planners", "ao-rrt", "--trials", "2", "--iterations", "130",
            "--out", str(out), "--workers", "0", "--no-plot", "--json"]
    assert main(argv) == 0
    cap = capsys.readouterr()
    obj = json.loads(cap.out)  # the whole of stdout
    assert obj["exit_code"] == 0 and obj["total"] == obj["ran"] == 2 and obj["skipped"] == 0
    recs = lines(out / "runs.jsonl")
    assert obj["outcomes"] == {"solved": sum(r["solved"] for r in recs), "unsolved": sum(not r["solved"] for r in recs),
                               "failed": 0, "not_run": 0}
    assert set(obj["files"]) == {str(out / "runs.jsonl"), str(out / "summary.csv")}
    with open(out / "summary.csv") as f:
        row = next(csv.DictReader(f))
    (got,) = obj["rows"]
    assert (got["problem"], got["planner"], got["runs"]) == ("kink", "ao-rrt", 2)
    assert got["success_rate"] == float(row["success_rate"]) and got["median_cost_100"] == float(row["median_cost_100"])
    assert got["median_cost_10"] is None and row["median_cost_10"] == ""  # NaN in the CSV is null here
    assert main([*argv, "--report-only"]) == 0  # --report-only prints the same kind of object
    again = json.loads(capsys.readouterr().out)
    assert again["ran"] == 0 and again["rows"] == obj["rows"]


def test_debug_shows_tracebacks(tmp_path, monkeypatch, capsys):
    real_plan = aomj.plan

    def plan(problem, planner, **kw):
        raise RuntimeError("boom in the planner")

    argv = ["bench", "--problems", "kink", "--planners", "ao-rrt", "--trials", "1", "--iterations", "20",
            "--out", str(tmp_path / "d"), "--workers", "0", "--no-plot", "--quiet"]
    monkeypatch.setattr(aomj, "plan", plan)
    assert main(argv) == 1
    assert "Traceback" not in capsys.readouterr().err
    assert main([*argv, "--debug"]) == 1
    err = capsys.readouterr().err
    assert "Traceback (most recent call last)" in err and "RuntimeError: boom in the planner" in err
    monkeypatch.setattr(aomj, "plan", real_plan)
    with pytest.raises(PlannerError, match="unknown planner"):  # a bad-input error, raised as it is
        main(["bench", "--problems", "kink", "--planners", "nope", "--iterations", "5", "--out",
              str(tmp_path / "x"), "--debug"])
    assert main(["bench", "--out", str(tmp_path / "x")]) == 2
    assert "give --problems and --planners" in capsys.readouterr().err


def test_summary_in_the_order_of_the_configuration(tmp_path):
    """Rows (and records) follow the configuration, not the order in which runs finished or
    were first written to runs.jsonl."""
    out = tmp_path / "o"
    run_bench(BenchConfig(["pendulum"], ["ao-rrt"], trials=1, iterations=20), out, workers=0, plot=False,
              progress=None)
    run_bench(BenchConfig(["kink"], ["ao-est", "ao-rrt"], trials=1, iterations=20), out, workers=0, plot=False,
              progress=None)
    res = run_bench(BenchConfig(["kink", "pendulum"], ["ao-est", "ao-rrt"], trials=1, iterations=20), out,
                    workers=0, plot=False, progress=None, runner=Counting())
    assert [key(r) for r in lines(out / "runs.jsonl")][0][0] == "pendulum"
    order = [("kink", "ao-est"), ("kink", "ao-rrt"), ("pendulum", "ao-est"), ("pendulum", "ao-rrt")]
    assert [(r["problem"], r["planner"]) for r in res.rows] == order
    assert [(r["problem"], r["planner"]) for r in res.records] == order
    with open(out / "summary.csv") as f:
        assert [(r["problem"], r["planner"]) for r in csv.DictReader(f)] == order
    scrambled = list(reversed(lines(out / "runs.jsonl")))
    assert [(r["problem"], r["planner"]) for r in bench.summarize(scrambled, ["kink", "pendulum"],
                                                                   ["ao-est", "ao-rrt"])] == order
