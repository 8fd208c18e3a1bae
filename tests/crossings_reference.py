"""The surfel march's slow obvious twin: one ray_intersect per layer, traced and
evaluated layer by layer (what mi_pcb.surfels did before its symbolic loop)."""

import drjit as dr
import mitsuba as mi

from mi_pcb.surfels import MAX_LAYERS, concat, see_through_flags


def crossings_by_layer(scene, ray, bundle, keep):
    """[p, n, uv, area, shape id, bundle] of the kept crossings, layer by layer, or None."""
    parts = []
    for _ in range(MAX_LAYERS):
        si = scene.ray_intersect(ray)
        hit = si.is_valid()
        kept, area = keep(si.p, si.n, bundle)
        kept &= ~see_through_flags(si.bsdf().flags())
        part = [si.p, si.n, si.uv, area, dr.reinterpret_array(mi.UInt32, si.shape), bundle]
        idx = dr.compress(hit & kept)
        if dr.width(idx) > 0:
            parts.append([dr.gather(type(v), v, idx) for v in part])
        idx = dr.compress(hit)
        if dr.width(idx) == 0:
            break
        ray = dr.gather(mi.Ray3f, si.spawn_ray(ray.d), idx)
        bundle = dr.gather(mi.UInt32, bundle, idx)
    if not parts:
        return None
    return [concat([part[i] for part in parts]) for i in range(6)]
