"""Flat surfel octree, built on the host with numpy (no per-node Python recursion).

Surfels are sorted once by a key whose first digit is their normal's class (the axis and
sign of its largest component, :func:`normal_classes`) and whose others are the Morton
code of their position: the root's children split the surfels by facing, and every
node below holds surfels of one class. A node that held both faces of a thin wall had one
clamped-cosine lobe sum for both, so its light leaked through the wall: a closed room
of walls 2 cm thick under a sky of radiance 10 showed 0.15 inside, where nothing is right
(tests/test_leaks.py). Where some surfels lie under covers of their own facing (the
ceiling above a light panel hung 1 cm below it), the key's second digit is the count of
such covers, their layer, so that no node holds both them and a cover's face: a node
of both sent the mean of the lit face and the dark one hidden behind it (bleeding_room
at 120 000 surfels: the floor's red -1.4 % against path). Between two neighbours in
that order lies a node boundary of every depth from the first digit in which their keys
differ; a surfel's leaf is its shallowest node of at most ``leaf_size`` surfels, which sliding
minima and maxima of those boundary depths give for all surfels at once. A surfel that
starts a leaf starts a chain of nodes, from the node its boundary opens down to that
leaf, and the chains in key order are the nodes in depth-first pre-order. Each node
keeps ``skip``, the index just past its subtree, so that a traversal only moves forward.

Per-surfel work runs over the surfels in key order and accumulates into the leaves
(``ufunc.at``: a leaf's surfels are neighbours there); sums (area, area-weighted normal)
and maxima (bounds, largest radius, normal cone) then go up the tree level by level.
The nodes' spherical harmonics are summed on the device (:mod:`mi_pcb.node_harmonics`).
"""

from dataclasses import dataclass

import numpy as np

from .timing import Stopwatch

#: Bits per axis of the Morton code (3 x 21 = 63 bits in a uint64).
MORTON_BITS = 21

#: Default cap on octree levels; deeper nodes that still hold more than ``leaf_size``
#: surfels (coincident points) are cut into leaf-sized chunks instead.
MAX_DEPTH = MORTON_BITS

#: Largest layer a surfel may have (the sort key's second digit holds it).
MAX_LAYER = 7

#: Surfels per block of the Morton codes and the boundary depths (their temporaries stay
#: in cache).
_BLOCK = 1 << 15

# Morton codes by table: _SPREAD[v] holds the 11 bits of v moved to every third bit;
# the low 11 and high 10 bits of each axis's cell index are looked up and shifted into
# place (x above y above z).
_SPREAD = sum(((np.arange(2048, dtype=np.uint64) >> np.uint64(b)) & np.uint64(1))
              << np.uint64(3 * b) for b in range(11))
_SPREAD_LOW = [_SPREAD << np.uint64(2 - axis) for axis in range(3)]
_SPREAD_HIGH = [_SPREAD << np.uint64(33 + 2 - axis) for axis in range(3)]

# Depth of the Morton digit of a code's highest set bit b (21 - b // 3), by the exponent
# field of the bit as a float64; MORTON_BITS + 1 for no bit (equal codes).
_EXPONENT = np.arange(2048) - 1023
_DIGIT_DEPTH = np.where(_EXPONENT >= 0, MORTON_BITS - np.maximum(_EXPONENT, 0) // 3,
                        MORTON_BITS + 1).astype(np.int8)


def normal_classes(normals):
    """Class 0-5 of unit normals (N, 3): twice the axis of the largest component, plus
    one where it is negative. A class spans at most 54.7 degrees about its axis, and the
    two faces of a wall (n and -n) always fall in different classes."""
    # (Per column: numpy's argmax over rows of 3 is several times slower.) Ties go to
    # the first axis, as argmax's do.
    x, y, z = np.asarray(normals).T
    ax, ay, az = np.abs(x), np.abs(y), np.abs(z)
    on_x = (ax >= ay) & (ax >= az)
    on_xy = on_x | (ay >= az)
    largest = np.where(on_x, x, np.where(on_xy, y, z))
    # The class's bits in bytes (z: 4, y: 2, negative: 1), widened once.
    classes = (~on_xy).view(np.uint8) << 2
    classes |= (on_xy & ~on_x).view(np.uint8) << 1
    classes |= (largest < 0).view(np.uint8)
    return classes.astype(np.uint64)


