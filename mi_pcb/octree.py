"""Flat surfel octree, built on the host with numpy (no per-node Python recursion).

Surfels are sorted once by Morton code. Between two neighbours in that order lies a node
boundary of every depth from the first Morton digit in which their codes differ; a
surfel's leaf is its shallowest node of at most ``leaf_size`` surfels, which sliding
minima and maxima of those boundary depths give for all surfels at once. A surfel that
starts a leaf starts a chain of nodes, from the node its boundary opens down to that
leaf, and the chains in Morton order are the nodes in depth-first pre-order. Each node
keeps ``skip``, the index just past its subtree, so that a traversal only moves forward.

Per-surfel work runs over blocks of the input arrays and accumulates into the leaves
(``ufunc.at``). Node sums (area, area-weighted normal, and optionally the spherical
harmonics, which :mod:`mi_pcb.node_harmonics` sums faster on the device) are then
differences of prefix sums over the leaves; node maxima (bounds, largest radius, normal
cone) go up the tree level by level.
"""

from dataclasses import dataclass

import numpy as np

from .sh import clamped_cosine_sh
from .timing import Stopwatch

#: Bits per axis of the Morton code (3 x 21 = 63 bits in a uint64).
MORTON_BITS = 21

#: Default cap on octree levels; deeper nodes that still hold more than ``leaf_size``
#: surfels (coincident points) are cut into leaf-sized chunks instead.
MAX_DEPTH = MORTON_BITS

#: Surfels per block of the per-surfel passes (their temporaries stay in cache).
_BLOCK = 1 << 15

# Spreading 21 bits to every third bit: v = (v | v << s) & mask for s = 32, 16, 8, 4, 2,
# written as v * (2^s + 1) (the shifted copies never overlap, so no bit carries). The last
# step also shifts x by 2 and y by 1, so that the code is the or of the three axes.
_SPREAD = [((1 << 32) + 1, 0x1F00000000FFFF), ((1 << 16) + 1, 0x1F0000FF0000FF),
           ((1 << 8) + 1, 0x100F00F00F00F00F), ((1 << 4) + 1, 0x10C30C30C30C30C3)]
_SPREAD_LAST = (np.array([[5 << 2], [5 << 1], [5]], np.uint64),
                np.array([[0x1249249249249249 << 2], [0x1249249249249249 << 1],
                          [0x1249249249249249]], np.uint64))

# Depth of the Morton digit of a code's highest set bit b (21 - b // 3), by the exponent
# field of the bit as a float64; MORTON_BITS + 1 for no bit (equal codes).
_EXPONENT = np.arange(2048) - 1023
_DIGIT_DEPTH = np.where(_EXPONENT >= 0, MORTON_BITS - np.maximum(_EXPONENT, 0) // 3,
                        MORTON_BITS + 1).astype(np.int8)


def morton_codes(positions, lo, extent):
    """63-bit Morton codes of points (N, 3) inside the cube [lo, lo + extent]^3."""
    grid = np.asarray(positions).T.astype(np.float64, order='C')
    grid -= np.asarray(lo, np.float64)[:, None]
    grid *= (1 << MORTON_BITS) / extent
    np.clip(grid, 0, (1 << MORTON_BITS) - 1, out=grid)
    bits = grid.astype(np.uint64)
    for multiplier, mask in _SPREAD:
        bits *= np.uint64(multiplier)
        bits &= np.uint64(mask)
    bits *= _SPREAD_LAST[0]
    bits &= _SPREAD_LAST[1]
    return np.bitwise_or.reduce(bits, axis=0)


@dataclass
class Octree:
    """Nodes in depth-first order; surfel ranges refer to the Morton-sorted surfels."""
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
    #                         (both None until summed, see build_octree's `harmonics`)

    @property
    def node_count(self):
        return len(self.start)

    ARRAYS = ('order', 'start', 'count', 'skip', 'parent', 'depth', 'is_leaf', 'bbox_min',
              'bbox_max', 'area', 'radius_max', 'normal', 'cone_angle', 'sh_area', 'sh_power')


