"""The strategy interface: the departures from the paper that EST and RRT compose.

EST and RRT run the paper's loop. At a few fixed places of it, its *stages*, a strategy may
take over part of a draw:

========== ======================================== ==========================================
stage      the paper                                strategies (a kind of each)
========== ======================================== ==========================================
source     EST: a node of a uniformly drawn cell    :class:`SourceRanking` (rank several draws),
                                                    :class:`SourceProposal` (a share of sources)
control    a uniform control                        :class:`ControlProposal` (a share)
start      the extension starts at its source       :class:`StartProposal` (a share)
target     RRT: a uniform target state              :class:`TargetStates` (all of them)
target     RRT: a uniform target cost in [0, cbar]  :class:`TargetCosts` (a share)
========== ======================================== ==========================================

A strategy that takes a ``share`` claims each candidate (source, control, target) with that
probability, independently of the others; where two of one stage claim the same candidate,
the one later in the planner's order (``STRATEGIES``) wins. A strategy acts either always or
only once a first path bounds the cost (``when = "bounded"``: the paper's first problem, P_inf,
is the plain feasible problem, and the sampling heuristics toward low-cost paths start with the
first bound), or only until then (``when = "unbounded"``: a first solution found sooner, the
later problems untouched), and never while its share is 0. The planner draws the claims; the strategy
supplies what it claimed.

Each strategy is one class with its own frozen settings dataclass (``Settings``), whose
``noop()`` says when it would do nothing (it is then left out of the list).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from aomj.settings import in_unit

if TYPE_CHECKING:
    from aomj.planners.base import FeasiblePlanner, SearchContext


@dataclass(frozen=True)
class ShareSettings:
    """Settings of a strategy that claims a share of the candidates."""

    name: ClassVar[str]
    share: float = field(default=0.25, metadata={"help": "probability that it claims a candidate"})

    def validate(self) -> None:
        in_unit(self, "share")

    def noop(self) -> bool:
        return self.share == 0.0


class Strategy:
    """A departure from the paper at one stage of a planner's loop.

    Attributes (class level): ``name`` (what settings call it), ``stage``, ``when``
    ("always", "bounded" or "unbounded": until the first path), ``primary`` (the setting that ``STRATEGY = number`` sets, or None)
    and ``Settings``.
    """

    name: ClassVar[str]
    stage: ClassVar[str]
    when: ClassVar[str] = "always"
    primary: ClassVar[str | None] = "share"
    Settings: ClassVar[type]

    def __init__(self, planner: FeasiblePlanner, settings: Any):
        self.planner = planner
        self.settings = settings

    @property
    def ctx(self) -> SearchContext:
        return self.planner.ctx

    def active(self, bounded: bool) -> bool:
        """Whether it acts now (``bounded``: a path bounds the cost)."""
        return self.when == "always" or (self.when == "bounded") == bounded

    def tree_changed(self) -> None:
        """The tree was pruned, compacted or replaced: drop anything kept over its rows."""

    def nodes_added(self, rows: np.ndarray) -> None:
        """Rows were appended to the tree."""


class SourceRanking(Strategy):
    """Stage "source": replaces the planner's own draw of sources by a choice among several."""

    stage = "source"

    def rank(self, draw: Callable[[int], np.ndarray], k: int) -> np.ndarray:
        """``k`` sources, drawing candidates with ``draw(n) -> n rows``."""
        raise NotImplementedError


class KeyedRanking(SourceRanking):
    """A source ranking by a key per tree row (lower extends first), each row's key computed once:
    every source is the lowest-keyed of ``settings.size`` of the planner's draws."""

    def tree_changed(self) -> None:
        self._key = np.full(0, np.nan)  # each row's key, computed on demand (rows only append)

    def compute_keys(self, rows: np.ndarray) -> np.ndarray:
        """The keys of tree ``rows`` (distinct, not computed yet)."""
        raise NotImplementedError

    def keys(self, rows: np.ndarray) -> np.ndarray:
        """The keys of tree ``rows`` (any shape), computing those not known yet."""
        n = self.ctx.tree.n
        if len(self._key) < n:
            self._key = np.concatenate([self._key, np.full(max(n, 2 * len(self._key)) - len(self._key), np.nan)])
        flat = np.ravel(rows)
        todo = np.unique(flat[np.isnan(self._key[flat])])
        if len(todo):
            self._key[todo] = self.compute_keys(todo)
        return self._key[flat].reshape(np.shape(rows))

    def rank(self, draw: Callable[[int], np.ndarray], k: int) -> np.ndarray:
        size = self.settings.size
        rows = draw(k * size).reshape(k, size)
        return rows[np.arange(k), np.argmin(self.keys(rows), axis=1)]


class SourceProposal(Strategy):
    """Stage "source": supplies the sources of the candidates it claims."""

    stage = "source"

    def propose(self, k: int) -> np.ndarray:
        """``k`` source rows."""
        raise NotImplementedError


class ControlProposal(Strategy):
    """Stage "control": supplies the controls of the candidates it claims (over a uniform draw)."""

    stage = "control"
    #: whether it supplies durations too (:meth:`propose_steps`); the planner then draws the
    #: candidates' durations before the proposals instead of at the rollout
    sets_steps: ClassVar[bool] = False

    def propose(self, src: np.ndarray, claimed: np.ndarray, controls: np.ndarray) -> None:
        """Overwrite ``controls[i]`` (in place) for those of the ``claimed`` indices it can
        serve; ``src`` are all the candidates' source rows."""
        self.propose_steps(src, claimed, controls, None)

    def propose_steps(self, src: np.ndarray, claimed: np.ndarray, controls: np.ndarray,
                      steps: np.ndarray | None) -> None:
        """As :meth:`propose`, and may overwrite ``steps[i]`` too (None: durations are drawn
        later; only a strategy with ``sets_steps`` gets them)."""
        raise NotImplementedError


class StartProposal(Strategy):
    """Stage "start": moves the start of the candidates it claims away from their source."""

    stage = "start"

    def propose(self, src: np.ndarray, claimed: np.ndarray, bound: float) -> np.ndarray:
        """The candidates' start rows (``src`` with some of the ``claimed`` replaced)."""
        raise NotImplementedError


class TargetStates(Strategy):
    """Stage "target": replaces RRT's uniform draw of target states."""

    stage = "target"
    primary = None

    def sample(self, m: int, bound: float) -> np.ndarray:
        """``m`` target states."""
        raise NotImplementedError


class TargetCosts(Strategy):
    """Stage "target_cost": supplies the target costs RRT gives the targets it claims."""

    stage = "target_cost"

    def propose(self, targets: np.ndarray, claimed: np.ndarray, costs: np.ndarray) -> None:
        """Overwrite ``costs[claimed]`` in place (``targets``: all target states)."""
        raise NotImplementedError


def claims(rng: np.random.Generator, shares: list[float], k: int) -> np.ndarray | None:
    """Which of ``k`` candidates each share strategy claims: per strategy in order, a uniform
    draw below its share, a later claim replacing an earlier one. Returns per candidate the
    claiming strategy's index or -1 (None when there are no strategies: nothing is drawn)."""
    if not shares:
        return None
    owner = np.full(k, -1, dtype=np.int64)
    for i, share in enumerate(shares):
        owner[rng.uniform(size=k) < share] = i
    return owner


def build(planner: FeasiblePlanner, catalogue: dict[str, type[Strategy]], chosen: tuple[Any, ...]) -> list[Strategy]:
    """The strategy objects for settings ``chosen`` (as the settings store them: in the
    catalogue's order)."""
    return [catalogue[type(s).name](planner, s) for s in chosen]