def sort_keys(codes, classes, layers=None):
    """63-bit sort keys: the normal class as the first digit, then the Morton code's
    first MORTON_BITS - 1 digits. With `layers` (N,) integers 0-7 not all 0, the second
    digit is the layer and the Morton code's first MORTON_BITS - 2 digits follow it."""
    head = classes << np.uint64(3 * (MORTON_BITS - 1))
    if layers is None or not np.any(layers):
        return head | (codes >> np.uint64(3))
    return head | (np.asarray(layers, np.uint64) << np.uint64(3 * (MORTON_BITS - 2))) \
        | (codes >> np.uint64(6))


def morton_codes(positions, lo, extent):
    """63-bit Morton codes of points (N, 3) inside the cube [lo, lo + extent]^3."""
    grid = np.asarray(positions).T.astype(np.float64, order='C')
    grid -= np.asarray(lo, np.float64)[:, None]
    grid *= (1 << MORTON_BITS) / extent
    np.clip(grid, 0, (1 << MORTON_BITS) - 1, out=grid)
    cell = grid.astype(np.int64)
    low = cell & 2047
    cell >>= 11
    codes = _SPREAD_LOW[0].take(low[0], mode='clip')
    for axis in range(3):
        if axis:
            codes |= _SPREAD_LOW[axis].take(low[axis], mode='clip')
        codes |= _SPREAD_HIGH[axis].take(cell[axis], mode='clip')
    return codes


@dataclass
class Octree:
    """Nodes in depth-first order; surfel ranges refer to the surfels sorted by key."""
    order: np.ndarray       # (N,) int64: sorted surfel i is input surfel order[i]
    start: np.ndarray       # (M,) int64: first surfel of the node's subtree
    count: np.ndarray       # (M,) int64: surfels in the subtree
    skip: np.ndarray        # (M,) int64: index just past the subtree
    parent: np.ndarray      # (M,) int64: parent node, -1 for the root
    depth: np.ndarray       # (M,) int32
    is_leaf: np.ndarray     # (M,) bool
    bbox_min: np.ndarray    # (M, 3) float32: bounds of the subtree's discs
    bbox_max: np.ndarray    # (M, 3) float32
    area: np.ndarray        # (M,) float32: total disc area
    radius_max: np.ndarray  # (M,) float32: largest disc radius in the subtree
    normal: np.ndarray      # (M, 3) float32: area-weighted mean normal (unit)
    cone_angle: np.ndarray  # (M,) float32: half-angle bounding all normals around `normal`
    sh_area: np.ndarray     # (M, 9) float32: SH of projected area A max(0, n.w)
    sh_power: np.ndarray    # (M, 3, 9) float32: SH of A L_c max(0, n.w) per RGB channel
    #                         (both None until summed on the device)

    @property
    def node_count(self):
        return len(self.start)

    ARRAYS = ('order', 'start', 'count', 'skip', 'parent', 'depth', 'is_leaf', 'bbox_min',
              'bbox_max', 'area', 'radius_max', 'normal', 'cone_angle', 'sh_area', 'sh_power')


