"""The array-backed tree: appends grow it without moving data, paths follow parent links,
pruning keeps every ancestor of a kept node, and compaction renumbers rows but never uids."""

from __future__ import annotations

import numpy as np
import pytest

from aomj.tree import Tree


def chain_tree(parents: list[int], capacity: int = 2) -> Tree:
    """A tree whose node i has parent parents[i] (parents[0] = -1) and every column equal to i."""
    t = Tree(np.zeros(3), np.zeros(2), np.zeros(1), 1, capacity=capacity)
    for i, par in enumerate(parents[1:], start=1):
        t.add(np.array([par]), np.full((1, 3), i), np.full((1, 2), i), np.array([float(i)]), np.full((1, 1), i),
              np.array([i]), np.full((1, 1), i))
    return t


def test_add_returns_rows_and_grows_past_its_capacity():
    t = Tree(np.arange(4.0), np.array([1.0, 2.0]), np.zeros(3), 2, capacity=2)
    assert len(t) == t.n == 1 and t.parent[0] == -1 and t.cost[0] == 0 and (t.state[0] == np.arange(4)).all()
    rows = t.add(np.zeros(5, dtype=np.int64), np.ones((5, 4)), np.ones((5, 2)), np.arange(5.0), np.ones((5, 2)),
                 np.arange(1, 6), np.ones((5, 3)))
    assert rows.tolist() == [1, 2, 3, 4, 5] and t.n == 6 and t.state.shape[0] >= 6
    assert (t.state[0] == np.arange(4)).all() and t.cost[1:6].tolist() == [0, 1, 2, 3, 4]
    assert t.uid[:6].tolist() == list(range(6)) and t.steps[1:6].tolist() == [1, 2, 3, 4, 5]


def test_path_to_follows_parents_from_the_root():
    t = chain_tree([-1, 0, 1, 1, 3, 0])
    assert t.path_to(4).tolist() == [0, 1, 3, 4]
    assert t.path_to(5).tolist() == [0, 5] and t.path_to(0).tolist() == [0]


def test_keep_closure_adds_every_ancestor_and_the_root():
    t = chain_tree([-1, 0, 1, 2, 3, 0, 5])
    keep = np.zeros(t.n, dtype=bool)
    keep[4] = True
    assert np.flatnonzero(t.keep_closure(keep)).tolist() == [0, 1, 2, 3, 4]
    assert np.flatnonzero(t.keep_closure(np.zeros(t.n, dtype=bool))).tolist() == [0]
    assert keep.sum() == 1  # the argument is not changed


@pytest.mark.parametrize("drop", [[2], [5, 6], [1, 2, 3, 4], []])
def test_compact_renumbers_rows_keeps_uids_and_parent_links(drop):
    parents = [-1, 0, 1, 2, 1, 0, 5]
    t = chain_tree(parents)
    keep = np.ones(t.n, dtype=bool)
    keep[drop] = False
    keep = t.keep_closure(keep)
    # the closure cannot bring a dropped node back unless a kept node descends from it
    kept_before = np.flatnonzero(keep).tolist()
    removed, remap = t.compact(keep)
    assert sorted(removed.tolist()) == sorted(set(range(len(parents))) - set(kept_before))
    assert t.n == len(kept_before)
    assert t.uid[: t.n].tolist() == kept_before  # uids stay, rows close up in order
    for old in kept_before:
        new = remap[old]
        assert t.cost[new] == old and t.x[new, 0] == old  # every column moved with its row
        par = parents[old]
        assert (t.parent[new] == -1) if par < 0 else (0 <= t.parent[new] < new and t.uid[t.parent[new]] == par)
    assert (remap[[i for i in range(len(parents)) if i not in kept_before]] == -1).all()
    # new nodes get fresh uids after compaction
    row = t.add(np.array([0]), np.zeros((1, 3)), np.zeros((1, 2)), np.zeros(1), np.zeros((1, 1)), np.ones(1, np.int64),
                np.zeros((1, 1)))
    assert t.uid[row[0]] == len(parents)


def test_dropping_a_parent_keeps_it_when_a_child_is_kept():
    t = chain_tree([-1, 0, 1, 2])
    keep = np.array([True, False, False, True])
    removed, _ = t.compact(t.keep_closure(keep))
    assert removed.tolist() == [] and t.n == 4
