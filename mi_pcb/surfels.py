"""Surfel placement on the device (Dr.Jit): ``area`` and ``camera`` modes.

Both return a :class:`SurfelSamples` of device arrays: where each surfel lies, which
way it faces, how much surface it stands for, and which shape it came from (for its
BSDF and emitter). Lighting is computed afterwards by :mod:`mi_pcb.direct_light`.
"""

from dataclasses import dataclass

import drjit as dr
import mitsuba as mi
import numpy as np

#: Most surfaces one camera ray is followed through.
MAX_LAYERS = 64

#: Grazing hits in camera mode: |cos| is clamped to this, bounding the disc area.
MIN_FOOTPRINT_COS = 0.05

#: Rays per axis of camera mode's pilot pass (measures surfaces crossed per ray).
PILOT_RAYS = 64


@dataclass
class SurfelSamples:
    """Surfels on the device, before lighting."""
    p: object       # mi.Point3f
    n: object       # mi.Normal3f: the side the surfel reflects to
    n_geo: object   # mi.Normal3f: the shape's own normal at p (n or -n)
    uv: object      # mi.Point2f
    area: object    # mi.Float: surface the surfel stands for
    shape: object   # mi.UInt32: registry id of the shape (reinterpret as mi.ShapePtr)

    def __len__(self):
        return dr.width(self.area)


def radical_inverse_2(k):
    """Van der Corput radical inverse in base 2 of uint32 numpy array k, as float64."""
    k = k.astype(np.uint32)
    k = ((k << 16) | (k >> 16)).astype(np.uint32)
    k = (((k & 0x00FF00FF) << 8) | ((k & 0xFF00FF00) >> 8)).astype(np.uint32)
    k = (((k & 0x0F0F0F0F) << 4) | ((k & 0xF0F0F0F0) >> 4)).astype(np.uint32)
    k = (((k & 0x33333333) << 2) | ((k & 0xCCCCCCCC) >> 2)).astype(np.uint32)
    k = (((k & 0x55555555) << 1) | ((k & 0xAAAAAAAA) >> 1)).astype(np.uint32)
    return k.astype(np.float64) / 2.0**32


def allocate_counts(areas, total):
    """Splits `total` over shapes in proportion to area (largest remainder), >= 1 each."""
    areas = np.asarray(areas, np.float64)
    share = areas / areas.sum() * total
    counts = np.floor(share).astype(np.int64)
    left = int(total - counts.sum())
    if left > 0:
        counts[np.argsort(counts - share)[:left]] += 1
    return np.where(areas > 0, np.maximum(counts, 1), 0)


def concat(arrays):
    """Concatenates Dr.Jit arrays of one type (flat or 2/3-vector) along their lanes."""
    first = arrays[0]
    if dr.depth_v(first) == 1:
        return dr.concat(arrays)
    return type(first)(*(dr.concat([a[i] for a in arrays]) for i in range(len(first))))


def _is_instance(shape):
    return shape.class_name() == 'Instance'


def _two_sided(shape_ids):
    """Which surfels lie on a BSDF that reflects diffusely or glossily on its back side."""
    bsdf = dr.reinterpret_array(mi.ShapePtr, shape_ids).bsdf()
    flags = bsdf.flags()
    return mi.has_flag(flags, mi.BSDFFlags.BackSide) & mi.has_flag(flags, mi.BSDFFlags.Smooth)


def _with_back_twins(s):
    """Appends a twin facing -n to every surfel whose material reflects on both sides."""
    twin = dr.compress(_two_sided(s.shape))
    if dr.width(twin) == 0:
        return s

    def cat(x):
        return concat([x, dr.gather(type(x), x, twin)])
    p, n_geo, uv, area, shape = map(cat, (s.p, s.n_geo, s.uv, s.area, s.shape))
    n = concat([s.n, -dr.gather(type(s.n), s.n, twin)])
    return SurfelSamples(p=p, n=n, n_geo=n_geo, uv=uv, area=area, shape=shape)


def sample_area(scene, count):
    """Stratified, area-proportional surfels over every shape (``area`` mode)."""
    shapes = list(scene.shapes())
    if not shapes:
        raise ValueError('mi_pcb: the scene has no shapes to place surfels on')
    instances = [s for s in shapes if _is_instance(s)]
    if instances:
        raise ValueError(f"mi_pcb: surfel_mode='area' cannot sample instances (the scene "
                         f"has {len(instances)}); use surfel_mode='camera'")
    areas = np.array([float(s.surface_area()[0]) for s in shapes])
    counts = allocate_counts(areas, count)

    # Hammersley points per shape, (k + 1/2) / c by the radical inverse of k.
    shape_of = np.repeat(np.arange(len(shapes)), counts)
    first = np.cumsum(counts) - counts
    k = np.arange(len(shape_of)) - first[shape_of]
    c = counts[shape_of]
    u = (k + 0.5) / c
    v = radical_inverse_2(k) + 0.5 / np.exp2(np.ceil(np.log2(np.maximum(c, 2))))

    # One call per shape (not a virtual call over ShapePtr: that would trace the method
    # of every live shape, other scenes' instances included).
    parts = []
    for i, shape in enumerate(shapes):
        rows = np.flatnonzero(shape_of == i)
        if len(rows) == 0:
            continue
        ps = shape.sample_position(0.0, mi.Point2f(mi.Float(u[rows]), mi.Float(v[rows])))
        ids = dr.full(mi.UInt32, dr.reinterpret_array(mi.UInt32, mi.ShapePtr(shape))[0],
                      len(rows))
        # Broadcast fields a shape returns as constants (a rectangle's normal).
        parts.append([x + dr.zeros(type(x), len(rows)) for x in (ps.p, ps.n, ps.uv)] + [ids])
    p, n, uv, shape_ids = (concat([part[k] for part in parts]) for k in range(4))
    area = mi.Float((areas / np.maximum(counts, 1))[shape_of])
    s = SurfelSamples(p=p, n=n, n_geo=n, uv=uv, area=area, shape=shape_ids)
    return _with_back_twins(s)


