"""Octree invariants on the host build (numpy only)."""

import math

import numpy as np
import pytest

from mi_pcb.octree import MAX_DEPTH, build_octree, normal_classes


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
    return p, nrm, radii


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
    t, (p, nrm, radii) = tree_and_cloud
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
    t, (p, nrm, radii) = tree_and_cloud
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
    t = build_octree(p, nrm, np.full(n, 1e-3), leaf_size=8)
    assert np.all(t.count[t.is_leaf] <= 8)
    assert t.count[t.is_leaf].sum() == n
    assert t.depth.max() <= MAX_DEPTH + 1
    assert t.area[0] == pytest.approx(n * np.pi * 1e-6, rel=1e-4)


def test08_coincident_surfels_keep_their_order():
    # Coincident surfels of one normal class (copies; two-sided twins fall in two
    # classes) share a key: the order among them (which one a node index names) must not
    # depend on the run, so the sort keeps the input order.
    p, nrm, radii = clustered_cloud(2000)
    twins = np.concatenate([p, p]), np.concatenate([nrm, nrm])
    t = build_octree(twins[0], twins[1], np.tile(radii, 2))
    rank = np.empty(len(t.order), np.int64)
    rank[t.order] = np.arange(len(t.order))
    assert np.all(rank[:2000] < rank[2000:])


def test09_single_surfel_and_bad_input():
    t = build_octree(np.zeros((1, 3)), [[0, 0, 1]], [0.1])
    assert t.node_count == 1 and t.is_leaf[0] and t.skip[0] == 1
    with pytest.raises(ValueError, match='zero surfels'):
        build_octree(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))
    with pytest.raises(ValueError, match='leaf_size'):
        build_octree(np.zeros((1, 3)), [[0, 0, 1]], [0.1], leaf_size=0)
    # Arrays of different lengths or shapes (numpy would broadcast some of them).
    for normals, radii in (([[0, 0, 1]] * 2, [0.1] * 3), ([[0, 0, 1]] * 3, [0.1] * 2),
                           ([[0, 0, 1, 0]] * 2, [0.1] * 2), ([[0, 0, 1]] * 2, [[0.1]] * 2)):
        with pytest.raises(ValueError, match='shapes'):
            build_octree(np.zeros((2, 3)), normals, radii)
    # A layer past the key's digit would spill into the normal class's.
    for layers in ([8], [-1], [0, 1], [0.5]):
        with pytest.raises(ValueError, match='layers'):
            build_octree(np.zeros((1, 3)), [[0, 0, 1]], [0.1], layers=np.array(layers))


