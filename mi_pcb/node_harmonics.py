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


class NodeHarmonics:
    """Node sums of the surfels' area (9 per node) and power (27) harmonics.

    `octree` is a :class:`~mi_pcb.octree.Octree`; `normals` (N, 3) and `radii` (N,) are
    host arrays of its surfels in octree order.
    """

    def __init__(self, octree, normals, radii):
        t = octree
        self.node_count = t.node_count
        self.surfel_count = len(radii)
        leaves = np.flatnonzero(t.is_leaf)
        self.leaf = mi.UInt32(np.repeat(leaves, t.count[leaves]).astype(np.uint32))
        self.levels = []
        for d in range(int(t.depth.max()), 0, -1):
            nodes = np.flatnonzero(t.depth == d)
            self.levels.append((mi.UInt32(nodes.astype(np.uint32)),
                                mi.UInt32(t.parent[nodes].astype(np.uint32))))
        # The area-weighted lobe of each surfel, surfel-major (i * 9 + k).
        n = mi.Vector3f(np.asarray(normals, np.float32).T)
        r = mi.Float(np.asarray(radii, np.float32))
        index = dr.arange(mi.UInt32, self.surfel_count) * SH_COEFFS
        self.lobe = dr.zeros(mi.Float, self.surfel_count * SH_COEFFS)
        for k, lobe_k in enumerate(clamped_cosine_sh(n.x, n.y, n.z)):
            dr.scatter(self.lobe, lobe_k * (dr.pi * r * r), index + k)
        dr.eval(self.lobe)

    def _sum(self, values, width):
        """Per-node sums of `width` values per surfel (mi.Float, surfel-major)."""
        sums = dr.zeros(mi.Float, self.node_count * width)
        lane = dr.arange(mi.UInt32, self.surfel_count * width)
        dr.scatter_reduce(dr.ReduceOp.Add, sums, values,
                          dr.gather(mi.UInt32, self.leaf, lane // width) * width
                          + lane % width)
        dr.eval(sums)
        for nodes, parents in self.levels:
            lane = dr.arange(mi.UInt32, dr.width(nodes) * width)
            m, c = lane // width, lane % width
            value = dr.gather(mi.Float, sums, dr.gather(mi.UInt32, nodes, m) * width + c)
            dr.scatter_reduce(dr.ReduceOp.Add, sums, value,
                              dr.gather(mi.UInt32, parents, m) * width + c)
            dr.eval(sums)
        return sums

    def area(self):
        """SH of the projected area, 9 per node (mi.Float)."""
        return self._sum(self.lobe, SH_COEFFS)

    def power(self, radiance):
        """SH of area x radiance per channel, 27 per node, channel-major (c * 9 + k),
        for surfel radiance `radiance` (mi.Color3f)."""
        lane = dr.arange(mi.UInt32, self.surfel_count * 3 * SH_COEFFS)
        i, ck = lane // (3 * SH_COEFFS), lane % (3 * SH_COEFFS)
        c, k = ck // SH_COEFFS, ck % SH_COEFFS
        L = dr.gather(mi.Color3f, radiance, i)
        channel = dr.select(c == 0, L.x, dr.select(c == 1, L.y, L.z))
        return self._sum(dr.gather(mi.Float, self.lobe, i * SH_COEFFS + k) * channel,
                         3 * SH_COEFFS)
