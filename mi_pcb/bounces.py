"""Multiple bounces inside the point cloud: gather at the surfels, update, repeat.

L_{b+1} = D + albedo / pi x G(L_b), where D is the surfels' direct light and G the
gather (cosine lobe) with node power harmonics re-aggregated from L_b. Which element
each raster pixel sees does not depend on radiance, so only the first bounce walks the
octree and records what each raster pixel sees; later ones re-integrate the recorded
pixels (:func:`~mi_pcb.gather.regather`).
For a converged
solution (``bounces=-1``) the iteration stops when every surfel's update is within a
tolerance of its own light,
or, once the decay ratio of successive updates is stable (stiff cases: albedo near 1),
adds the geometric tail of the remaining updates in closed form:
sum_{m>0} lambda^m Delta_b = Delta_b lambda / (1 - lambda), per RGB channel.
"""

import warnings
from dataclasses import dataclass, field

import drjit as dr
import mitsuba as mi
import numpy as np

from .gather import gather, index_rotation, regather

#: Two successive decay-ratio estimates lambda this close, relative to 1 - lambda, allow
#: the closed-form tail: the tail factor lambda / (1 - lambda) is then known to ~1 %.
RATIO_STABILITY = 0.01

#: Decay ratios are clamped below this (the tail stays finite).
MAX_RATIO = 0.9999


@dataclass
class BounceSolution:
    radiance: object            # mi.Color3f per surfel (direct + bounced)
    sh_power: object            # mi.Float, 27 per node, aggregated from `radiance`
    light_spread: object = None  # mi.Float per node: the relative spread of `radiance`
                                 # (node_light_spread), for the gather's cut
    bounces: int = 0            # gathers performed
    ratio: list = field(default_factory=list)   # last decay ratio per channel
    tail: bool = False          # whether the closed-form tail was added


def _relative_updates(area, light, delta, pairs):
    """How the update `delta` compares with each surfel's own light L, per channel over the
    surfels lit in it: the largest |delta| / L (a (3,) host array), and for each pair (a, b)
    of mi.Color3f the sum of area_i a_i b_i / L_i^2 (a (pairs, 3) float64 host array), from
    one kernel (float64 sums and the maxima as the bits of non-negative floats, atomics;
    a host read per sum cost a device sync each). Relative to each surfel's own light, so
    that a shaded street's slow updates count, however dark it is and however small."""
    sums = dr.zeros(mi.Float64, 3 * max(len(pairs), 1))
    largest = dr.zeros(mi.UInt32, 3)
    for c in range(3):
        lit = light[c] > 0
        weight = dr.select(lit, mi.Float64(area) / dr.square(mi.Float64(light[c])), 0.0)
        for p, (a, b) in enumerate(pairs):
            dr.scatter_reduce(dr.ReduceOp.Add, sums, weight * mi.Float64(a[c]) * mi.Float64(b[c]),
                              3 * p + c)
        relative = dr.select(lit, dr.abs(delta[c]) / dr.maximum(light[c], 1e-30), 0.0)
        dr.scatter_reduce(dr.ReduceOp.Max, largest, dr.reinterpret_array(mi.UInt32, relative), c)
    dr.eval(sums, largest)
    return (np.asarray(dr.reinterpret_array(mi.Float, largest).numpy(), np.float64),
            sums.numpy().reshape(-1, 3)[:len(pairs)])


