"""Statistics over run records: the best cost of a run at a point of its budget, and one
summary row per (problem, planner) as written to ``summary.csv``.

The cost of a run at a checkpoint (10%, 25%, 50%, 100% of the budget, on the budget's axis:
seconds for a time budget, iterations for an iteration-only budget) is its best cost by then.
Runs without a solution by then count in the success rate and are left out of the cost
statistics (the ``cost_stats_over`` column says so). Runs that raised are counted in
``errors`` and left out of everything else.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from aomj.bench.worker import Record
from aomj.fileio import atomic_write_text

__all__ = ["CHECKPOINTS", "budget_axis", "checkpoint_cost", "checkpoint_label", "cost_at", "cost_matrix", "final_cost",
           "first_solution_time", "in_order", "summarize", "summary_columns", "verified",
           "write_summary_csv"]

CHECKPOINTS = (0.10, 0.25, 0.50, 1.00)


def budget_axis(budget: dict[str, Any]) -> tuple[str, float]:
    """("time", seconds) for a time budget, else ("iterations", n)."""
    if budget.get("time_limit") is not None:
        return "time", float(budget["time_limit"])
    return "iterations", float(budget["iterations"])


def checkpoint_label(f: float) -> str:
    """A checkpoint's percentage, as in the summary's column names ("10", ..., "100")."""
    return f"{round(f * 100):d}"


def cost_at(rec: Record, x: float, axis: str) -> float:
    """A run's best cost by ``x`` seconds (axis "time") or iterations; inf before its first."""
    col = 0 if axis == "time" else 1
    c = math.inf
    for h in rec.get("history") or []:
        if h[col] <= x:
            c = min(c, h[2])
    return c


def final_cost(rec: Record) -> float:
    """A run's best cost at the end of its budget (inf if unsolved)."""
    return float(rec["cost"]) if rec.get("solved") and rec.get("cost") is not None else math.inf


def checkpoint_cost(rec: Record, f: float, axis: str, budget: float) -> float:
    """A run's best cost at checkpoint ``f`` of its budget (the final cost at 100%)."""
    return final_cost(rec) if f == 1.0 else cost_at(rec, f * budget, axis)


def first_solution_time(rec: Record) -> float | None:
    """Seconds to a solved run's first solution (None if unsolved)."""
    if not rec.get("solved") or not rec.get("history"):
        return None
    t = rec.get("time_to_first")
    return float(t) if t is not None else float(rec["history"][0][0])


def cost_matrix(recs: Sequence[Record], grid: np.ndarray, axis: str) -> np.ndarray:
    """(runs, len(grid)) best cost of each run at each grid point (inf before its first)."""
    col = 0 if axis == "time" else 1
    out = np.full((len(recs), len(grid)), np.inf)
    for i, r in enumerate(recs):
        for h in r.get("history") or []:
            out[i, grid >= h[col]] = np.minimum(out[i, grid >= h[col]], h[2])
    return out


def _stats(v: Sequence[float]) -> tuple[float, float, float]:
    a = np.asarray(v, float)
    if len(a) == 0:
        return math.nan, math.nan, math.nan
    return float(np.median(a)), float(np.mean(a)), float(np.std(a, ddof=1)) if len(a) > 1 else math.nan


def summary_columns() -> list[str]:
    """The columns of ``summary.csv``, in order."""
    cols = ["problem", "planner", "runs", "errors", "success_rate", "budget_axis", "budget",
            "cost_stats_over"]
    for f in CHECKPOINTS:
        p = checkpoint_label(f)
        cols += [f"at_{p}", f"solved_{p}", f"success_{p}", f"median_cost_{p}", f"mean_cost_{p}",
                 f"std_cost_{p}"]
    cols += ["median_time_to_first", "median_iterations_to_first", "mean_iterations", "mean_wall_time",
             "replay_verified"]
    return cols


def in_order(names: Iterable[str], order: Sequence[str]) -> list[str]:
    """``names`` (each once) with those in ``order`` first, in that order, then the others in
    their first-seen order."""
    seen = list(dict.fromkeys(names))
    rank = {n: i for i, n in enumerate(order)}
    return sorted(seen, key=lambda n: (rank.get(n, len(rank)), seen.index(n)))


def summarize(records: Iterable[Record], problems: Sequence[str] = (),
              planners: Sequence[str] = ()) -> list[dict[str, Any]]:
    """One row per (problem, planner): problems in the order of ``problems`` and within each
    the planners in the order of ``planners`` (the configuration's), any others after them in
    the order first seen. See the module docstring for the statistics."""
    groups: dict[tuple[str, str], list[Record]] = {}
    for r in records:
        groups.setdefault((r["problem"], r["planner"]), []).append(r)
    pl_order = in_order((pl for _, pl in groups), planners)
    keys = []
    for prob in in_order((p for p, _ in groups), problems):
        keys += [(prob, pl) for pl in pl_order if (prob, pl) in groups]
    rows = []
    for prob, pl in keys:
        recs = groups[(prob, pl)]
        ok = [r for r in recs if r.get("error") is None]
        errors = len(recs) - len(ok)
        budget = (ok or recs)[0]["budget"]
        axis, b = budget_axis(budget)
        n = len(ok)
        row: dict[str, Any] = {"problem": prob, "planner": pl, "runs": n, "errors": errors,
                               "success_rate": (sum(bool(r["solved"]) for r in ok) / n) if n else math.nan,
                               "budget_axis": axis, "budget": b,
                               "cost_stats_over": "solved runs only (unsolved excluded, counted in success)"}
        for f in CHECKPOINTS:
            p = checkpoint_label(f)
            costs = [checkpoint_cost(r, f, axis, b) for r in ok]
            solved = [c for c in costs if math.isfinite(c)]
            med, mean, std = _stats(solved)
            row.update({f"at_{p}": f * b, f"solved_{p}": len(solved),
                        f"success_{p}": len(solved) / n if n else math.nan,
                        f"median_cost_{p}": med, f"mean_cost_{p}": mean, f"std_cost_{p}": std})
        firsts = [r for r in ok if r.get("solved") and r.get("history")]
        row["median_time_to_first"] = _stats([first_solution_time(r) or 0.0 for r in firsts])[0]
        row["median_iterations_to_first"] = _stats([r["history"][0][1] for r in firsts])[0]
        row["mean_iterations"] = _stats([r["counters"]["iterations"] for r in ok])[1]
        row["mean_wall_time"] = _stats([r["counters"]["wall_time"] for r in ok])[1]
        row["replay_verified"] = (f"{sum(verified(r) for r in ok if r.get('solved'))}/"
                                  f"{sum(bool(r.get('solved')) for r in ok)}")
        rows.append(row)
    return rows


def verified(r: Record) -> bool:
    """A solved run's replay through plain mj_step reached the goal, touched no obstacle and
    cost what the planner said (1e-6 relative)."""
    from aomj.trajectory import report_verified

    rep = r.get("replay")
    return isinstance(rep, dict) and bool(rep) and report_verified(rep)


def _csv_value(v: Any) -> Any:
    if isinstance(v, float):
        return "" if not math.isfinite(v) else repr(v)
    return v


def write_summary_csv(rows: Sequence[dict[str, Any]], path: str | Path) -> Path:
    """Write the summary rows as CSV, atomically (undefined statistics are empty cells)."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=summary_columns(), lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: _csv_value(v) for k, v in r.items()})
    return atomic_write_text(path, buf.getvalue())
