"""Flat surfel octree, built on the host with numpy (no per-node Python recursion).

Surfels are sorted once by Morton code; the nodes of each level are the runs of equal
code prefixes among the surfels of the level above's split nodes. Nodes are stored in
depth-first order (sorting by first surfel, then depth, gives exactly pre-order) and
each keeps ``skip``, the index just past its subtree, so that a traversal only moves
forward. Aggregates (bounds, area, normal cone, and optionally the spherical
harmonics, which :mod:`mi_pcb.node_harmonics` sums faster on the device) are reduced
over the leaves' surfel ranges and then up the tree level by level.
"""

from dataclasses import dataclass

from .timing import Stopwatch

import numpy as np

from .sh import clamped_cosine_sh

#: Bits per axis of the Morton code (3 x 21 = 63 bits in a uint64).
MORTON_BITS = 21

#: Default cap on octree levels; deeper nodes that still hold more than ``leaf_size``
#: surfels (coincident points) are cut into leaf-sized chunks instead.
MAX_DEPTH = MORTON_BITS


def _spread_bits(v):
    """Inserts two zero bits between the low 21 bits of each uint64 in v."""
    v = v & np.uint64(0x1FFFFF)
    v = (v | (v << np.uint64(32))) & np.uint64(0x1F00000000FFFF)
    v = (v | (v << np.uint64(16))) & np.uint64(0x1F0000FF0000FF)
    v = (v | (v << np.uint64(8))) & np.uint64(0x100F00F00F00F00F)
    v = (v | (v << np.uint64(4))) & np.uint64(0x10C30C30C30C30C3)
    v = (v | (v << np.uint64(2))) & np.uint64(0x1249249249249249)
    return v


def morton_codes(positions, lo, extent):
    """63-bit Morton codes of points inside the cube [lo, lo + extent]^3."""
    scale = (1 << MORTON_BITS) / extent
    q = np.floor((positions - lo) * scale)
    q = np.clip(q, 0, (1 << MORTON_BITS) - 1).astype(np.uint64)
    return ((_spread_bits(q[:, 0]) << np.uint64(2)) | (_spread_bits(q[:, 1]) << np.uint64(1))
            | _spread_bits(q[:, 2]))


def _ranges_to_indices(starts, counts):
    """Concatenation of arange(s, s + c) for each range."""
    total = int(counts.sum())
    offsets = np.repeat(starts - (np.cumsum(counts) - counts), counts)
    return np.arange(total, dtype=np.int64) + offsets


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


def _node_ranges(codes, leaf_size, max_depth):
    """Surfel ranges and depths of all nodes, level by level (unordered)."""
    n = len(codes)
    starts, counts = np.zeros(1, np.int64), np.full(1, n, np.int64)
    all_starts, all_counts, all_depths = [starts], [counts], [np.zeros(1, np.int32)]
    split = counts > leaf_size
    depth = 0
    # Each pass opens the split nodes of the last level into their non-empty octants.
    while depth < max_depth and split.any():
        depth += 1
        idx = _ranges_to_indices(starts[split], counts[split])
        key = codes[idx] >> np.uint64(3 * (MORTON_BITS - depth))
        first = np.ones(len(idx), bool)
        first[1:] = key[1:] != key[:-1]
        loc = np.flatnonzero(first)
        starts, counts = idx[loc], np.diff(np.append(loc, len(idx)))
        split = counts > leaf_size
        all_starts.append(starts)
        all_counts.append(counts)
        all_depths.append(np.full(len(starts), depth, np.int32))
    # Nodes at the depth cap that are still too full (coincident surfels) are cut
    # into chunks of leaf_size, one leaf each, one level further down.
    if split.any():
        full_starts, full_counts = starts[split], counts[split]
        chunks = (full_counts + leaf_size - 1) // leaf_size
        first = np.repeat(full_starts, chunks)
        k = _ranges_to_indices(np.zeros(len(chunks), np.int64), chunks)
        chunk_starts = first + k * leaf_size
        chunk_ends = np.minimum(chunk_starts + leaf_size, np.repeat(full_starts + full_counts,
                                                                    chunks))
        all_starts.append(chunk_starts)
        all_counts.append(chunk_ends - chunk_starts)
        all_depths.append(np.full(len(chunk_starts), depth + 1, np.int32))
    return np.concatenate(all_starts), np.concatenate(all_counts), np.concatenate(all_depths)


class _Levels:
    """Child-to-parent groups per depth, deepest first, for bottom-up reductions."""

    def __init__(self, depth):
        order = np.argsort(depth.astype(np.int16), kind='stable')   # by depth, DFS within
        bounds = np.searchsorted(depth[order], np.arange(depth.max() + 2))
        by_depth = [order[bounds[d]:bounds[d + 1]] for d in range(depth.max() + 1)]
        self.parent = np.full(len(depth), -1, np.int64)
        self.groups = []
        for d in range(1, len(by_depth)):
            above, nodes = by_depth[d - 1], by_depth[d]
            # The parent is the last node one level up that precedes the node in DFS order.
            parents = above[np.searchsorted(above, nodes) - 1]
            self.parent[nodes] = parents
            group_start = np.flatnonzero(np.concatenate(([True], parents[1:] != parents[:-1])))
            self.groups.append((nodes, parents[group_start], group_start))
        self.groups.reverse()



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
        tree = _Topology(positions, leaf_size, max_depth)
        s = _SortedSurfels(tree.order, positions, normals, radii, radiance if harmonics else None)
        # Bounds of the discs, not just of their centres, and the largest radius: one
        # maximum over (-lower corner, upper corner, radius).
        ext = s.r * np.sqrt(np.maximum(0.0, 1.0 - s.n * s.n))
        bounds = tree.reduce(np.concatenate((ext - s.p, s.p + ext, s.r[None])), np.maximum)
        bbox_min, bbox_max, radius_max = -bounds[:3].T, bounds[3:6].T, bounds[6]
        area_rows = _area_rows(s)
        sums = tree.reduce(area_rows, np.add)
        area, nsum = sums[0], sums[1:4].T
        normal, cone = _normal_cones(tree, s, area, nsum)
    sh_area = sh_power = None
    if harmonics:
        with watch.stage('SH'):
            sums = tree.reduce(_harmonics_rows(s, area_rows[0]), np.add)
            sh_area, sh_power = sums[:9].T.copy(), sums[9:].T.reshape(-1, 3, 9).copy()
    return Octree(order=tree.order, start=tree.start, count=tree.count, skip=tree.skip,
                  parent=tree.levels.parent, depth=tree.depth, is_leaf=tree.is_leaf,
                  bbox_min=bbox_min.copy(), bbox_max=bbox_max.copy(), area=area.copy(),
                  radius_max=radius_max, normal=normal, cone_angle=cone, sh_area=sh_area,
                  sh_power=sh_power)


