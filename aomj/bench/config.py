"""What a benchmark runs: :class:`BenchConfig` (problems x planners x trials, budget, settings),
checked by :func:`validate` into the list of :class:`RunSpec` before anything runs."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

from aomj.errors import AomjError, PlannerError, SettingsError

__all__ = ["BenchConfig", "ProblemInfo", "RunKey", "RunSpec", "dedupe", "validate"]

#: (problem name, planner, seed): what identifies a run in a bench folder
RunKey = tuple[str, str, int]


@dataclass(frozen=True)
class RunSpec:
    """One benchmark run: everything a worker needs (picklable, no loaded objects).

    ``problem`` is what :func:`aomj.load_problem` gets (bundled name or spec path); ``name`` the
    loaded problem's name, which keys the record. ``trace`` adds periodic progress samples
    ``[seconds, iteration, nodes, best]`` to the record (for time-per-iteration plots).
    """

    problem: str
    name: str
    planner: str
    seed: int
    trial: int
    time_limit: float | None
    iterations: int | None
    overrides: tuple[tuple[str, str], ...] = ()
    trace: bool = False
    #: the loaded problem's digest (spec, model, named functions): a resumed bench refuses to mix
    #: runs of an edited problem with the earlier ones
    digest: str = ""

    @property
    def key(self) -> RunKey:
        return (self.name, self.planner, self.seed)

    @property
    def budget(self) -> dict[str, Any]:
        return {"time_limit": self.time_limit, "iterations": self.iterations}


@dataclass
class BenchConfig:
    """What to run: every problem x planner x trial, seeds ``seed_base + trial``.

    ``settings`` maps a planner name to its setting overrides (values may be strings, parsed
    strictly); the key ``"*"`` applies to every planner. At least one of ``time_limit``
    (seconds) and ``iterations`` is required.
    """

    problems: Sequence[str]
    planners: Sequence[str]
    trials: int = 10
    time_limit: float | None = None
    iterations: int | None = None
    seed_base: int = 0
    settings: dict[str, dict[str, Any]] = field(default_factory=dict)
    trace: bool = False


@dataclass
class ProblemInfo:
    """What the summary and figures need to know about a problem."""

    name: str
    cost: str


def dedupe(items: Iterable[str]) -> list[str]:
    """The items in their first order, each once."""
    out: list[str] = []
    for it in items:
        if it not in out:
            out.append(it)
    return out


def _check_budget(config: BenchConfig) -> None:
    if isinstance(config.trials, bool) or not isinstance(config.trials, int) or config.trials < 1:
        raise AomjError(f"trials must be a positive integer, got {config.trials!r}")
    if isinstance(config.seed_base, bool) or not isinstance(config.seed_base, int) or config.seed_base < 0:
        raise AomjError(f"seed base must be a non-negative integer, got {config.seed_base!r}")
    if config.time_limit is None and config.iterations is None:
        raise PlannerError("give a budget per run: --time SECONDS and/or --iterations N")
    tl = config.time_limit
    if tl is not None and (isinstance(tl, bool) or not isinstance(tl, (int, float))
                           or not math.isfinite(tl) or tl <= 0):
        raise PlannerError(f"time limit must be a positive number of seconds, got {tl!r}")
    it = config.iterations
    if it is not None and (isinstance(it, bool) or not isinstance(it, int) or it <= 0):
        raise PlannerError(f"iterations must be a positive integer, got {it!r}")


def validate(config: BenchConfig) -> tuple[list[RunSpec], dict[str, ProblemInfo]]:
    """Check names, settings and budget before anything runs; the run list in order
    (problems, then planners, then trials, as configured) and the problems by name.

    Raises :class:`AomjError` subclasses naming the valid problems, planners or settings.
    """
    import aomj
    from aomj.settings import make_settings

    problems = dedupe(p.strip() for p in config.problems if p.strip())
    planners = dedupe(p.strip() for p in config.planners if p.strip())
    if not problems:
        raise AomjError(f"no problems given; valid: {', '.join(aomj.bundled_problems())}")
    if not planners:
        raise PlannerError(f"no planners given; valid: {', '.join(p.name for p in aomj.planners())}")
    _check_budget(config)
    loaded: dict[str, tuple[str, aomj.Problem]] = {}  # by problem name: (the argument, the problem)
    for arg in problems:
        p = aomj.load_problem(arg)  # UnknownNameError lists the bundled problems
        if p.name in loaded:
            raise AomjError(f"two problems named {p.name!r} ({loaded[p.name][0]!r} and {arg!r})")
        loaded[p.name] = (arg, p)
    infos = {pn: ProblemInfo(pn, p.cost.description) for pn, (_, p) in loaded.items()}
    unknown = sorted(set(config.settings) - set(planners) - {"*"})
    if unknown:
        raise SettingsError(f"--set for planner {unknown[0]!r}, which is not benchmarked; "
                            f"benchmarked: {', '.join(planners)}")
    overrides: dict[str, tuple[tuple[str, str], ...]] = {}
    for pl in planners:
        info = aomj.get_planner(pl)  # PlannerError lists the registered planners
        ov = {**config.settings.get("*", {}), **config.settings.get(pl, {})}
        try:
            make_settings(info.settings, ov)
        except SettingsError as e:
            raise SettingsError(f"planner {pl!r}: {e}") from None
        overrides[pl] = tuple(sorted((k, str(v)) for k, v in ov.items()))
    tl = None if config.time_limit is None else float(config.time_limit)
    specs = [RunSpec(arg, pn, pl, config.seed_base + t, t, tl, config.iterations, overrides[pl],
                     config.trace, p.digest)
             for pn, (arg, p) in loaded.items() for pl in planners for t in range(config.trials)]
    return specs, infos
