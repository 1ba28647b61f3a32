"""Planner events. Planners emit them; listeners (the rerun recorder, progress lines, tests)
subscribe. Nothing in a planner draws anything.

Node identities in events are the tree's stable uids, not array rows.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np


@dataclass
class ExtensionsAdded:
    """New nodes joined the tree in one iteration.

    ``paths[i, :lengths[i]+1]`` are the planning states along the edge into ``uids[i]``
    (parent state first), as rolled out by MuJoCo; ``costs`` are the nodes' accumulated costs.
    """

    iteration: int
    time: float
    uids: np.ndarray
    parent_uids: np.ndarray
    x: np.ndarray
    costs: np.ndarray
    paths: np.ndarray
    path_costs: np.ndarray
    lengths: np.ndarray


@dataclass
class NodesPruned:
    """Nodes removed from the tree (c + h(x) > cbar, and no kept descendant)."""

    iteration: int
    time: float
    uids: np.ndarray


@dataclass
class NewBest:
    """A better path to the goal: its node uids from the root, states, costs and total cost."""

    iteration: int
    time: float
    cost: float
    uids: np.ndarray
    x: np.ndarray
    costs: np.ndarray


@dataclass
class BoundChanged:
    """The cost bound cbar of the current feasible problem changed."""

    iteration: int
    time: float
    bound: float


@dataclass
class Progress:
    """Periodic progress: iterations so far, tree size, best cost, and the seconds spent inside
    MuJoCo's rollouts so far (``physics_time``; the rest of ``time`` is Python)."""

    iteration: int
    time: float
    nodes: int
    best: float
    bound: float
    physics_time: float = 0.0


Event = ExtensionsAdded | NodesPruned | NewBest | BoundChanged | Progress
Listener = Callable[[Event], None]


class Dispatch:
    """Sends each event to every listener, in order. A listener that raises stops the run:
    the planner turns the exception into :class:`aomj.errors.ListenerError`, with its result so
    far attached, instead of losing the run."""

    def __init__(self, listeners: Iterable[Listener]):
        self.listeners = list(listeners)

    def __call__(self, ev: Event) -> None:
        for fn in self.listeners:
            try:
                fn(ev)
            except Exception as e:
                raise _failed(fn, e, f"on {type(ev).__name__} at {ev.time:.2f} s") from e


class TreeDigest:
    """A listener that hashes every change of the tree, in order and bit for bit: each added
    node's uid, parent uid, planning state and cost, each pruning's uids, each new best's uids
    and cost. Two runs with equal :meth:`hexdigest` grew the same tree (what "same seed, same
    tree" means)."""

    def __init__(self) -> None:
        self.h = hashlib.sha256()

    def __call__(self, ev: Event) -> None:
        if isinstance(ev, ExtensionsAdded):
            for a in (ev.uids, ev.parent_uids, ev.x, ev.costs):
                self.h.update(np.ascontiguousarray(a).tobytes())
        elif isinstance(ev, NodesPruned):
            self.h.update(b"prune" + np.ascontiguousarray(ev.uids).tobytes())
        elif isinstance(ev, NewBest):
            self.h.update(b"best" + np.ascontiguousarray(ev.uids).tobytes() + np.float64(ev.cost).tobytes())

    def hexdigest(self) -> str:
        return self.h.hexdigest()


def notify_improve(fn: Callable[[float, int, float], None], t: float, it: int, cost: float) -> None:
    """Call an ``on_improve(time, iteration, cost)`` callback; its exception becomes a
    :class:`aomj.errors.ListenerError`."""
    try:
        fn(t, it, cost)
    except Exception as e:
        raise _failed(fn, e, f"at {t:.2f} s, cost {cost:.6g}") from e


def _failed(fn: object, e: Exception, when: str) -> Exception:
    from aomj.errors import ListenerError

    name = getattr(fn, "__qualname__", None) or type(fn).__qualname__
    return ListenerError(f"listener {name} raised {type(e).__name__}: {e} ({when}); planning stopped there")