def _camera_rays(sensor, grid, frustum_scale):
    """Rays through a (w, h) grid over the sensor's frustum enlarged by frustum_scale,
    plus the rays one grid step further in x and in y (for footprints)."""
    w, h = grid
    idx = dr.arange(mi.UInt32, w * h)
    x, y = mi.Float(idx % w), mi.Float(idx // w)
    f = float(frustum_scale)

    def ray_at(dx, dy):
        pos = mi.Point2f(0.5 + ((x + 0.5 + dx) / w - 0.5) * f,
                         0.5 + ((y + 0.5 + dy) / h - 0.5) * f)
        ray, _ = sensor.sample_ray(0.0, 0.5, pos, mi.Point2f(0.5))
        return ray
    rays = ray_at(0, 0), ray_at(1, 0), ray_at(0, 1)
    dr.eval(rays)   # once, not again in every kernel of the march
    return rays


def _march(scene, ray, visit):
    """Follows each ray through every surface it crosses; visit(si, t, hit) per layer."""
    active = dr.full(mi.Bool, True, dr.width(ray.o))
    travelled = dr.zeros(mi.Float, dr.width(ray.o))
    for _ in range(MAX_LAYERS):
        si = scene.ray_intersect(ray, active)
        hit = active & si.is_valid()
        travelled = travelled + dr.select(hit, si.t, 0.0)
        visit(si, travelled, hit)
        ray = si.spawn_ray(ray.d)
        active = hit
        dr.eval(ray, active, travelled)
        if not dr.any(active):
            break


def _count_crossings(scene, ray):
    """Surfaces each ray crosses (at most MAX_LAYERS), in one symbolic loop."""
    width = dr.width(ray.o)

    def body(ray, crossed, active):
        si = scene.ray_intersect(ray, active)
        hit = active & si.is_valid()
        crossed = dr.select(hit, crossed + 1, crossed)
        return si.spawn_ray(ray.d), crossed, hit & (crossed < MAX_LAYERS)

    _, crossed, _ = dr.while_loop(
        state=(mi.Ray3f(ray), dr.zeros(mi.UInt32, width), dr.full(mi.Bool, True, width)),
        cond=lambda ray, crossed, active: active, body=body,
        labels=('ray', 'crossed', 'active'), label='mi_pcb.count_crossings')
    return crossed


def sample_camera(scene, count, frustum_scale):
    """Surfels at every surface crossed by rays through the enlarged frustum (``camera``)."""
    sensors = scene.sensors()
    if not sensors:
        raise ValueError("mi_pcb: surfel_mode='camera' needs a sensor in the scene")
    sensor = sensors[0]
    width, height = sensor.film().crop_size()

    # Pilot pass: surfaces crossed per ray, to reach `count` surfels.
    pilot_w = PILOT_RAYS
    pilot_h = max(1, round(PILOT_RAYS * height / width))
    crossed = _count_crossings(scene, _camera_rays(sensor, (pilot_w, pilot_h),
                                                   frustum_scale)[0])
    per_ray = max(dr.sum(mi.Float(crossed))[0] / (pilot_w * pilot_h), 1e-3)
    rays = max(1.0, count / per_ray)
    grid_w = max(1, round((rays * width / height) ** 0.5))
    grid_h = max(1, round(rays / grid_w))

    ray0, ray_x, ray_y = _camera_rays(sensor, (grid_w, grid_h), frustum_scale)
    parts = []

    def keep(si, t, hit):
        # Footprint of one grid cell at distance t, spread over the tilted surface.
        x0 = ray0(t)
        cell = dr.norm(dr.cross(ray_x(t) - x0, ray_y(t) - x0))
        cos = dr.maximum(dr.abs(dr.dot(ray0.d, si.n)), MIN_FOOTPRINT_COS)
        part = [si.p, si.n, si.uv, cell / cos, dr.reinterpret_array(mi.UInt32, si.shape)]
        dr.eval(part, hit)   # one kernel for the layer's surfels, one for their gathers
        idx = dr.compress(hit)
        if dr.width(idx) == 0:
            return
        parts.append([dr.gather(type(v), v, idx) for v in part])
        dr.eval(parts[-1])
    _march(scene, ray0, keep)
    if not parts:
        raise ValueError("mi_pcb: surfel_mode='camera' found no surface in the sensor's "
                         "enlarged frustum")
    p, n, uv, area, shape = (concat([part[i] for part in parts]) for i in range(5))
    s = SurfelSamples(p=p, n=n, n_geo=n, uv=uv, area=area, shape=shape)
    return _with_back_twins(s)


def sample_surfels(scene, settings):
    """Surfels of `scene` by settings.surfel_mode."""
    if settings.surfel_mode == 'area':
        s = sample_area(scene, settings.surfels)
    else:
        s = sample_camera(scene, settings.surfels, settings.frustum_scale)
    dr.eval(s.p, s.n, s.n_geo, s.uv, s.area, s.shape)
    return s
