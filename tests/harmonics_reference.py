"""The nodes' spherical harmonics summed on the host in float64: the obvious reference
for the device's :class:`mi_pcb.node_harmonics.NodeHarmonics` (every node's sum over its
own surfel range, by prefix sums over the Morton-sorted surfels)."""

import numpy as np

from mi_pcb.sh import clamped_cosine_sh


def node_harmonics(octree, normals, radii, radiance, order=None):
    """(sh_area (M, 9), sh_power (M, 3, 9)) of `octree` for surfels in input order (or
    in the `order` given: the identity for a cloud's surfels, already sorted)."""
    order = octree.order if order is None else order
    normal = np.asarray(normals, np.float64)[order]
    area = np.pi * np.asarray(radii, np.float64)[order] ** 2
    lobes = np.stack(clamped_cosine_sh(*normal.T), axis=1) * area[:, None]       # (N, 9)
    light = np.asarray(radiance, np.float64)[order]
    rows = np.concatenate([lobes] + [lobes * light[:, [c]] for c in range(3)], axis=1)
    prefix = np.concatenate([np.zeros((1, rows.shape[1])), np.cumsum(rows, axis=0)])
    sums = prefix[octree.start + octree.count] - prefix[octree.start]
    return sums[:, :9], sums[:, 9:].reshape(-1, 3, 9)