def build_octree(positions, normals, radii, radiance, leaf_size=8, max_depth=MAX_DEPTH,
                 stopwatch=None, harmonics=True):
    """Builds the octree of N surfels (arrays of shape (N, 3), (N, 3), (N,), (N, 3)).

    `stopwatch` (a :class:`~mi_pcb.timing.Stopwatch`) receives the stages 'octree'
    (sort, topology, bounds, normal cones) and 'SH' (area and power harmonics). Without
    `harmonics` the SH arrays are left as None, for :mod:`mi_pcb.node_harmonics` to
    sum on the device.
    """
    n = len(positions)
    if n == 0:
        raise ValueError('mi_pcb: cannot build an octree of zero surfels')
    if leaf_size < 1:
        raise ValueError(f"mi_pcb: parameter 'leaf_size' must be at least 1 (got {leaf_size})")
    if not 1 <= max_depth <= MORTON_BITS:
        raise ValueError(f"mi_pcb: octree depth cap must lie in [1, {MORTON_BITS}] "
                         f"(got {max_depth})")
    watch = stopwatch if stopwatch is not None else Stopwatch()
    with watch.stage('octree'):
        surfels = _Surfels(positions, normals, radii, radiance)
        order, codes = _morton_order(surfels.morton_codes())
        tree = _Topology(_boundary_depths(codes, max_depth, leaf_size), leaf_size, max_depth)
        leaf = np.empty(n, np.int64)                    # leaf of each input surfel
        leaf[order] = np.repeat(np.arange(len(tree.leaves)), tree.leaf_count)
        area_sums = tree.reduce(surfels.leaf_sums(leaf, len(tree.leaves), _area_rows), np.add)
        normal, degenerate = _mean_normals(area_sums)
        # Bounds of the discs, largest radius and normal cone: one maximum per node.
        leaf_maxima = surfels.leaf_maxima(leaf, normal[tree.leaves])
        leaf_maxima[7] = np.arccos(np.clip(-leaf_maxima[7], -1.0, 1.0))
        maxima = tree.reduce(leaf_maxima, np.maximum, _turn_angles(normal, tree.parent))
        cone = np.where(degenerate, np.float32(np.pi), np.minimum(maxima[7], np.float32(np.pi)))
    sh_area = sh_power = None
    if harmonics:
        with watch.stage('SH'):
            sh = tree.reduce(surfels.leaf_sums(leaf, len(tree.leaves), _harmonics_rows), np.add)
            sh_area, sh_power = sh[:9].T.copy(), sh[9:].T.reshape(-1, 3, 9).copy()
    return Octree(order=order, start=tree.start, count=tree.count, skip=tree.skip,
                  parent=tree.parent, depth=tree.depth, is_leaf=tree.is_leaf,
                  bbox_min=np.ascontiguousarray(-maxima[:3].T),
                  bbox_max=np.ascontiguousarray(maxima[3:6].T), area=area_sums[0].copy(),
                  radius_max=maxima[6].copy(), normal=normal, cone_angle=cone,
                  sh_area=sh_area, sh_power=sh_power)


def _blocks(n):
    """Slices of about _BLOCK items covering range(n)."""
    return [slice(s, min(s + _BLOCK, n)) for s in range(0, n, _BLOCK)]


class _Surfels:
    """The input surfels as float32 arrays, and the passes over them in blocks."""

    def __init__(self, positions, normals, radii, radiance):
        self.positions = np.asarray(positions, np.float32)
        self.normals = np.asarray(normals, np.float32)
        self.radii = np.asarray(radii, np.float32)
        self.radiance = None if radiance is None else np.asarray(radiance, np.float32)

    def morton_codes(self):
        """Morton codes over the bounding cube of the surfels (float64 grid maths)."""
        columns = self.positions.T
        lo = np.array([column.min() for column in columns], np.float64)
        extent = float(max(column.max() - low for column, low in zip(columns, lo)))
        extent = extent * (1.0 + 1e-6) if extent > 0 else 1.0
        codes = np.empty(len(self.positions), np.uint64)
        for block in _blocks(len(codes)):
            codes[block] = morton_codes(self.positions[block], lo, extent)
        return codes

    def leaf_sums(self, leaf, leaf_total, rows_of):
        """Per-leaf sums (K, leaves) float32 of the rows (K, block) that rows_of gives."""
        sums = None
        for block in _blocks(len(leaf)):
            rows = rows_of(self, block)
            if sums is None:
                sums = np.zeros((len(rows), leaf_total), np.float32)
            for row, total in zip(rows, sums):
                np.add.at(total, leaf[block], row)
        return sums

    def leaf_maxima(self, leaf, leaf_normal):
        """Per-leaf maxima (8, leaves) float32 of the discs' -lower corner (0-2) and upper
        corner (3-5), the radius (6) and -cos of the normal to `leaf_normal` (7)."""
        maxima = np.full((8, len(leaf_normal)), -np.inf, np.float32)
        rows = np.empty((8, _BLOCK), np.float32)
        for block in _blocks(len(leaf)):
            position, normal = self.positions[block].T, self.normals[block].T
            radius = self.radii[block]
            rows_b = rows[:, :len(radius)]
            # A disc of radius r and normal n reaches r sqrt(1 - n_a^2) along axis a.
            reach = normal * normal
            np.subtract(1.0, reach, out=reach)
            np.maximum(reach, 0.0, out=reach)
            np.sqrt(reach, out=reach)
            reach *= radius
            np.subtract(reach, position, out=rows_b[0:3])
            np.add(position, reach, out=rows_b[3:6])
            rows_b[6] = radius
            axis = leaf_normal.take(leaf[block], axis=0).T
            np.negative(normal[0] * axis[0] + normal[1] * axis[1] + normal[2] * axis[2],
                        out=rows_b[7])
            for row, best in zip(rows_b, maxima):
                np.maximum.at(best, leaf[block], row)
        return maxima


