"""Spherical harmonics of the octree nodes, summed on the device.

Every surfel adds its area-weighted clamped-cosine lobe (9 coefficients), or that times
its radiance per RGB channel (27), into its leaf; then each level adds into its parents,
deepest first (one scatter-add per level). :func:`mi_pcb.octree.build_octree` sums the
same in numpy on the host; the bake and the bounces use this one.
"""

import drjit as dr
import mitsuba as mi
import numpy as np

from .sh import SH_COEFFS, clamped_cosine_sh
from .transfers import to_device


class NodeHarmonics:
    """Node sums of the surfels' area (9 per node) and power (27) harmonics.

    `octree` is a :class:`~mi_pcb.octree.Octree`; `normals` (mi.Vector3f) and `radii`
    (mi.Float) are the device arrays of its surfels in octree order.
    """

    def __init__(self, octree, normals, radii):
        self.node_count = octree.node_count
        self.surfel_count = dr.width(radii)
        # Each surfel's leaf; the nodes sorted by depth with their parents, and where
        # each depth's nodes start in that order (uploaded once, sliced on the device).
        leaves = np.flatnonzero(octree.is_leaf)
        self.leaf = to_device(mi.UInt32, np.repeat(leaves, octree.count[leaves]).astype(np.uint32),
                              'leaf')
        by_depth = np.argsort(octree.depth, kind='stable')
        self.level_nodes = to_device(mi.UInt32, by_depth.astype(np.uint32), 'level_nodes')
        self.level_parents = to_device(
            mi.UInt32, np.maximum(octree.parent[by_depth], 0).astype(np.uint32), 'level_parents')
        level_start = np.searchsorted(octree.depth[by_depth], np.arange(octree.depth.max() + 2))
        # (first slot, node count) per level, deepest first (children before parents).
        self.levels = [(int(level_start[depth]), int(level_start[depth + 1] - level_start[depth]))
                       for depth in range(int(octree.depth.max()), 0, -1)]
        # The area-weighted lobe of each surfel, surfel-major (i * 9 + k).
        surfel_slot = dr.arange(mi.UInt32, self.surfel_count) * SH_COEFFS
        self.lobe = dr.zeros(mi.Float, self.surfel_count * SH_COEFFS)
        for k, lobe_k in enumerate(clamped_cosine_sh(normals.x, normals.y, normals.z)):
            dr.scatter(self.lobe, lobe_k * (dr.pi * radii * radii), surfel_slot + k)
        dr.eval(self.lobe)

    def _sum(self, values, width):
        """Per-node sums of `width` values per surfel (mi.Float, surfel-major)."""
        sums = dr.zeros(mi.Float, self.node_count * width)
        lane = dr.arange(mi.UInt32, self.surfel_count * width)
        dr.scatter_reduce(dr.ReduceOp.Add, sums, values,
                          dr.gather(mi.UInt32, self.leaf, lane // width) * width
                          + lane % width)
        dr.eval(sums)
        # Each level adds into its parents, deepest first.
        for first, count in self.levels:
            lane = dr.arange(mi.UInt32, count * width)
            # The level's first slot is opaque: one kernel for every level, not one each.
            slot = dr.opaque(mi.UInt32, first) + lane // width
            coefficient = lane % width
            node = dr.gather(mi.UInt32, self.level_nodes, slot)
            parent = dr.gather(mi.UInt32, self.level_parents, slot)
            value = dr.gather(mi.Float, sums, node * width + coefficient)
            dr.scatter_reduce(dr.ReduceOp.Add, sums, value, parent * width + coefficient)
            dr.eval(sums)
        return sums

    def area(self):
        """SH of the projected area, 9 per node (mi.Float)."""
        return self._sum(self.lobe, SH_COEFFS)

    def power(self, radiance):
        """SH of area x radiance per channel, 27 per node, channel-major (c * 9 + k),
        for surfel radiance `radiance` (mi.Color3f)."""
        lane = dr.arange(mi.UInt32, self.surfel_count * 3 * SH_COEFFS)
        surfel, slot = lane // (3 * SH_COEFFS), lane % (3 * SH_COEFFS)
        channel, coefficient = slot // SH_COEFFS, slot % SH_COEFFS
        light = dr.gather(mi.Color3f, radiance, surfel)
        light_channel = dr.select(channel == 0, light.x,
                                  dr.select(channel == 1, light.y, light.z))
        return self._sum(dr.gather(mi.Float, self.lobe, surfel * SH_COEFFS + coefficient)
                         * light_channel, 3 * SH_COEFFS)