def solve_bounces(host_cloud, settings, bounces, tolerance=1e-3, max_bounces=64,
                  caustics=True, delta_surfels=True):
    """Surfel radiance after `bounces` gathers (-1: converged). `host_cloud` is a
    :class:`~mi_pcb.PointCloud`; `settings` a :class:`~mi_pcb.gather.GatherSettings`.
    Without `caustics`, the surfels' direct light leaves out its part by way of mirrors
    and glass (a path that way is longer than max_depth allows). With `delta_surfels`,
    the surfels' gathers follow mirror surfels and refract through glass ones (gather's
    mirror_tint and glass_ior) where the cloud has any: a surfel facing a mirror sees
    the light the mirror reflects, not a black disc (mirror_glass's ceiling was 5-15 %
    dark at max_depth -1 without); without, those discs are black."""
    cloud = host_cloud.device()
    direct, direct_power = cloud.radiance, cloud.sh_power
    if not caustics and host_cloud.has_caustics:
        direct = dr.maximum(cloud.radiance - cloud.caustic, 0.0)
        direct_power = host_cloud.node_harmonics().power(direct)
        dr.eval(direct, direct_power)
    harmonics = host_cloud.node_harmonics()
    direct_spread = harmonics.light_spread(direct)
    if bounces == 0:
        return BounceSolution(radiance=direct, sh_power=direct_power, light_spread=direct_spread)
    # Only surfels that reflect need to gather; with none (black, mirror and glass
    # surfaces only) there is no bounce to compute.
    reflecting = dr.compress(dr.max(cloud.albedo) > 0)
    if dr.width(reflecting) == 0:
        return BounceSolution(radiance=direct, sh_power=direct_power, light_spread=direct_spread)
    position = dr.gather(mi.Point3f, cloud.positions, reflecting)
    normal = dr.gather(mi.Vector3f, cloud.normals, reflecting)
    albedo = dr.gather(mi.Color3f, cloud.albedo, reflecting)
    # Each surfel's raster turned by its own angle: the raster's error in the surfels'
    # light is then noise, not a pattern shared by neighbouring surfels.
    rotation = index_rotation(reflecting)
    area = dr.pi * dr.square(cloud.radii)
    mirror_tint = cloud.mirror if delta_surfels and host_cloud.has_mirrors else None
    glass_ior = cloud.ior if delta_surfels and host_cloud.has_glass else None
    light, power = direct, direct_power
    previous, ratio = None, None
    limit = bounces if bounces > 0 else max_bounces
    solution = BounceSolution(radiance=light, sh_power=power, light_spread=direct_spread)
    elements = None
    for bounce in range(1, limit + 1):
        # The first bounce walks the octree and records what each pixel sees; the
        # others re-integrate that with the new radiance. (Split into bands of raster
        # rows, a lane each, so that a GPU has more lanes than 20 000 surfels, the walk
        # took 27.6 ms for 20.2 on an H200: every band walks most of the octree again;
        # docs/RESULTS.md, 2026-12-24, third session.)
        if elements is None:
            # (The walk's cut reads the direct light's spread; the pixels keep what
            # they saw for the later bounces' light.)
            # (On a GPU the walk runs as a lane per normal class where the surfels are
            # fewer than the lanes it holds: gather.SPLIT_BELOW_LANES.)
            first = gather(cloud, position, normal, settings, radiance=light, sh_power=power,
                           record=True, rotation=rotation, mirror_tint=mirror_tint,
                           glass_ior=glass_ior, light_spread=direct_spread,
                           split=mi.variant().startswith('cuda'))
            gathered, elements = first.radiance, first.elements
            tints, arrivals = first.tints, first.arrivals
            dr.eval(gathered, elements, tints, arrivals)
        else:
            gathered = regather(cloud, normal, settings, elements, light, power,
                                rotation=rotation, tints=tints, arrivals=arrivals)
        update = dr.zeros(mi.Color3f, cloud.surfel_count)
        dr.scatter(update, albedo * gathered * (1.0 / dr.pi), reflecting)
        new_light = direct + update
        delta = new_light - light
        light = new_light
        power = harmonics.power(light)
        dr.eval(light, power)
        solution = BounceSolution(radiance=light, sh_power=power, bounces=bounce)
        if bounces > 0:
            continue
        # Converged when every surfel's update is within the tolerance of its own light.
        # The whole cloud's update against its light let a sunlit field's fast
        # convergence stop the bounces while a shaded street between two walls still
        # gained light: the canyon's walls were 1.4 % short in red after 7 bounces, of 40.
        # The decay ratio: this update against the last one, weighted alike (area over
        # light squared: the slow regions set it once the fast ones have converged).
        pairs = [] if previous is None else [(delta, previous), (previous, previous)]
        largest, cross = _relative_updates(area, light, delta, pairs)
        if np.all(largest <= tolerance):
            break
        if previous is not None:
            new_ratio = np.clip(cross[0] / np.maximum(cross[1], 1e-30), 0.0, MAX_RATIO)
            # The tail's error is d lambda / (1 - lambda)^2 per unit update: a stability test
            # relative to lambda itself accepted lambda 0.988 for 0.989 in the cube furnace
            # (albedo 0.99: 84 instead of 93), so it is measured against 1 - lambda.
            stable = ratio is not None and np.all(
                np.abs(new_ratio - ratio) <= RATIO_STABILITY * np.maximum(1.0 - new_ratio, 1e-6))
            ratio = new_ratio
            solution.ratio = ratio.tolist()
            if stable:
                if np.any(ratio >= MAX_RATIO):
                    # Light that does not decay: no finite solution (albedo 1, closed).
                    _warn_no_convergence(cloud, bounce, ratio)
                # Opaque, not literals: a ratio differs from solve to solve (float64
                # atomics sum in any order on a GPU), and a literal compiled three power
                # kernels anew each time (28 ms of a 64-ms solve on an H100).
                factor = mi.Color3f(*[dr.opaque(mi.Float, f) for f in
                                      (ratio / (1.0 - ratio)).astype(np.float32).tolist()])
                light = light + delta * factor
                power = harmonics.power(light)
                dr.eval(light, power)
                solution = BounceSolution(radiance=light, sh_power=power, bounces=bounce,
                                          ratio=ratio.tolist(), tail=True)
                break
        previous = delta
    else:
        if bounces < 0:
            _warn_no_convergence(cloud, limit, ratio)
    # The camera gathers' cut reads the final light's spread (summed once).
    solution.light_spread = harmonics.light_spread(solution.radiance)
    return solution


def _warn_no_convergence(cloud, limit, ratio):
    """max_depth -1 did not converge (ended at max_bounces, or a decay ratio of 1): say
    why (an albedo of 1 in a closed scene has no finite solution; the result stays
    finite: the bounces computed, or their tail at the largest ratio, MAX_RATIO).
    `cloud` is the DeviceCloud."""
    largest = float(dr.max(dr.max(cloud.albedo))[0])
    decay = '' if ratio is None else f', decay ratio {float(np.max(ratio)):.4f} per bounce'
    warnings.warn(f'mi_pcb: the surfel bounces did not converge after {limit} bounces '
                  f'(largest albedo {largest:.4f}{decay}); the light stays finite but is '
                  'not the solution' + (': an albedo of 1 in a closed scene has none'
                                        if largest >= MAX_RATIO else '; raise max_bounces'),
                  stacklevel=4)
