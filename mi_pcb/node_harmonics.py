"""Spherical harmonics of the octree nodes, summed on the device.

Every surfel has its area-weighted clamped-cosine lobe (9 coefficients), or that times
its radiance per RGB channel (27). A node's surfels are one contiguous range in octree
order, so a node's sum is the difference of two entries of one float64 prefix sum over
the surfels (per coefficient): a scan and a gather, whatever the tree's depth.
:func:`mi_pcb.octree.build_octree` sums the same in numpy on the host; the bake and the
bounces use this one.
"""

import drjit as dr
import mitsuba as mi

from .sh import SH_COEFFS, clamped_cosine_sh


def node_sums(values, width, start, count):
    """Per-node sums (mi.Float64, node-major: node * width + j) of `width` values per
    surfel, given coefficient-major (j * N + i), over each node's surfel range
    [start, start + count) (mi.UInt32 per node, as :func:`mi_pcb.point_cloud.node_ranges`)."""
    # One exclusive float64 prefix sum over every coefficient's run of surfels (one
    # trailing slot so that the last range has an end); float32 would lose the small
    # nodes' sums in the large partial sums.
    prefix = dr.prefix_sum(dr.concat([mi.Float64(values), mi.Float64(0.0)]))
    lane = dr.arange(mi.UInt32, dr.width(start) * width)
    node, coefficient = lane // width, lane % width
    base = coefficient * dr.opaque(mi.UInt32, dr.width(values) // width)
    first = base + dr.gather(mi.UInt32, start, node)
    return dr.gather(mi.Float64, prefix, first + dr.gather(mi.UInt32, count, node)) \
        - dr.gather(mi.Float64, prefix, first)


class NodeHarmonics:
    """Node sums of the surfels' area (9 per node) and power (27) harmonics.

    `normals` (mi.Vector3f) and `radii` (mi.Float) are the device arrays of an octree's
    surfels in octree order, `ranges` its nodes' surfel ranges on the device
    (:func:`mi_pcb.point_cloud.node_ranges`).
    """

    def __init__(self, normals, radii, ranges):
        self.surfel_count = dr.width(radii)
        # Each node's surfel range [start, start + count) in octree order.
        self.start, self.count = ranges
        # The area-weighted lobe of each surfel, coefficient-major (k * N + i).
        self.lobe = dr.zeros(mi.Float, self.surfel_count * SH_COEFFS)
        surfel = dr.arange(mi.UInt32, self.surfel_count)
        for k, lobe_k in enumerate(clamped_cosine_sh(normals.x, normals.y, normals.z)):
            dr.scatter(self.lobe, lobe_k * (dr.pi * radii * radii),
                       surfel + k * self.surfel_count)
        dr.eval(self.lobe)

    def _sum(self, values, width):
        """Per-node sums (mi.Float, node-major: node * width + j) of `width` values per
        surfel, given coefficient-major (j * N + i) as a float32 array."""
        sums = mi.Float(node_sums(values, width, self.start, self.count))
        dr.eval(sums)
        return sums

    def area(self):
        """SH of the projected area, 9 per node (mi.Float)."""
        return self._sum(self.lobe, SH_COEFFS)

    def power(self, radiance):
        """SH of area x radiance per channel, 27 per node, channel-major (c * 9 + k),
        for surfel radiance `radiance` (mi.Color3f)."""
        n = dr.opaque(mi.UInt32, self.surfel_count)
        lane = dr.arange(mi.UInt32, self.surfel_count * 3 * SH_COEFFS)
        # Coefficient-major: lane = (c * 9 + k) * N + i.
        slot, surfel = lane // n, lane % n
        channel, coefficient = slot // SH_COEFFS, slot % SH_COEFFS
        light = dr.gather(mi.Color3f, radiance, surfel)
        light_channel = dr.select(channel == 0, light.x,
                                  dr.select(channel == 1, light.y, light.z))
        return self._sum(dr.gather(mi.Float, self.lobe, coefficient * n + surfel)
                         * light_channel, 3 * SH_COEFFS)
