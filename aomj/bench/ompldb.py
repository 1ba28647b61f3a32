"""A bench folder's runs as OMPL's benchmark database: the SQLite file that OMPL's
``ompl_benchmark_statistics.py`` writes from its benchmark logs and Planner Arena
(plannerarena.org) reads, so aomj's planners can be compared beside OMPL's.

The tables, as OMPL makes them:

- ``experiments``: one row per problem (and budget): ``name`` (the problem), ``totaltime``
  (seconds from the first run's start to the last one's end), ``timelimit`` (seconds per run;
  NULL for an iteration-only budget), ``memorylimit`` (NULL: none), ``runcount`` (runs per
  planner), ``version`` ("aomj X.Y.Z"), ``hostname``, ``cpuinfo`` (NULL), ``date`` (the first
  run's start), ``seed`` (the lowest run seed) and ``setup`` (the problem, its digest, the
  budget and the library versions, as text).
- ``plannerConfigs``: one row per planner and settings: ``name`` as OMPL names control-space
  planners (``control_<planner>``; Planner Arena drops the prefix) and ``settings``, every setting
  as ``name = value`` in OMPL's log form.
- ``runs``: one row per run, ``experimentid`` and ``plannerid`` then one column per run property.
  OMPL's log declares a property as ``name TYPE`` and its column is the name with spaces
  turned into underscores: :data:`RUN_PROPERTIES` lists them (OMPL's own ``time``, ``status``,
  ``solved``, ``approximate solution``, ``correct solution``, ``best cost``, ``graph states``,
  ``graph motions``, ``iterations``, then aomj's).
- ``progress``: the best cost over time per run (``runid``, ``time``, ``best_cost``,
  ``iterations``): every improvement, and samples every 1/100 of the budget in between (NULL
  cost before the first solution; iterations are known, so given, only at improvements).
- ``enums``: the values of the ``status`` enum, OMPL's planner statuses.

A run that raised has status "Crash" and no other properties. The file is rewritten as a
whole, atomically.
"""

from __future__ import annotations

import math
import sqlite3
from collections.abc import Callable, Sequence
from datetime import datetime
from pathlib import Path
from typing import Any

from aomj.bench.stats import first_solution_time, in_order, verified
from aomj.bench.worker import Record
from aomj.fileio import atomic_path

__all__ = ["PROGRESS_PROPERTIES", "RUN_PROPERTIES", "STATUS", "column", "progress_rows", "write_ompl_db"]

#: OMPL's planner statuses (``ompl::base::PlannerStatus``), the ``status`` enum in order
STATUS = ("Unknown status", "Invalid start", "Invalid goal", "Unrecognized goal type", "Timeout",
          "Approximate solution", "Exact solution", "Crash", "Abort", "Infeasible")
TIMEOUT, EXACT_SOLUTION, CRASH = 4, 6, 7


def column(prop: str) -> tuple[str, str]:
    """(column name, SQL type) of an OMPL log property ``"name words TYPE"``: the type is the
    last word (ENUM is stored as INTEGER), the column the other words joined by underscores."""
    *words, typ = prop.split()
    return "_".join(words), "INTEGER" if typ == "ENUM" else typ


def _counter(name: str) -> Callable[[Record], Any]:
    return lambda r: (r.get("counters") or {}).get(name)


def _solved_only(fn: Callable[[Record], Any]) -> Callable[[Record], Any]:
    return lambda r: fn(r) if r.get("solved") else None


def _iterations_to_first(r: Record) -> Any:
    return r["history"][0][1] if r.get("history") else None


#: the run properties, as OMPL's log names them, and how each is read from a run's record
RUN_PROPERTIES: list[tuple[str, Callable[[Record], Any]]] = [
    ("time REAL", _counter("wall_time")),
    ("status ENUM", lambda r: EXACT_SOLUTION if r.get("solved") else TIMEOUT),
    ("solved BOOLEAN", lambda r: int(bool(r.get("solved")))),
    ("approximate solution BOOLEAN", lambda r: 0),
    ("correct solution BOOLEAN", _solved_only(lambda r: int(verified(r)))),
    ("best cost REAL", _solved_only(lambda r: r.get("cost"))),
    ("graph states INTEGER", _counter("nodes")),
    ("graph motions INTEGER", lambda r: max(int(r["counters"]["nodes"]) - 1, 0) if r.get("counters") else None),
    ("iterations INTEGER", _counter("iterations")),
    ("seed INTEGER", lambda r: r.get("seed")),
    ("time to first solution REAL", first_solution_time),
    ("iterations to first solution INTEGER", _iterations_to_first),
    ("pruned states INTEGER", _counter("pruned")),
    ("extensions INTEGER", _counter("extensions")),
    ("feasible extensions INTEGER", _counter("feasible")),
    ("rollout steps INTEGER", _counter("rollout_steps")),
    ("physics time REAL", _counter("physics_time")),
]
#: the progress properties, after OMPL's ``time REAL``
PROGRESS_PROPERTIES = ["best cost REAL", "iterations INTEGER"]

