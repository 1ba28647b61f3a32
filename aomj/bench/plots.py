"""Figures of a bench folder's runs: per problem, the paper's cost-vs-time figure
(:func:`plot_problem`, ``<problem>.png``) and box plots of the cost at the checkpoints and of
the time to the first solution (:func:`plot_boxes`, ``<problem>-box.png``). Written atomically;
matplotlib (``pip install aomj[bench]``) is imported only here, and only when drawing."""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from aomj.bench.config import dedupe
from aomj.bench.stats import (CHECKPOINTS, budget_axis, checkpoint_cost, checkpoint_label, cost_matrix,
                              first_solution_time)
from aomj.bench.worker import Record
from aomj.errors import AomjError
from aomj.fileio import atomic_write_bytes

__all__ = ["plain_log_ticks", "plot_boxes", "plot_curves", "plot_problem", "require_matplotlib", "save_figure",
           "time_grid"]


def require_matplotlib() -> Any:
    """matplotlib.pyplot with the Agg backend, or AomjError saying how to install it."""
    try:
        import matplotlib
    except ImportError:
        raise AomjError("figures need matplotlib: pip install aomj[bench] (or pass --no-plot)") from None
    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig: Any, path: str | Path, dpi: int = 110) -> Path:
    """Save a matplotlib figure as PNG, atomically, and close it."""
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return atomic_write_bytes(path, buf.getvalue())


def time_grid(axis: str, budget: float, log: bool, recs: Sequence[Record] = (), n: int = 200) -> np.ndarray:
    """Sample points on the budget axis: linear over (0, budget], or log-spaced from just
    before the earliest improvement."""
    if log:
        col = 0 if axis == "time" else 1
        firsts = [h[col] for r in recs for h in (r.get("history") or [])[:1] if h[col] > 0]
        lo = min(firsts) * 0.8 if firsts else budget / 1000
        lo = min(max(lo, budget / 1e5), budget / 10)
        return np.geomspace(lo, budget, n)
    return np.linspace(0, budget, n + 1)[1:]


def plot_curves(ax: Any, ax_frac: Any, recs: Sequence[Record], grid: np.ndarray, axis: str, label: str,
                color: Any = None, min_solved: float = 0.5, band_alpha: float = 0.18) -> None:
    """Mean best cost over the solved runs with a ±1 std band: solid where at least
    ``min_solved`` of the runs have a solution, dotted (no band) where fewer do; the solved
    fraction on ``ax_frac`` (if given)."""
    m = cost_matrix(recs, grid, axis)
    fin = np.isfinite(m)
    frac = fin.mean(axis=0) if len(recs) else np.zeros(len(grid))
    cnt = fin.sum(axis=0)
    vals = np.where(fin, m, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = vals.sum(axis=0) / cnt
        var = (np.where(fin, (m - mean) ** 2, 0.0)).sum(axis=0) / np.maximum(cnt - 1, 1)
    std = np.sqrt(var)
    show = frac >= min_solved
    some = (cnt > 0) & ~show
    # the dotted part runs up to the first solid point so the line has no gap
    some_ext = some | (show & np.concatenate([[False], some[:-1]]))
    (line,) = ax.plot(grid, np.where(show, mean, np.nan), label=label, color=color, lw=1.8)
    ax.plot(grid, np.where(some_ext, mean, np.nan), color=line.get_color(), lw=1.0, ls=":")
    ax.fill_between(grid, np.where(show, mean - std, np.nan), np.where(show, mean + std, np.nan),
                    color=line.get_color(), alpha=band_alpha, lw=0)
    if ax_frac is not None:
        ax_frac.plot(grid, frac, color=line.get_color(), lw=1.5, label=label)


def plain_log_ticks(ax: Any) -> None:
    """Label a log x axis 0.1, 0.2, 0.5, 1, 2, ... (no crowded minor labels)."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    ax.xaxis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.xaxis.set_minor_formatter(NullFormatter())


def plot_problem(records: Sequence[Record], problem: str, path: str | Path, *, cost_label: str | None = None,
                 log_time: bool = False, title: str | None = None, planner_order: Sequence[str] = ()) -> Path:
    """The paper's benchmark figure for one problem: mean best cost vs time per planner, ±1 std
    band over the solved runs, solid where at least half the runs have a solution (dotted where
    fewer do); below it the fraction of runs solved. Planners are drawn (and coloured) in
    ``planner_order``, then in the order of the records."""
    plt = require_matplotlib()
    recs, order, by_pl = _planner_groups(records, problem, planner_order)
    axis, b = budget_axis(recs[0]["budget"])
    grid = time_grid(axis, b, log_time, recs)
    fig, (ax, axf) = plt.subplots(2, 1, figsize=(7.2, 5.6), sharex=True,
                                  gridspec_kw={"height_ratios": [3, 1], "hspace": 0.08})
    colors = plt.get_cmap("tab10")
    for i, pl in enumerate(order):
        rs = by_pl.get(pl)
        if rs:
            plot_curves(ax, axf, rs, grid, axis, f"{pl} ({sum(bool(r['solved']) for r in rs)}/{len(rs)} solved)",
                        colors(i % 10))
    n = max(len(rs) for rs in by_pl.values())
    ax.set_title(title or f"{problem}: best cost vs {'time' if axis == 'time' else 'iterations'} "
                          f"(mean of {n} runs; band ±1 std)")
    ax.set_ylabel(f"cost [{cost_label or 'cost'}]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    axf.set_ylabel("solved\nfraction")
    axf.set_ylim(-0.05, 1.05)
    axf.grid(True, alpha=0.3)
    axf.set_xlabel("time [s]" if axis == "time" else "iterations")
    if log_time:
        axf.set_xscale("log")
        plain_log_ticks(axf)
    axf.set_xlim(grid[0], grid[-1])
    ax.text(0.01, 0.02, "mean over solved runs: solid where at least half the runs have a solution, "
                        "dotted where fewer", transform=ax.transAxes,
            fontsize=7, color="0.4")
    return save_figure(fig, path)


def _planner_groups(records: Sequence[Record], problem: str,
                    planner_order: Sequence[str]) -> tuple[list[Record], list[str], dict[str, list[Record]]]:
    """The problem's finished runs, the planners in drawing order (``planner_order``, then the
    records'; a planner's colour is its place in it) and the runs by planner."""
    recs = [r for r in records if r["problem"] == problem and r.get("error") is None]
    if not recs:
        raise AomjError(f"no finished runs of {problem!r} to plot")
    by_pl: dict[str, list[Record]] = {}
    for r in recs:
        by_pl.setdefault(r["planner"], []).append(r)
    return recs, dedupe([*planner_order, *by_pl]), by_pl


def _box_panel(ax: Any, values: list[list[float]], counts: list[int], colors: list[Any], labels: list[str]) -> None:
    """One box per planner over its values, the values themselves as dots, and above each box
    how many of the planner's runs it holds (k/n)."""
    pos = np.arange(1, len(values) + 1)
    filled = [i for i, v in enumerate(values) if v]
    if filled:
        parts = ax.boxplot([values[i] for i in filled], positions=pos[filled], widths=0.55, whis=1.5,
                           patch_artist=True, showfliers=False, medianprops={"color": "black"})
        for box, i in zip(parts["boxes"], filled):
            box.set_facecolor(colors[i])
            box.set_alpha(0.35)
    for i, v in enumerate(values):
        if v:  # evenly spread dots: the same figure for the same runs
            off = np.linspace(-0.12, 0.12, len(v)) if len(v) > 1 else np.zeros(1)
            ax.plot(pos[i] + off, v, "o", ms=3, color=colors[i], alpha=0.8)
    ax.set_xticks(pos)
    ax.set_xticklabels(labels, rotation=30, ha="right", fontsize=8)
    ax.set_xlim(0.4, len(values) + 0.6)
    ax.grid(True, axis="y", alpha=0.3)
    for i, (v, n) in enumerate(zip(values, counts)):
        ax.text(pos[i], 1.0, f"{len(v)}/{n}", transform=ax.get_xaxis_transform(), ha="center", va="bottom",
                fontsize=7, color="0.3")


