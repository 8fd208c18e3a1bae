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

#: A node's light variance is E[|L|^2] - |E[L]|^2 of one float64 prefix sum over the
#: whole cloud's five columns (area, area x RGB, area x |L|^2) end to end, the light in
#: units of its area-weighted RMS over the cloud: the rounding of a node's sums is then
#: about 1e-16 times five times the cloud's area, whatever the light's scale, and a
#: variance not above this times the cloud's area over the node's is not resolved and
#: counts as none (the node's light as uniform: the cut before spreads were measured).
#: (In the light's own units the columns' rounding swamped the variance of light below
#: about 1e-3: uniform nodes got spreads and dim scenes lost the cut.)
LIGHT_PRECISION = 1e-9


def node_sums(values, width, start, count):
    """Per-node sums (mi.Float64, node-major: node * width + j) of `width` values per
    surfel, given coefficient-major (j * N + i), over each node's surfel range
    [start, start + count) (mi.UInt32 per node, as :func:`mi_pcb.point_cloud.node_ranges`)."""
    # One inclusive float64 prefix sum over every coefficient's run of surfels: a range's
    # sum is its last entry less the one before its first (none before the very first);
    # float32 would lose the small nodes' sums in the large partial sums. (An exclusive
    # sum needed a trailing slot, whose concatenation compiled the surfel count in as a
    # literal: a kernel for every new cloud size, two launches for every sum.)
    total = dr.cumsum(mi.Float64(values))
    lane = dr.arange(mi.UInt32, dr.width(start) * width)
    node, coefficient = lane // width, lane % width
    base = coefficient * dr.opaque(mi.UInt32, dr.width(values) // width)
    first = base + dr.gather(mi.UInt32, start, node)
    size = dr.gather(mi.UInt32, count, node)
    last = dr.gather(mi.Float64, total, first + size - 1, size > 0)
    before = dr.gather(mi.Float64, total, first - 1, (first > 0) & (size > 0))
    return last - before


def node_light_spread(radiance, radii, start, count):
    """Per node (mi.Float), the relative spread of its surfels' light: the area-weighted
    standard deviation of their radiance (RGB as a vector) over the norm of its
    area-weighted mean, sqrt(sum_c Var_c / sum_c mean_c^2), from one float64 prefix sum
    over each node's surfel range [start, start + count) (as :func:`node_sums`). 0 for a
    node that sends nothing or whose variance the sums do not resolve
    (LIGHT_PRECISION): never NaN or infinite. `radiance` (mi.Color3f) and `radii`
    (mi.Float) per surfel in octree order."""
    def columns(surfel):
        """Area and light of the surfels `surfel` (mi.UInt32), in float64."""
        r = mi.Float64(dr.gather(mi.Float, radii, surfel))
        light = [mi.Float64(c) for c in dr.gather(mi.Color3f, radiance, surfel)]
        return r * r, light, light[0] * light[0] + light[1] * light[1] + light[2] * light[2]

    # The light in units of its area-weighted RMS over the cloud (a ratio is unchanged
    # by it; see LIGHT_PRECISION): the cloud's sum of area x |L|^2 is then its area.
    area, _, square = columns(dr.arange(mi.UInt32, dr.width(radii)))   # pi cancels
    whole = dr.sum(area)
    mean_square = dr.sum(area * square) / dr.maximum(whole, 1e-300)
    unit = dr.select(mean_square > 0, dr.rsqrt(dr.maximum(mean_square, 1e-300)), 0.0)
    # The five columns (area, area x RGB, area x |L|^2) end to end, column-major
    # (j * N + i), the surfel count opaque (one kernel for every cloud size).
    width = 5
    n = dr.opaque(mi.UInt32, dr.width(radii))
    lane = dr.arange(mi.UInt32, dr.width(radii) * width)
    column, surfel = lane // n, lane % n
    a, light, square = columns(surfel)
    value = dr.select(column == 0, a, a * square * dr.square(unit))
    for c in range(3):
        value = dr.select(column == 1 + c, a * light[c] * unit, value)
    sums = node_sums(value, width, start, count)
    node = dr.arange(mi.UInt32, dr.width(start))
    total = dr.gather(mi.Float64, sums, node * width)
    safe = dr.maximum(total, 1e-300)
    mean = [dr.gather(mi.Float64, sums, node * width + 1 + c) / safe for c in range(3)]
    mean2 = mean[0] * mean[0] + mean[1] * mean[1] + mean[2] * mean[2]
    variance = dr.gather(mi.Float64, sums, node * width + 4) / safe - mean2
    resolved = (total > 0) & (mean2 > 0) & (variance > LIGHT_PRECISION * whole / safe)
    spread = mi.Float(dr.select(resolved, dr.sqrt(dr.maximum(variance, 0.0) /
                                                  dr.maximum(mean2, 1e-300)), 0.0))
    dr.eval(spread)
    return spread


class NodeHarmonics:
    """Node sums of the surfels' area (9 per node) and power (27) harmonics.

    `normals` (mi.Vector3f) and `radii` (mi.Float) are the device arrays of an octree's
    surfels in octree order, `ranges` its nodes' surfel ranges on the device
    (:func:`mi_pcb.point_cloud.node_ranges`).
    """

    def __init__(self, normals, radii, ranges):
        self.surfel_count = dr.width(radii)
        self.radii = radii
        # Each node's surfel range [start, start + count) in octree order.
        self.start, self.count = ranges
        # The area-weighted lobe of each surfel, coefficient-major (k * N + i), in one
        # kernel (a scatter per coefficient ran a kernel each).
        area = dr.pi * radii * radii
        self.lobe = dr.ravel(mi.ArrayXf([lobe_k * area for lobe_k in
                                         clamped_cosine_sh(normals.x, normals.y, normals.z)]),
                             order='C')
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

    def light_spread(self, radiance):
        """Per node, the relative spread of its surfels' radiance `radiance`
        (:func:`node_light_spread`; mi.Float)."""
        return node_light_spread(radiance, self.radii, self.start, self.count)