_SCHEMA = """
CREATE TABLE experiments
    (id INTEGER PRIMARY KEY AUTOINCREMENT, name VARCHAR(512), totaltime REAL, timelimit REAL,
     memorylimit REAL, runcount INTEGER, version VARCHAR(128), hostname VARCHAR(1024), cpuinfo TEXT,
     date DATETIME, seed INTEGER, setup TEXT);
CREATE TABLE plannerConfigs
    (id INTEGER PRIMARY KEY AUTOINCREMENT, name VARCHAR(512) NOT NULL, settings TEXT);
CREATE TABLE enums
    (name VARCHAR(512), value INTEGER, description TEXT, PRIMARY KEY (name, value));
CREATE TABLE runs
    (id INTEGER PRIMARY KEY AUTOINCREMENT, experimentid INTEGER, plannerid INTEGER{runs},
     FOREIGN KEY (experimentid) REFERENCES experiments(id) ON DELETE CASCADE,
     FOREIGN KEY (plannerid) REFERENCES plannerConfigs(id) ON DELETE CASCADE);
CREATE TABLE progress
    (runid INTEGER, time REAL{progress}, PRIMARY KEY (runid, time),
     FOREIGN KEY (runid) REFERENCES runs(id) ON DELETE CASCADE);
"""


def _columns(props: Sequence[str]) -> str:
    return "".join(", {} {}".format(*column(p)) for p in props)


def _settings_text(settings: dict[str, Any]) -> str:
    """Settings as OMPL's statistics script stores a planner's common properties."""
    return "".join(f"{k} = {settings[k]}\n;" for k in sorted(settings))


def _seconds_between(a: str | None, b: str | None) -> float | None:
    try:
        return (datetime.fromisoformat(str(b)) - datetime.fromisoformat(str(a))).total_seconds()
    except ValueError:
        return None


def progress_rows(rec: Record, samples: int = 100) -> list[tuple[float, float | None, int | None]]:
    """(time, best cost, iterations) of a run: at every improvement, and every 1/``samples`` of
    its budget (of its wall time for an iteration budget) up to its end, with the best cost by
    then (None before the first solution) and no iteration count."""
    hist = [(float(t), float(c), int(i)) for t, i, c in rec.get("history") or []]
    counters = rec.get("counters") or {}
    end = float(counters.get("wall_time") or (hist[-1][0] if hist else 0.0))
    span = rec["budget"].get("time_limit") or end
    rows: dict[float, tuple[float | None, int | None]] = {}
    if span > 0:
        step = span / samples
        k, best, h = 1, None, 0
        while k * step <= end + 1e-12:
            t = round(k * step, 9)
            while h < len(hist) and hist[h][0] <= t:
                best = hist[h][1]
                h += 1
            rows[t] = (best, None)
            k += 1
    for t, c, i in hist:
        rows[t] = (c, i)
    return [(t, c, i) for t, (c, i) in sorted(rows.items())]


