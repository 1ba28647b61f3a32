"""Nearest neighbours: exact answers under the weighted, wrapped metric as the buffer fills and
the KD-trees are rebuilt, approximate answers within (1 + eps) of the nearest, and resets."""

from __future__ import annotations

import numpy as np
import pytest

from aomj.nn import NearestNeighbors


def brute(points: np.ndarray, q: np.ndarray, period: np.ndarray) -> np.ndarray:
    d = np.abs(points[None, :, :] - q[:, None, :])
    per = period > 0
    d[..., per] = np.minimum(d[..., per], period[per] - d[..., per])
    return np.sqrt((d**2).sum(axis=2))


@pytest.mark.parametrize("periodic", [False, True, "many"])
def test_exact_answers_while_points_are_added_in_batches(periodic):
    """Points arrive in batches (some land in the buffer, some trigger rebuilds); every query
    batch, small (scanned) or large (a KD-tree of the buffer), gets the brute-force distance,
    and the index returned is a point at that distance. "many": four periodic axes of five,
    where the KD-trees search the torus directly instead of shifted images."""
    rng = np.random.default_rng(1)
    if periodic == "many":
        period = np.array([2 * np.pi, 0.0, 1.0, 2 * np.pi, 0.5])
    else:
        period = np.array([0.0, 2 * np.pi, 0.0]) if periodic else np.zeros(3)
    dim = len(period)
    nn = NearestNeighbors(dim, period, min_buffer=8)
    pts = np.empty((0, dim))
    for batch in (1, 5, 40, 300, 7, 1500, 64):
        new = rng.uniform(-4, 4, size=(batch, dim))
        nn.add(new)
        pts = np.concatenate([pts, new])
        for m in (1, 16, 300):
            q = rng.uniform(-5, 5, size=(m, dim))
            i, d = nn.nearest(q)
            ref = brute(nn.points, nn._wrap(q), period)
            np.testing.assert_allclose(d, ref.min(axis=1), rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(ref[np.arange(m), i], d, rtol=1e-12, atol=1e-12)
    assert len(nn) == len(pts) and nn.rebuilds > 2
    if periodic:  # stored wrapped into [0, period)
        per = period > 0
        assert (nn.points[:, per] >= 0).all() and (nn.points[:, per] < period[per]).all()
    else:
        np.testing.assert_array_equal(nn.points, pts)


def test_a_query_across_a_periodic_edge_finds_the_wrapped_neighbour():
    nn = NearestNeighbors(1, np.array([1.0]), min_buffer=0)
    nn.reset(np.array([[0.02], [0.5]]))
    i, d = nn.nearest(np.array([[0.97], [1.01]]))  # 0.05 and 0.01 from 0.02 across the edge
    assert i.tolist() == [0, 0]
    np.testing.assert_allclose(d, [0.05, 0.01], atol=1e-12)


@pytest.mark.parametrize("eps", [0.1, 0.5])
def test_approximate_answers_are_within_one_plus_eps_of_the_nearest(eps):
    rng = np.random.default_rng(2)
    period = np.array([0.0, 1.0])
    nn = NearestNeighbors(2, period, eps=eps)
    nn.reset(rng.uniform(0, 1, size=(5000, 2)))
    nn.add(rng.uniform(0, 1, size=(200, 2)))
    q = rng.uniform(-3, 3, size=(500, 2))
    i, d = nn.nearest(q)
    ref = brute(nn.points, nn._wrap(q), period)
    best = ref.min(axis=1)
    np.testing.assert_allclose(d, ref[np.arange(len(q)), i], rtol=1e-12)  # the true distance of the answer
    assert (d <= (1 + eps) * best + 1e-12).all()


def test_reset_replaces_every_point():
    nn = NearestNeighbors(2)
    nn.add(np.zeros((100, 2)))
    nn.reset(np.array([[5.0, 5.0], [6.0, 6.0]]))
    assert len(nn) == 2
    i, d = nn.nearest(np.array([[0.0, 0.0]]))
    assert i.tolist() == [0] and d[0] == pytest.approx(np.sqrt(50))
    nn.reset(np.empty((0, 2)))
    assert len(nn) == 0
