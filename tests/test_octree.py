"""Octree invariants on the host build (numpy only)."""

import numpy as np
import pytest

from mi_pcb.octree import MAX_DEPTH, build_octree


def clustered_cloud(n, seed=0):
    """Surfels on the faces of a box plus a dense cluster: uneven depth on purpose."""
    rng = np.random.default_rng(seed)
    p = rng.random((n, 3))
    axis, side = rng.integers(0, 3, n), rng.integers(0, 2, n)
    p[np.arange(n), axis] = side
    nrm = np.zeros((n, 3))
    nrm[np.arange(n), axis] = 1.0 - 2.0 * side
    cluster = rng.random(n) < 0.2
    p[cluster] = 0.5 + 1e-3 * rng.standard_normal((cluster.sum(), 3))
    radii = rng.uniform(0.001, 0.01, n)
    radiance = rng.random((n, 3))
    return p, nrm, radii, radiance


@pytest.fixture(scope='module')
def tree_and_cloud():
    cloud = clustered_cloud(3000)
    return build_octree(*cloud, leaf_size=8), cloud


def test01_every_surfel_in_exactly_one_leaf(tree_and_cloud):
    t, (p, *_rest) = tree_and_cloud
    assert sorted(t.order.tolist()) == list(range(len(p)))
    owner = np.zeros(len(p), int)
    for s, c in zip(t.start[t.is_leaf], t.count[t.is_leaf]):
        owner[s:s + c] += 1
    assert np.all(owner == 1)


def test02_leaf_sizes(tree_and_cloud):
    t, _ = tree_and_cloud
    assert np.all(t.count[t.is_leaf] <= 8)
    assert np.all(t.count[t.is_leaf] >= 1)
    # An inner node exists only because its surfels did not fit one leaf.
    assert np.all(t.count[~t.is_leaf] > 8)


def test03_child_bounds_inside_parent(tree_and_cloud):
    t, _ = tree_and_cloud
    child = np.flatnonzero(t.parent >= 0)
    par = t.parent[child]
    assert np.all(t.bbox_min[child] >= t.bbox_min[par])
    assert np.all(t.bbox_max[child] <= t.bbox_max[par])
    # The ranges of the children nest in the parent's too.
    assert np.all(t.start[child] >= t.start[par])
    assert np.all(t.start[child] + t.count[child] <= t.start[par] + t.count[par])


def test04_leaf_bounds_hold_their_discs(tree_and_cloud):
    t, (p, nrm, radii, _) = tree_and_cloud
    ps, ns, rs = p[t.order], nrm[t.order], radii[t.order]
    ext = rs[:, None] * np.sqrt(1 - ns ** 2)
    for i in np.flatnonzero(t.is_leaf):
        s, e = t.start[i], t.start[i] + t.count[i]
        assert np.all(ps[s:e] - ext[s:e] >= t.bbox_min[i] - 1e-6)
        assert np.all(ps[s:e] + ext[s:e] <= t.bbox_max[i] + 1e-6)


def test05_skip_indices_consistent_with_dfs(tree_and_cloud):
    t, _ = tree_and_cloud
    m = t.node_count
    # Brute force: the subtree of i is every node whose ancestor chain contains i.
    ancestors = [set() for _ in range(m)]
    for i in range(1, m):
        assert t.parent[i] < i, 'a parent precedes its children in DFS order'
        ancestors[i] = ancestors[t.parent[i]] | {t.parent[i]}
    for i in range(m):
        below = [j for j in range(i + 1, m) if i in ancestors[j]]
        assert below == list(range(i + 1, t.skip[i])), f'node {i}'
        if t.is_leaf[i]:
            assert t.skip[i] == i + 1
        else:
            assert t.parent[i + 1] == i, 'an inner node is followed by its first child'
    assert t.parent[0] == -1 and t.skip[0] == m


def test06_aggregates_match_surfels(tree_and_cloud):
    t, (p, nrm, radii, _) = tree_and_cloud
    areas = np.pi * radii[t.order] ** 2
    ns = nrm[t.order]
    for i in range(0, t.node_count, 7):
        s, e = t.start[i], t.start[i] + t.count[i]
        assert t.area[i] == pytest.approx(areas[s:e].sum(), rel=1e-5)
        cos = ns[s:e] @ t.normal[i]
        assert np.all(np.arccos(np.clip(cos, -1, 1)) <= t.cone_angle[i] + 1e-4)


def test07_coincident_surfels_terminate():
    n = 100_000
    p = np.full((n, 3), 0.25)
    nrm = np.tile([0.0, 0.0, 1.0], (n, 1))
    t = build_octree(p, nrm, np.full(n, 1e-3), np.ones((n, 3)), leaf_size=8)
    assert np.all(t.count[t.is_leaf] <= 8)
    assert t.count[t.is_leaf].sum() == n
    assert t.depth.max() <= MAX_DEPTH + 1
    assert t.area[0] == pytest.approx(n * np.pi * 1e-6, rel=1e-4)


def test08_coincident_surfels_keep_their_order():
    # Two-sided twins share a position: the order among them (which one a node index
    # names) must not depend on the run, so the sort keeps the input order.
    p, nrm, radii, radiance = clustered_cloud(2000)
    twins = np.concatenate([p, p]), np.concatenate([nrm, -nrm])
    t = build_octree(twins[0], twins[1], np.tile(radii, 2), np.tile(radiance, (2, 1)))
    rank = np.empty(len(t.order), np.int64)
    rank[t.order] = np.arange(len(t.order))
    assert np.all(rank[:2000] < rank[2000:])


def test09_single_surfel_and_bad_input():
    t = build_octree(np.zeros((1, 3)), [[0, 0, 1]], [0.1], [[1, 1, 1]])
    assert t.node_count == 1 and t.is_leaf[0] and t.skip[0] == 1
    with pytest.raises(ValueError, match='zero surfels'):
        build_octree(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros((0, 3)))
    with pytest.raises(ValueError, match='leaf_size'):
        build_octree(np.zeros((1, 3)), [[0, 0, 1]], [0.1], [[1, 1, 1]], leaf_size=0)