def reference_octree(p, nrm, radii, leaf_size=8, max_depth=MAX_DEPTH, layers=None):
    """The slow, obvious build: sort keys (normal class, layer where any surfel has one,
    Morton code) bit by bit, a stable sort, a recursion that
    splits a node of more than leaf_size surfels into its octants (leaf-sized chunks
    at the depth cap) and per-node aggregates over its surfels, in float64."""
    p = np.asarray(p, np.float32).astype(np.float64)
    nrm = np.asarray(nrm, np.float32).astype(np.float64)
    radii = np.asarray(radii, np.float32).astype(np.float64)
    n, bits = len(p), 21
    lo = p.min(axis=0)
    extent = float((p.max(axis=0) - lo).max())
    extent = extent * (1.0 + 1e-6) if extent > 0 else 1.0
    codes = []
    for point in p:
        cell = [min(max(math.floor((c - l) * (1 << bits) / extent), 0), (1 << bits) - 1)
                for c, l in zip(point, lo)]
        morton = sum(((cell[axis] >> b) & 1) << (3 * b + 2 - axis)
                     for b in range(bits) for axis in range(3))
        # The first digit is the normal's class: the axis of its largest component, and
        # its sign; the Morton code's last digit makes room for it. Where surfels have
        # layers, the second is the layer, for which the Morton code gives another digit.
        normal = nrm[len(codes)]
        axis = max(range(3), key=lambda a: abs(normal[a]))
        head = (2 * axis + int(normal[axis] < 0)) << (3 * (bits - 1))
        if layers is not None and any(layers):
            codes.append(head | int(layers[len(codes)]) << (3 * (bits - 2)) | morton >> 6)
        else:
            codes.append(head | morton >> 3)
    order = sorted(range(n), key=lambda i: (codes[i], i))
    nodes = []

    def visit(start, count, depth, parent):
        node = dict(start=start, count=count, depth=depth, parent=parent)
        nodes.append(node)
        index = len(nodes) - 1
        if count > leaf_size:
            if depth < max_depth:
                digit = [codes[order[i]] >> (3 * (bits - depth - 1)) & 7
                         for i in range(start, start + count)]
                runs = [i for i in range(count) if i == 0 or digit[i] != digit[i - 1]]
                children = list(zip(runs, runs[1:] + [count]))
            else:
                children = [(i, min(i + leaf_size, count)) for i in range(0, count, leaf_size)]
            for first, end in children:
                visit(start + first, end - first, depth + 1, index)
        node['skip'] = len(nodes)
        node['is_leaf'] = node['skip'] == index + 1

    visit(0, n, 0, -1)
    # Aggregates over each node's surfels; cones bottom-up (children come after parents).
    for node in nodes:
        members = order[node['start']:node['start'] + node['count']]
        ps, ns, rs = p[members], nrm[members], radii[members]
        reach = rs[:, None] * np.sqrt(np.maximum(0.0, 1.0 - ns * ns))
        node['bbox_min'], node['bbox_max'] = (ps - reach).min(axis=0), (ps + reach).max(axis=0)
        node['radius_max'] = rs.max()
        node['area'] = (np.pi * rs * rs).sum()
        nsum = (np.pi * rs * rs) @ ns
        node['degenerate'] = np.linalg.norm(nsum) <= 1e-6 * max(node['area'], 1e-30)
        node['normal'] = (np.array([0.0, 0.0, 1.0]) if node['degenerate']
                          else nsum / np.linalg.norm(nsum))
        if node['is_leaf']:
            node['cone'] = np.arccos(np.clip(ns @ node['normal'], -1, 1)).max()
    children_of = {}
    for node in nodes[1:]:
        children_of.setdefault(node['parent'], []).append(node)
    for index in reversed(range(len(nodes))):
        node, children = nodes[index], children_of.get(index, [])
        node['height'] = max([child['height'] + 1 for child in children], default=0)
        if not node['is_leaf']:
            node['cone'] = max(np.arccos(np.clip(child['normal'] @ node['normal'], -1, 1))
                               + child['cone'] for child in children)
    for node in nodes:
        node['cone_angle'] = np.pi if node['degenerate'] else min(node['cone'], np.pi)
    return np.array(order), {key: np.array([node[key] for node in nodes]) for key in nodes[0]}


def flat_twins(n, seed=1):
    """Surfels on the plane z = 0.3, each twice with opposite normals: a cloud without
    extent along z whose nodes have no mean normal."""
    rng = np.random.default_rng(seed)
    p = np.column_stack([rng.random(n), rng.random(n), np.full(n, 0.3)])
    nrm = rng.standard_normal((n, 3))
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    radii = rng.uniform(1e-3, 1e-2, n)
    return np.concatenate([p, p]), np.concatenate([nrm, -nrm]), np.tile(radii, 2)


def with_coincident(cloud, copies=60):
    """The cloud with copies of its first surfel (same position, other normals)."""
    p, nrm, radii = cloud[:3]
    rng = np.random.default_rng(2)
    extra = rng.standard_normal((copies, 3))
    extra /= np.linalg.norm(extra, axis=1, keepdims=True)
    return (np.concatenate([p, np.repeat(p[:1], copies, axis=0)]), np.concatenate([nrm, extra]),
            np.concatenate([radii, np.full(copies, radii[0])]))


def layered(cloud, seed=4):
    """The cloud with its surfels in layers 0-7 at random, half of them in 0."""
    rng = np.random.default_rng(seed)
    layers = np.where(rng.random(len(cloud[0])) < 0.5, 0, rng.integers(1, 8, len(cloud[0])))
    return cloud + (layers.astype(np.uint32),)


@pytest.mark.parametrize('cloud, leaf_size, max_depth', [
    ('clustered', 8, MAX_DEPTH), ('clustered', 1, MAX_DEPTH), ('clustered', 20, 4),
    ('flat twins', 8, MAX_DEPTH), ('flat twins', 3, 6), ('coincident', 5, 2),
    ('layered', 8, MAX_DEPTH), ('layered', 2, 5)])