def write_ompl_db(records: Sequence[Record], path: str | Path, *, problems: Sequence[str] = (),
                  planners: Sequence[str] = ()) -> dict[str, int]:
    """Write ``records`` (the current record of each run, :func:`aomj.bench.load_records`) as
    OMPL's benchmark database at ``path`` (see the module docstring); problems and planners in
    the order of ``problems`` and ``planners``, then as first seen. Returns the rows per table.

    Raises :class:`aomj.errors.OutputError` if the file cannot be written.
    """
    recs = list(records)
    prob_order = in_order((r["problem"] for r in recs), problems)
    pl_order = in_order((r["planner"] for r in recs), planners)
    rank = {(p, pl): (i, j) for i, p in enumerate(prob_order) for j, pl in enumerate(pl_order)}
    recs.sort(key=lambda r: (rank[(r["problem"], r["planner"])], r["seed"]))
    groups: dict[tuple[str, str], list[Record]] = {}
    for r in recs:
        budget = r.get("budget") or {}
        groups.setdefault((r["problem"], repr(sorted(budget.items()))), []).append(r)
    props = [p for p, _ in RUN_PROPERTIES]
    counts = {"experiments": 0, "plannerConfigs": 0, "runs": 0, "progress": 0, "enums": len(STATUS)}
    with atomic_path(path) as tmp:
        conn = sqlite3.connect(tmp)
        try:
            c = conn.cursor()
            c.executescript(_SCHEMA.format(runs=_columns(props), progress=_columns(PROGRESS_PROPERTIES)))
            c.executemany("INSERT INTO enums VALUES (?, ?, ?)", [("status", i, s) for i, s in enumerate(STATUS)])
            configs: dict[tuple[str, str], int] = {}
            run_cols = ["experimentid", "plannerid", *(column(p)[0] for p in props)]
            insert_run = f"INSERT INTO runs ({', '.join(run_cols)}) VALUES ({', '.join('?' * len(run_cols))})"
            prog_cols = ["runid", "time", *(column(p)[0] for p in PROGRESS_PROPERTIES)]
            insert_prog = f"INSERT INTO progress ({', '.join(prog_cols)}) VALUES ({', '.join('?' * len(prog_cols))})"
            for (prob, _), rs in groups.items():
                c.execute("INSERT INTO experiments VALUES (NULL, ?, ?, ?, NULL, ?, ?, ?, NULL, ?, ?, ?)",
                          _experiment(prob, rs))
                exp_id = c.lastrowid
                counts["experiments"] += 1
                for r in rs:
                    cfg = (f"control_{r['planner']}", _settings_text(r.get("settings") or {}))
                    if cfg not in configs:
                        c.execute("INSERT INTO plannerConfigs VALUES (NULL, ?, ?)", cfg)
                        configs[cfg] = int(c.lastrowid or 0)
                    if r.get("error") is not None:
                        values: list[Any] = [None] * len(props)
                        values[props.index("status ENUM")] = CRASH
                        values[props.index("solved BOOLEAN")] = 0
                        values[props.index("seed INTEGER")] = r.get("seed")
                    else:
                        values = [_finite(fn(r)) for _, fn in RUN_PROPERTIES]
                    c.execute(insert_run, [exp_id, configs[cfg], *values])
                    run_id = c.lastrowid
                    counts["runs"] += 1
                    if r.get("error") is None:
                        prog = progress_rows(r)
                        c.executemany(insert_prog, [(run_id, t, cost, it) for t, cost, it in prog])
                        counts["progress"] += len(prog)
            counts["plannerConfigs"] = len(configs)
            conn.commit()
        finally:
            conn.close()
    return counts


def _finite(v: Any) -> Any:
    return None if isinstance(v, float) and not math.isfinite(v) else v


def _experiment(problem: str, rs: Sequence[Record]) -> tuple[Any, ...]:
    """(name, totaltime, timelimit, runcount, version, hostname, date, seed, setup)."""
    started = sorted(str(r["started"]) for r in rs if r.get("started"))
    ended = sorted(str(r["ended"]) for r in rs if r.get("ended"))
    total = _seconds_between(started[0], ended[-1]) if started and ended else None
    budget = rs[0].get("budget") or {}
    per_planner: dict[str, int] = {}
    for r in rs:
        per_planner[r["planner"]] = per_planner.get(r["planner"], 0) + 1
    vers = next((r["versions"] for r in rs if r.get("versions")), None) or {}
    hosts = ", ".join(sorted({str(r.get("hostname")) for r in rs if r.get("hostname")}))
    args = sorted({str(r.get("problem_arg", problem)) for r in rs})
    digests = sorted({str(r.get("problem_digest")) for r in rs if r.get("problem_digest")})
    parts = [f"{k} = {v}" for k, v in (("time limit", budget.get("time_limit")),
                                        ("iteration limit", budget.get("iterations"))) if v is not None]
    setup = "\n".join([
        f"aomj bench: problem {problem} (given as {', '.join(args)})",
        f"problem digest: {', '.join(digests) or '-'}",
        f"budget per run: {', '.join(parts)}",
        "versions: " + ", ".join(f"{k} {v}" for k, v in vers.items()),
    ]) + "\n"
    return (problem, total, budget.get("time_limit"), max(per_planner.values()),
            f"aomj {vers.get('aomj', '0.0.0')}", hosts, started[0] if started else None,
            min(int(r["seed"]) for r in rs), setup)