def build_octree(positions, normals, radii, leaf_size=8, max_depth=MAX_DEPTH, layers=None,
                 stopwatch=None):
    """Builds the octree of N surfels (arrays of shape (N, 3), (N, 3), (N,)).

    `layers` (N,) integers 0-MAX_LAYER, optional: the covers of its own facing over each
    surfel (:func:`mi_pcb.solids.hidden_surfels`); where any is not 0, no node below
    the classes holds two layers (but leaf-sized chunks at a depth cap of 1), and every
    surfel's key has one Morton digit fewer (19) for the layer's.

    `stopwatch` (a :class:`~mi_pcb.timing.Stopwatch`) receives the stage 'octree' (sort,
    topology, bounds, normal cones). The spherical harmonics are left as None: the
    device sums them (:mod:`mi_pcb.node_harmonics`).
    """
    n = len(positions)
    if n == 0:
        raise ValueError('mi_pcb: cannot build an octree of zero surfels')
    shapes = tuple(np.shape(a) for a in (positions, normals, radii))
    if shapes != ((n, 3), (n, 3), (n,)):
        raise ValueError(f'mi_pcb: octree positions, normals and radii must have shapes (N, 3), '
                         f'(N, 3) and (N,) (got {shapes})')
    if leaf_size < 1:
        raise ValueError(f"mi_pcb: parameter 'leaf_size' must be at least 1 (got {leaf_size})")
    if not 1 <= max_depth <= MORTON_BITS:
        raise ValueError(f"mi_pcb: octree depth cap must lie in [1, {MORTON_BITS}] "
                         f"(got {max_depth})")
    if layers is not None:
        layers = np.asarray(layers)
        if layers.shape != (n,) or not np.issubdtype(layers.dtype, np.integer) or \
                (n and (layers.min() < 0 or layers.max() > MAX_LAYER)):
            raise ValueError(f'mi_pcb: octree layers must be {n} integers in [0, {MAX_LAYER}] '
                             f'(got shape {layers.shape}, dtype {layers.dtype})')
    if not _all_finite(positions, normals, radii):
        finite = np.isfinite(positions).all(axis=1) & np.isfinite(normals).all(axis=1) & \
            np.isfinite(radii)
        raise ValueError(f'mi_pcb: cannot build an octree of {n - int(finite.sum())} surfels '
                         'whose position, normal or radius is not finite (NaN or Inf)')
    watch = stopwatch if stopwatch is not None else Stopwatch()
    with watch.stage('octree'):
        # One sort by key, then the nodes from the keys alone.
        surfels = _Surfels(positions, normals, radii)
        order, codes = _morton_order(sort_keys(surfels.morton_codes(),
                                               normal_classes(surfels.normals), layers))
        tree = _Topology(_boundary_depths(codes, max_depth, leaf_size), leaf_size, max_depth)
        # The surfels in key order, as columns: each leaf is one run of them.
        position, normals_k, radius = surfels.columns(order)
        # Area and area-weighted normal per node, hence the mean normals.
        area_sums = tree.reduce(tree.leaf_values(_area_rows(normals_k, radius), np.add),
                                np.add)
        normal, degenerate = _mean_normals(area_sums)
        # Bounds of the discs, largest radius and normal cone: one maximum per node; a
        # leaf's cone is its widest surfel normal, a parent's holds its children's cones
        # turned by the angles between their normals and its own.
        leaf_normal = normal.take(tree.leaves, axis=0).T.take(tree.leaf_of_sorted, axis=1)
        leaf_maxima = tree.leaf_values(
            _disc_maxima_rows(position, normals_k, radius, leaf_normal), np.maximum)
        leaf_maxima[7, :-1] = np.arccos(np.clip(-leaf_maxima[7, :-1], -1.0, 1.0))
        maxima = tree.reduce(leaf_maxima, np.maximum, _turn_angles(normal, tree.parent))
        # A node without a mean normal has a cone of every direction.
        cone = np.where(degenerate, np.float32(np.pi), np.minimum(maxima[7], np.float32(np.pi)))
    return Octree(order=order, start=tree.start, count=tree.count, skip=tree.skip,
                  parent=tree.parent, depth=tree.depth, is_leaf=tree.is_leaf,
                  bbox_min=np.negative(maxima[:3].T, order='C'),
                  bbox_max=np.ascontiguousarray(maxima[3:6].T), area=area_sums[0].copy(),
                  radius_max=maxima[6].copy(), normal=normal, cone_angle=cone,
                  sh_area=None, sh_power=None)