def plot_boxes(records: Sequence[Record], problem: str, path: str | Path, *, cost_label: str | None = None,
               title: str | None = None, planner_order: Sequence[str] = ()) -> Path:
    """Box plots for one problem: per planner, the best cost of the solved runs at each
    checkpoint (10%, 25%, 50%, 100% of the budget), then the seconds to their first solution;
    each box holds only the runs solved by then (k/n above it), the runs themselves drawn as
    dots. Planners are drawn (and coloured) as in :func:`plot_problem`."""
    plt = require_matplotlib()
    recs, full, by_pl = _planner_groups(records, problem, planner_order)
    order = [pl for pl in full if pl in by_pl]
    axis, b = budget_axis(recs[0]["budget"])
    cmap = plt.get_cmap("tab10")
    colors = [cmap(full.index(pl) % 10) for pl in order]
    n = len(CHECKPOINTS) + 1
    fig, axes = plt.subplots(1, n, figsize=(2.3 * n + 0.6, 3.6), constrained_layout=True)
    counts = [len(by_pl[pl]) for pl in order]
    unit = "s" if axis == "time" else "it"
    for ax, f in zip(axes, CHECKPOINTS):
        vals = [[c for c in (checkpoint_cost(r, f, axis, b) for r in by_pl[pl]) if np.isfinite(c)] for pl in order]
        _box_panel(ax, vals, counts, colors, order)
        ax.set_title(f"cost at {checkpoint_label(f)}% ({f * b:g} {unit})", fontsize=9, pad=12)
    axes[0].set_ylabel(f"cost [{cost_label or 'cost'}]")
    firsts = [[t for t in (first_solution_time(r) for r in by_pl[pl]) if t is not None] for pl in order]
    _box_panel(axes[-1], firsts, counts, colors, order)
    axes[-1].set_title("time to first solution", fontsize=9, pad=12)
    axes[-1].set_ylabel("time [s]")
    fig.suptitle(title or f"{problem}: solved runs only (k/n: solved by then of all runs)", fontsize=10)
    return save_figure(fig, path)