def _area_rows(surfels, block):
    """Rows summed per node: area (0) and area x normal (1-3)."""
    radius = surfels.radii[block]
    rows = np.empty((4, len(radius)), np.float32)
    np.multiply(np.float32(np.pi) * radius, radius, out=rows[0])
    np.multiply(rows[0], surfels.normals[block].T, out=rows[1:4])
    return rows


def _harmonics_rows(surfels, block):
    """Rows summed per node: SH of area x clamped cosine (0-8) and the same times
    radiance, channel-major (9-35)."""
    area = _area_rows(surfels, block)[0]
    rows = np.empty((36, len(area)), np.float32)
    for k, lobe_k in enumerate(clamped_cosine_sh(*surfels.normals[block].T)):
        np.multiply(lobe_k, area, out=rows[k])
    for c in range(3):
        np.multiply(surfels.radiance[block, c], rows[:9], out=rows[9 + 9 * c:18 + 9 * c])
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
        np.minimum(_DIGIT_DEPTH.take(exponent), max_depth + 1,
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
        self.leaf_count = np.diff(leaf_start, append=n)
        length = chain[leaf_start].astype(np.int64)
        chain_first = np.cumsum(length) - length
        m = int(chain_first[-1] + length[-1])
        self.start = np.repeat(leaf_start, length)
        self.depth = np.repeat((opens[leaf_start] - chain_first).astype(np.int32), length)
        self.depth += np.arange(m, dtype=np.int32)
        self.leaves = chain_first + length - 1
        self.is_leaf = np.zeros(m, bool)
        self.is_leaf[self.leaves] = True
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
        first_child = np.ones(m, bool)
        first_child[chain_first] = False
        last_first_child = np.maximum.accumulate(np.where(first_child[by_depth],
                                                          np.arange(m), 0))
        self.parent = np.empty(m, np.int64)
        self.parent[by_depth] = by_depth[last_first_child] - 1     # the root's: -1
        # A subtree ends at the next node of its level, or where its parent's ends.
        self.skip = np.full(m, m, np.int64)
        bounds = np.searchsorted(depth[by_depth], np.arange(depth.max() + 2))
        self.levels = []
        for d in range(1, len(bounds) - 1):
            nodes = by_depth[bounds[d]:bounds[d + 1]]
            parents = self.parent[nodes]
            self.skip[nodes[:-1]] = nodes[1:]
            self.skip[nodes] = np.minimum(self.skip[nodes], self.skip[parents])
            self.levels.append((nodes, parents))
        self.levels.reverse()

    def reduce(self, leaf_values, ufunc, turn=None):
        """Per-node values (K, M) float32: at a leaf its own (K, leaves), at an inner node
        ufunc (np.add or np.maximum) over its children, the last row of a child
        increased by turn (M,) first, when given."""
        # Leaves take their column, inner nodes an extra one of ufunc's identity.
        column = np.full(len(self.start), leaf_values.shape[1])
        column[self.leaves] = np.arange(leaf_values.shape[1])
        identity = 0.0 if ufunc is np.add else -np.inf
        out = np.pad(leaf_values.astype(np.float32), ((0, 0), (0, 1)),
                     constant_values=identity).take(column, axis=1)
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