def _blocks(n):
    """Slices of about _BLOCK items covering range(n)."""
    return [slice(s, min(s + _BLOCK, n)) for s in range(0, n, _BLOCK)]


class _Surfels:
    """The input surfels as float32 arrays: their Morton codes (in blocks), and their
    columns in key order (whole: about 88 bytes a surfel live while the leaves' sums and
    maxima are made)."""

    def __init__(self, positions, normals, radii):
        self.positions = np.asarray(positions, np.float32)
        self.normals = np.asarray(normals, np.float32)
        self.radii = np.asarray(radii, np.float32)

    def morton_codes(self):
        """Morton codes over the bounding cube of the surfels (float64 grid maths)."""
        lo, hi = self._bounds()
        extent = float((hi - lo).max())
        extent = extent * (1.0 + 1e-6) if extent > 0 else 1.0
        codes = np.empty(len(self.positions), np.uint64)
        for block in _blocks(len(codes)):
            codes[block] = morton_codes(self.positions[block], lo, extent)
        return codes

    def _bounds(self):
        """Lower and upper corner (float64) of the surfel positions."""
        # numpy reduces (N, 3) over its short rows slowly: fold 64 points into each row.
        wide = len(self.positions) // 64 * 64
        head = self.positions[:wide].reshape(-1, 3 * 64)
        tail = self.positions[wide:]
        lo = np.minimum(head.min(axis=0, initial=np.inf).reshape(-1, 3).min(axis=0),
                        tail.min(axis=0, initial=np.inf))
        hi = np.maximum(head.max(axis=0, initial=-np.inf).reshape(-1, 3).max(axis=0),
                        tail.max(axis=0, initial=-np.inf))
        return lo.astype(np.float64), hi.astype(np.float64)

    def columns(self, order):
        """Positions (3, N), normals (3, N) and radii (N,) of the surfels in `order`."""
        return (self.positions.T.take(order, axis=1), self.normals.T.take(order, axis=1),
                self.radii.take(order))


def _all_finite(*arrays):
    """Whether every value of the arrays is finite (flat reductions: numpy reduces
    rows of 3 slowly)."""
    return all(np.isfinite(np.asarray(a)).all() for a in arrays)


def _area_rows(normals, radii):
    """Values (4, N) summed per node: area, and area x normal per axis."""
    rows = np.empty((4, len(radii)), np.float32)
    np.multiply(radii, radii, out=rows[0])
    rows[0] *= np.float32(np.pi)
    np.multiply(normals, rows[0], out=rows[1:])
    return rows


def _disc_maxima_rows(positions, normals, radii, leaf_normal):
    """Values (8, N) maximised per node: the discs' -lower corner (0-2) and upper corner
    (3-5), the radius (6) and -cos of the normal to its leaf's `leaf_normal` (7)."""
    rows = np.empty((8, len(radii)), np.float32)
    # A disc of radius r and normal n reaches r sqrt(1 - n_a^2) along axis a.
    reach = rows[:3]
    np.multiply(normals, normals, out=reach)
    np.subtract(1.0, reach, out=reach)
    np.maximum(reach, 0.0, out=reach)
    np.sqrt(reach, out=reach)
    reach *= radii
    np.add(positions, reach, out=rows[3:6])
    reach -= positions
    rows[6] = radii
    cos = rows[7]
    np.multiply(leaf_normal[0], normals[0], out=cos)
    cos += leaf_normal[1] * normals[1]
    cos += leaf_normal[2] * normals[2]
    np.negative(cos, out=cos)
    return rows