class _Topology:
    """Morton order of the surfels and the nodes in depth-first order."""

    def __init__(self, positions, leaf_size, max_depth):
        # One sort by Morton code over the bounding cube of the surfels.
        positions = np.asarray(positions, np.float32)
        lo = positions.min(axis=0).astype(np.float64)
        extent = float((positions.max(axis=0) - lo).max())
        extent = extent * (1.0 + 1e-6) if extent > 0 else 1.0
        codes = morton_codes(positions, lo, extent)
        # Stable, so that coincident surfels (two-sided twins) keep one order in every run.
        self.order = np.argsort(codes, kind='stable')
        starts, counts, depths = _node_ranges(codes[self.order], leaf_size, max_depth)
        # Depth-first order: by first surfel, ancestors (smaller depth) first.
        dfs = np.argsort(starts * (MAX_DEPTH + 2) + depths)
        self.start, self.count, self.depth = starts[dfs], counts[dfs], depths[dfs]
        self.skip = np.searchsorted(self.start, self.start + self.count, side='left')
        self.is_leaf = np.zeros(len(self.start), bool)
        self.is_leaf[:-1] = self.skip[:-1] == np.arange(1, len(self.start))
        self.is_leaf[-1] = True
        self.levels = _Levels(self.depth)
        self.leaves = np.flatnonzero(self.is_leaf)
        self.leaf_start = self.start[self.leaves]   # leaves partition [0, n) in order

    def reduce(self, rows, ufunc):
        """ufunc over every node's surfels of per-surfel rows (K, n): (K, M) float32."""
        out = np.zeros((len(rows), len(self.start)), np.float32)
        out[:, self.leaves] = ufunc.reduceat(rows, self.leaf_start, axis=1)
        for nodes, parents, group_start in self.levels.groups:
            out[:, parents] = ufunc.reduceat(out[:, nodes], group_start, axis=1)
        return out


class _SortedSurfels:
    """Surfel attributes in Morton order, component-major rows of float32."""

    def __init__(self, order, positions, normals, radii, radiance):
        def rows(a):
            return np.ascontiguousarray(np.asarray(a, np.float32)[order].T)
        self.p, self.n = rows(positions), rows(normals)
        self.rad = None if radiance is None else rows(radiance)
        self.r = np.asarray(radii, np.float32)[order]


def _area_rows(s):
    """Per-surfel rows summed per node: area (0) and area x normal (1-3)."""
    rows = np.empty((4, len(s.r)), np.float32)
    rows[0] = np.float32(np.pi) * s.r * s.r
    np.multiply(rows[0], s.n, out=rows[1:4])
    return rows


def _harmonics_rows(s, area):
    """Per-surfel rows summed per node: SH of area x clamped cosine (0-8) and the same
    times radiance, channel-major (9-35)."""
    rows = np.empty((36, len(area)), np.float32)
    for k, lobe_k in enumerate(clamped_cosine_sh(s.n[0], s.n[1], s.n[2])):
        np.multiply(lobe_k, area, out=rows[k])
    for c in range(3):
        np.multiply(s.rad[c], rows[:9], out=rows[9 + 9 * c:18 + 9 * c])
    return rows


def _normal_cones(tree, s, area, nsum):
    """Unit mean normals and half-angles bounding every normal below each node."""
    nlen = np.linalg.norm(nsum, axis=1)
    degenerate = nlen <= 1e-6 * np.maximum(area, 1e-30)
    normal = np.where(degenerate[:, None], np.float32([0.0, 0.0, 1.0]),
                      nsum / np.where(nlen > 0, nlen, 1.0)[:, None]).astype(np.float32)
    # Exact over each leaf's surfels, then enlarged bottom-up.
    cone = np.zeros(len(area), np.float32)
    leaves = tree.leaves
    leaf_normal = np.repeat(normal[leaves].T, tree.count[leaves], axis=1)
    cos_leaf = np.minimum.reduceat((s.n * leaf_normal).sum(axis=0), tree.leaf_start)
    cone[leaves] = np.arccos(np.clip(cos_leaf, -1.0, 1.0))
    for nodes, parents, group_start in tree.levels.groups:
        cos_pc = (normal[nodes] * normal[tree.levels.parent[nodes]]).sum(axis=1)
        cone[parents] = np.maximum.reduceat(np.arccos(np.clip(cos_pc, -1.0, 1.0))
                                            + cone[nodes], group_start)
    cone = np.where(degenerate, np.float32(np.pi), np.minimum(cone, np.float32(np.pi)))
    return normal, cone.astype(np.float32)
