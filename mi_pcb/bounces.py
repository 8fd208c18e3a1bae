"""Multiple bounces inside the point cloud: gather at the surfels, update, repeat.

L_{b+1} = D + albedo / pi x G(L_b), where D is the surfels' direct light and G the
gather (cosine lobe) with node power harmonics re-aggregated from L_b. Which element
each raster pixel sees does not depend on radiance, so only the first bounce walks the
octree; later ones re-integrate the recorded pixels (:func:`~mi_pcb.gather.regather`).
For a converged
solution (``bounces=-1``) the iteration stops when the update is below a tolerance,
or, once the decay ratio of successive updates is stable (stiff cases: albedo near 1),
adds the geometric tail of the remaining updates in closed form:
sum_{m>0} lambda^m Delta_b = Delta_b lambda / (1 - lambda), per RGB channel.
"""

from dataclasses import dataclass, field

import drjit as dr
import mitsuba as mi
import numpy as np

from .gather import gather, regather
from .sh import clamped_cosine_sh

#: Two successive decay-ratio estimates this close (relative) allow the closed-form tail.
RATIO_STABILITY = 0.01

#: Decay ratios are clamped below this (the tail stays finite).
MAX_RATIO = 0.9999


class PowerAggregator:
    """Re-computes the nodes' power harmonics (27 per node) from surfel radiance on the
    device: surfels add into their leaf, then each level adds into its parents."""

    def __init__(self, cloud):
        t = cloud.octree
        n = len(cloud)
        self.node_count = t.node_count
        leaves = np.flatnonzero(t.is_leaf)
        self.leaf = mi.UInt32(np.repeat(leaves, t.count[leaves]).astype(np.uint32))
        nrm = cloud.normals.astype(np.float64)
        lobe = np.stack(clamped_cosine_sh(nrm[:, 0], nrm[:, 1], nrm[:, 2]), axis=1)
        self.lobe = mi.Float((lobe * cloud.areas[:, None]).astype(np.float32).ravel())
        self.levels = []
        for d in range(int(t.depth.max()), 0, -1):
            nodes = np.flatnonzero(t.depth == d)
            self.levels.append((mi.UInt32(nodes.astype(np.uint32)),
                                mi.UInt32(t.parent[nodes].astype(np.uint32))))
        self.surfel_count = n

    def __call__(self, radiance):
        power = dr.zeros(mi.Float, self.node_count * 27)
        lane = dr.arange(mi.UInt32, self.surfel_count * 27)
        i, ck = lane // 27, lane % 27
        c, k = ck // 9, ck % 9
        L = dr.gather(mi.Color3f, radiance, i)
        channel = dr.select(c == 0, L.x, dr.select(c == 1, L.y, L.z))
        value = dr.gather(mi.Float, self.lobe, i * 9 + k) * channel
        dr.scatter_reduce(dr.ReduceOp.Add, power, value, dr.gather(mi.UInt32, self.leaf, i) * 27
                          + ck)
        dr.eval(power)
        for nodes, parents in self.levels:
            lane = dr.arange(mi.UInt32, dr.width(nodes) * 27)
            m, ck = lane // 27, lane % 27
            child = dr.gather(mi.UInt32, nodes, m)
            value = dr.gather(mi.Float, power, child * 27 + ck)
            dr.scatter_reduce(dr.ReduceOp.Add, power, value,
                              dr.gather(mi.UInt32, parents, m) * 27 + ck)
            dr.eval(power)
        return power


@dataclass
class BounceSolution:
    radiance: object            # mi.Color3f per surfel (direct + bounced)
    sh_power: object            # mi.Float, 27 per node, aggregated from `radiance`
    bounces: int = 0            # gathers performed
    ratio: list = field(default_factory=list)   # last decay ratio per channel
    tail: bool = False          # whether the closed-form tail was added


def _area_dot(area, a, b):
    """Per-channel area-weighted inner products sum_i area_i a_i b_i (host floats)."""
    return np.array([dr.sum(area * a[c] * b[c])[0] for c in range(3)], np.float64)


def solve_bounces(host_cloud, settings, bounces, tolerance=1e-3, max_bounces=64):
    """Surfel radiance after `bounces` gathers (-1: converged). `host_cloud` is a
    :class:`~mi_pcb.PointCloud`; `settings` a :class:`~mi_pcb.gather.GatherSettings`."""
    cloud = host_cloud.device()
    direct = cloud.radiance
    if bounces == 0:
        return BounceSolution(radiance=direct, sh_power=cloud.sh_power)
    aggregate = PowerAggregator(host_cloud)
    # Only surfels that reflect need to gather.
    reflecting = np.flatnonzero(host_cloud.albedo.max(axis=1) > 0).astype(np.uint32)
    idx = mi.UInt32(reflecting)
    p = dr.gather(mi.Point3f, cloud.positions, idx)
    n = dr.gather(mi.Vector3f, cloud.normals, idx)
    albedo = dr.gather(mi.Color3f, cloud.albedo, idx)
    area = mi.Float(host_cloud.areas.astype(np.float32))
    L, P = direct, cloud.sh_power
    previous, ratio = None, None
    limit = bounces if bounces > 0 else max_bounces
    solution = BounceSolution(radiance=L, sh_power=P)
    elements = None
    for b in range(1, limit + 1):
        # The first bounce walks the octree and records what each pixel sees; the
        # others re-integrate that with the new radiance.
        if elements is None:
            g = gather(cloud, p, n, settings, radiance=L, sh_power=P, record=True)
            gathered, elements = g.radiance, g.elements
            dr.eval(gathered, elements)
        else:
            gathered = regather(cloud, n, settings, elements, L, P)
        update = dr.zeros(mi.Color3f, cloud.surfel_count)
        dr.scatter(update, albedo * gathered * (1.0 / dr.pi), idx)
        L_new = direct + update
        delta = L_new - L
        L = L_new
        P = aggregate(L)
        dr.eval(L, P)
        solution = BounceSolution(radiance=L, sh_power=P, bounces=b)
        if bounces > 0:
            continue
        change = _area_dot(area, delta, delta)
        size = _area_dot(area, L, L)
        if np.all(change <= (tolerance ** 2) * np.maximum(size, 1e-30)):
            break
        if previous is not None:
            prev_norm = _area_dot(area, previous, previous)
            new_ratio = np.clip(_area_dot(area, delta, previous) / np.maximum(prev_norm, 1e-30),
                                0.0, MAX_RATIO)
            stable = ratio is not None and np.all(
                np.abs(new_ratio - ratio) <= RATIO_STABILITY * np.maximum(new_ratio, 1e-6))
            ratio = new_ratio
            solution.ratio = ratio.tolist()
            if stable:
                factor = mi.Color3f(*(ratio / (1.0 - ratio)).astype(np.float32).tolist())
                L = L + delta * factor
                P = aggregate(L)
                dr.eval(L, P)
                solution = BounceSolution(radiance=L, sh_power=P, bounces=b,
                                          ratio=ratio.tolist(), tail=True)
                break
        previous = delta
    return solution