def _morton_order(codes):
    """Stable order of the codes (coincident surfels, two-sided twins, keep one order in
    every run) and the codes in that order. numpy's quicksort (SIMD) is much faster than
    its stable sort on scattered keys; ties then take back their input order."""
    order = np.argsort(codes)
    codes = codes[order]
    tie = codes[1:] == codes[:-1]
    if tie.any():
        in_run = np.flatnonzero(np.append(tie, False) | np.insert(tie, 0, False))
        run = np.cumsum(np.insert(~tie, 0, True))[in_run]
        order[in_run] = np.sort(run * len(codes) + order[in_run]) % len(codes)
    return order, codes


def _boundary_depths(codes, max_depth, pad):
    """boundary[pad + i]: depth from which a node boundary lies between sorted surfels
    i - 1 and i, the depth of the first Morton digit in which their codes differ (capped
    at max_depth + 1); 0 at both ends of the cloud and in the padding beyond them."""
    n = len(codes)
    boundary = np.zeros(n + 1 + 2 * pad, np.int8)
    for block in _blocks(n - 1):
        differ = codes[block.start + 1:block.stop + 1] ^ codes[block]
        # Only the highest set bit matters; clearing each bit below a set one leaves no
        # run of ones that could round the float64 conversion up to the next power of 2.
        lead = differ >> np.uint64(1)
        np.invert(lead, out=lead)
        lead &= differ
        exponent = lead.astype(np.float64).view(np.int64) >> 52
        np.minimum(_DIGIT_DEPTH.take(exponent, mode='clip'), max_depth + 1,
                   out=boundary[pad + 1 + block.start:pad + 1 + block.stop])
    return boundary


