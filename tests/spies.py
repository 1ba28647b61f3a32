"""Spies on EST's draws of sources, shared by the strategy tests."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from aomj.planners import base
from aomj.planners.est import EST


def spy_draws(monkeypatch, snapshot: Callable[[Any], np.ndarray]) -> tuple[list, list]:
    """Record each grid draw of EST's sources, and for each extension its sources, ``snapshot``
    of the search context then and the bound it ran under."""
    drawn: list[np.ndarray] = []
    used: list[tuple[np.ndarray, np.ndarray, float]] = []
    draw, extend = EST._draw_sources, base.SearchContext.extend

    def spy_draw(self, k):
        drawn.append(draw(self, k))
        return drawn[-1]

    def spy_extend(self, parents, bound, *a, **kw):
        used.append((np.asarray(parents).copy(), snapshot(self), bound))
        return extend(self, parents, bound, *a, **kw)

    monkeypatch.setattr(EST, "_draw_sources", spy_draw)
    monkeypatch.setattr(base.SearchContext, "extend", spy_extend)
    return drawn, used