def test10_matches_the_reference_build(cloud, leaf_size, max_depth):
    p, nrm, radii, *layers = {
        'clustered': lambda: with_coincident(clustered_cloud(3000)),
        'flat twins': lambda: flat_twins(800),
        'coincident': lambda: (np.full((300, 3), 0.5), clustered_cloud(300)[1],
                               np.full(300, 0.01)),
        'layered': lambda: layered(with_coincident(clustered_cloud(2000)))}[cloud]()
    layers = layers[0] if layers else None
    tree = build_octree(p, nrm, radii, leaf_size=leaf_size, max_depth=max_depth, layers=layers)
    order, ref = reference_octree(p, nrm, radii, leaf_size, max_depth, layers)
    assert np.array_equal(tree.order, order)
    for key in ('start', 'count', 'skip', 'parent', 'depth', 'is_leaf'):
        assert np.array_equal(getattr(tree, key), ref[key]), key
    assert tree.start.dtype == tree.skip.dtype == tree.parent.dtype == np.int64
    assert tree.depth.dtype == np.int32
    scale = np.abs(p).max()
    for key, tolerance in (('bbox_min', 1e-6 * scale), ('bbox_max', 1e-6 * scale),
                           ('radius_max', 0.0)):
        assert np.allclose(getattr(tree, key), ref[key], rtol=0, atol=tolerance), key
    assert np.allclose(tree.area, ref['area'], rtol=1e-5, atol=0)
    assert np.all(tree.normal[ref['degenerate']] == (0, 0, 1))
    assert np.allclose(tree.normal, ref['normal'], rtol=0, atol=1e-5)
    # arccos near 0 turns the float32 rounding of a cosine (a few 6e-8) into up to 1e-3
    # rad, at each level below the node (a chain of single children adds it up).
    assert np.all(np.abs(tree.cone_angle - ref['cone_angle']) <= 1e-3 * (ref['height'] + 1))
    for key in ('bbox_min', 'bbox_max', 'area', 'radius_max', 'normal', 'cone_angle'):
        assert getattr(tree, key).dtype == np.float32, key
    if cloud == 'flat twins':
        assert ref['degenerate'].any()


def test11_no_node_below_the_root_mixes_facings():
    # The two faces of thin walls (n and -n) must not share a node: its one lobe sum
    # would send the lit face's light out of the dark one (a leak through the wall).
    p, nrm, radii = flat_twins(500)
    tree = build_octree(p, nrm, radii)
    classes = normal_classes(nrm)[tree.order]
    for node in np.flatnonzero(tree.depth >= 1):
        members = classes[tree.start[node]:tree.start[node] + tree.count[node]]
        assert np.all(members == members[0]), node
    # Opposite normals are always in different classes; a class spans 54.7 degrees.
    assert np.all(normal_classes(nrm) != normal_classes(-nrm))
    axis = np.eye(3)[normal_classes(nrm) // 2] * np.where(normal_classes(nrm) % 2, -1, 1)[:, None]
    assert np.all(np.sum(axis * nrm, axis=1) >= 1 / np.sqrt(3) - 1e-6)
    # The class is the obvious one: twice argmax |n| (ties to the first axis), plus one
    # where that component is negative; also on exact ties and zero vectors.
    ties = np.array([[1, 1, 0], [0, 1, 1], [1, 0, 1], [-1, -1, -1], [0, 0, 0], [0, -1, 1],
                     [-0.0, 0, -1]], np.float32)
    for normals in (nrm, ties):
        largest = np.argmax(np.abs(normals), axis=1)
        negative = np.take_along_axis(normals, largest[:, None], axis=1)[:, 0] < 0
        assert np.array_equal(normal_classes(normals), 2 * largest + negative)


def test12_no_node_below_the_classes_mixes_layers():
    # Surfels under covers of their own facing (layers 1-7) share no node with a cover's
    # face: a node of both sent the mean of the lit face and the dark one behind it.
    p, nrm, radii, layers = layered(flat_twins(500))
    tree = build_octree(p, nrm, radii, layers=layers)
    classes = normal_classes(nrm)[tree.order] * 8 + layers[tree.order]
    for node in np.flatnonzero(tree.depth >= 2):
        members = classes[tree.start[node]:tree.start[node] + tree.count[node]]
        assert np.all(members == members[0]), node
    assert np.ptp(classes) > 0
    # Without any layer set, the octree is the one built without layers.
    plain = build_octree(p, nrm, radii)
    unset = build_octree(p, nrm, radii, layers=np.zeros(len(p), np.uint32))
    assert all(np.array_equal(getattr(plain, key), getattr(unset, key))
               for key in ('order', 'start', 'skip', 'depth'))