class _Topology:
    """The nodes of Morton-sorted surfels in depth-first order, and their levels."""

    def __init__(self, boundary, leaf_size, max_depth):
        pad = leaf_size
        n = len(boundary) - 1 - 2 * pad
        # A surfel's leaf is at the shallowest depth where every window of leaf_size + 1
        # surfels around it holds a boundary of that depth.
        deepest_gap = _sliding(boundary[1:], leaf_size, np.minimum)
        leaf_depth = _sliding(deepest_gap, leaf_size + 1, np.maximum)[:n]
        # The chain of nodes a surfel starts: from the one its boundary opens to its leaf.
        opens = boundary[pad:pad + n]
        chain = np.maximum(np.minimum(leaf_depth, max_depth) - opens + 1, 0).astype(np.int8)
        # Nodes at the depth cap still too full (coincident surfels) are cut into chunks of
        # leaf_size, one leaf each, one level further down.
        too_full = leaf_depth > max_depth
        if too_full.any():
            index = np.arange(n)
            node_start = np.maximum.accumulate(np.where(opens <= max_depth, index, 0))
            chain += too_full & ((index - node_start) % leaf_size == 0)
        # The chains in Morton order are the nodes in depth-first pre-order.
        leaf_start = np.flatnonzero(chain)
        self.leaf_of_sorted = np.cumsum(chain != 0, dtype=np.int32)
        self.leaf_of_sorted -= 1
        length = chain[leaf_start].astype(np.int64)
        chain_first = np.cumsum(length)
        chain_first -= length
        m = int(chain_first[-1] + length[-1])
        self.start = np.repeat(leaf_start, length)
        self.depth = np.repeat((opens[leaf_start] - chain_first).astype(np.int32), length)
        self.depth += np.arange(m, dtype=np.int32)
        self.leaves = chain_first + length - 1
        self.is_leaf = np.zeros(m, bool)
        self.is_leaf[self.leaves] = True
        self.leaf_column = np.full(m, len(leaf_start))     # a node's leaf, or past them
        self.leaf_column[self.leaves] = np.arange(len(leaf_start))
        self._levels(chain_first)
        self.count = np.append(self.start, n)[self.skip] - self.start

    def _levels(self, chain_first):
        """Parent and skip of every node, and per level its nodes and their parents
        (deepest level first)."""
        m = len(self.start)
        depth = self.depth.astype(np.int8)
        by_depth = np.argsort(depth, kind='stable')          # by depth, DFS order within
        # Within a chain each node is the first child of the one before it; a chain's
        # first node is a later child, of the parent of the node before it in its level.
        later_child = np.zeros(m, bool)
        later_child[chain_first] = True
        last_first_child = np.arange(m)
        last_first_child[later_child[by_depth]] = 0
        np.maximum.accumulate(last_first_child, out=last_first_child)
        parents = by_depth.take(last_first_child)
        parents -= 1                                         # the root's: -1
        self.parent = np.empty(m, np.int64)
        self.parent[by_depth] = parents
        # A subtree ends at the next node of its level, or where its parent's ends.
        self.skip = np.full(m, m, np.int64)
        bounds = np.searchsorted(depth[by_depth], np.arange(depth.max() + 2))
        self.levels = []
        for first, end in zip(bounds[1:-1], bounds[2:]):
            nodes, level_parents = by_depth[first:end], parents[first:end]
            skip = np.append(nodes[1:], m)
            np.minimum(skip, self.skip.take(level_parents), out=skip)
            self.skip[nodes] = skip
            self.levels.append((nodes, level_parents))
        self.levels.reverse()

    def leaf_values(self, rows, ufunc):
        """ufunc (np.add or np.maximum) over each leaf's run of `rows` (K, N) float32,
        the values of the surfels in key order: (K, leaves + 1), the last column the
        ufunc's identity (for reduce)."""
        # (ufunc.at on sorted indices: numpy's reduceat over runs is slower.)
        out = np.full((len(rows), len(self.leaves) + 1),
                      0.0 if ufunc is np.add else -np.inf, np.float32)
        for total, values in zip(out, rows):
            ufunc.at(total, self.leaf_of_sorted, values)
        return out

    def reduce(self, leaf_values, ufunc, turn=None):
        """Per-node values (K, M) float32: at a leaf its own (K, leaves + 1, the last
        column ufunc's identity), at an inner node ufunc (np.add or np.maximum) over its
        children, the last row of a child increased by turn (M,) first, when given."""
        out = leaf_values.take(self.leaf_column, axis=1)
        plain = out if turn is None else out[:-1]
        for nodes, parents in self.levels:
            for row in plain:
                ufunc.at(row, parents, row.take(nodes))
            if turn is not None:
                ufunc.at(out[-1], parents, out[-1].take(nodes) + turn.take(nodes))
        return out


def _sliding(values, width, ufunc):
    """ufunc over every window values[i:i + width] (len(values) - width + 1 of them)."""
    out, span = values, 1
    while 2 * span <= width:
        out = ufunc(out[:-span], out[span:])
        span *= 2
    if span < width:
        out = ufunc(out[:-(width - span)], out[width - span:])
    return out


def _mean_normals(sums):
    """Unit area-weighted mean normals (M, 3) of node sums (area, area x normal) and
    where there is none (M,) bool."""
    area, (x, y, z) = sums[0], sums[1:4]
    length = np.sqrt(x * x + y * y + z * z)
    degenerate = length <= 1e-6 * np.maximum(area, 1e-30)
    normal = (sums[1:4] / np.where(length > 0, length, 1.0)).T
    normal[degenerate] = (0.0, 0.0, 1.0)
    return np.ascontiguousarray(normal), degenerate


def _turn_angles(normal, parent):
    """Angle (M,) between each node's normal and its parent's (0 at the root)."""
    turn = np.zeros(len(parent), np.float32)
    child, above = normal[1:].T, normal.take(parent[1:], axis=0).T
    cos = child[0] * above[0] + child[1] * above[1] + child[2] * above[2]
    turn[1:] = np.arccos(np.clip(cos, -1.0, 1.0))
    return turn
