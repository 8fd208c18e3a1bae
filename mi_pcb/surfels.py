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

#: Rays per axis of camera mode's pilot pass (measures surfaces crossed per ray).
PILOT_RAYS = 64

#: Camera mode's bundles of parallel lines: how many directions (over a hemisphere;
#: a surface's nearest one lies within 28 degrees of its normal, so its lattice is
#: stretched by at most 1 / cos 28 = 1.13), and rays per axis of a bundle in the pilot.
LINE_DIRECTIONS = 16
PILOT_LINES = 16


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
    """Rays through a (w, h) grid over the sensor's frustum enlarged by frustum_scale."""
    w, h = grid
    idx = dr.arange(mi.UInt32, w * h)
    x, y = mi.Float(idx % w), mi.Float(idx // w)
    f = float(frustum_scale)
    pos = mi.Point2f(0.5 + ((x + 0.5) / w - 0.5) * f, 0.5 + ((y + 0.5) / h - 0.5) * f)
    ray, _ = sensor.sample_ray(0.0, 0.5, pos, mi.Point2f(0.5))
    dr.eval(ray)   # once, not again in every kernel of the march
    return ray


@dataclass
class _Pinhole:
    """The sensor as a pinhole: its film maps affinely onto the plane one unit along
    its axis, P(x, y) = corner + x u + y v (film coordinates x, y in [0, 1])."""
    origin: object   # mi.Point3f
    axis: object     # mi.Vector3f, unit
    corner: object   # mi.Vector3f
    u: object        # mi.Vector3f
    v: object        # mi.Vector3f

    @classmethod
    def of(cls, sensor):
        def ray_at(x, y):
            ray, _ = sensor.sample_ray(0.0, 0.5, mi.Point2f(x, y), mi.Point2f(0.5))
            return ray
        centre = ray_at(0.5, 0.5)
        axis = mi.Vector3f(centre.d)

        def on_plane(x, y):
            d = ray_at(x, y).d
            return d / dr.dot(d, axis)
        corner = on_plane(0.0, 0.0)
        return cls(origin=mi.Point3f(centre.o), axis=axis, corner=corner,
                   u=on_plane(1.0, 0.0) - corner, v=on_plane(0.0, 1.0) - corner)

    def ray_density(self, p, n, grid, frustum_scale):
        """Crossings per unit area at surface points p (normals n) of the rays of
        _camera_rays(grid, frustum_scale) (zero outside the enlarged frustum), and the
        |cosine| between the ray and the surface."""
        to_p = p - self.origin
        dist = dr.norm(to_p)
        depth = dr.dot(to_p, self.axis)
        q = to_p / depth - self.corner
        x = dr.dot(q, self.u) / dr.squared_norm(self.u)
        y = dr.dot(q, self.v) / dr.squared_norm(self.v)
        half = 0.5 * frustum_scale
        inside = (depth > 0) & (dr.abs(x - 0.5) <= half) & (dr.abs(y - 0.5) <= half)
        # A grid cell spans `cell` on the plane; along a ray meeting the plane at angle
        # alpha (cos alpha = depth / dist) that is a solid angle cell cos^3 alpha, an area
        # cell cos^3 alpha dist^2 across the ray at p, and that over |cos| on the surface.
        cell = dr.norm(dr.cross(self.u, self.v)) * frustum_scale ** 2 / (grid[0] * grid[1])
        cos = dr.abs(dr.dot(n, to_p)) / dist
        across = cell * (depth / dist) ** 3 * dr.square(dist)
        return dr.select(inside, cos / across, 0.0), cos


def _line_directions():
    """LINE_DIRECTIONS unit vectors spread evenly over the upper hemisphere (a Fibonacci
    spiral): a line crosses the same surfaces either way, so a hemisphere covers all."""
    i = np.arange(LINE_DIRECTIONS) + 0.5
    z = 1.0 - i / LINE_DIRECTIONS
    phi = i * np.pi * (3.0 - np.sqrt(5.0))
    r = np.sqrt(1.0 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def _line_rays(scene, per_axis, seed):
    """Bundles of parallel rays, one per direction of _line_directions, each the rays
    of a per_axis^2 grid across the scene's bounding sphere that cross the sphere,
    shifted by a random offset per bundle. Returns the rays, each ray's bundle and the
    grid's cell area: with the offset uniform, a bundle of direction d crosses a surface
    of normal n |n . d| / cell times per unit area in expectation, anywhere in the sphere."""
    bbox = scene.bbox()
    centre = np.array(bbox.center(), np.float64)
    radius = 0.5 * float(dr.norm(bbox.max - bbox.min)) * 1.01 + 1e-6
    step = 2.0 * radius / per_axis
    rng = np.random.default_rng(seed)
    grid = (np.arange(per_axis) + 0.5) * step - radius
    origins, directions, bundles = [], [], []
    for k, d in enumerate(_line_directions()):
        frame = mi.Frame3f(mi.Vector3f(*(float(c) for c in d)))
        s, t = np.array(frame.s).ravel(), np.array(frame.t).ravel()
        a, b = np.meshgrid(grid + (rng.random() - 0.5) * step, grid + (rng.random() - 0.5) * step)
        a, b = a.ravel(), b.ravel()
        crosses = a * a + b * b <= radius * radius
        a, b = a[crosses], b[crosses]
        origins.append(centre + a[:, None] * s + b[:, None] * t - 2.0 * radius * d)
        directions.append(np.broadcast_to(d, (len(a), 3)))
        bundles.append(np.full(len(a), k, np.uint32))
    o, d = np.concatenate(origins).T, np.concatenate(directions).T
    ray = mi.Ray3f(mi.Point3f(o.astype(np.float32)), mi.Vector3f(d.astype(np.float32)))
    bundle = mi.UInt32(np.concatenate(bundles))
    dr.eval(ray, bundle)
    return ray, bundle, step * step


def _nearest_line(n):
    """Per normal n: the bundle whose direction is nearest to +-n, and |cos| to it."""
    best, best_cos = dr.zeros(mi.UInt32, dr.width(n)), dr.zeros(mi.Float, dr.width(n))
    for k, d in enumerate(_line_directions()):
        cos = dr.abs(dr.dot(n, mi.Vector3f(*(float(c) for c in d))))
        nearer = cos > best_cos
        best, best_cos = dr.select(nearer, k, best), dr.select(nearer, cos, best_cos)
    return best, best_cos


def _crossings(scene, ray, bundle, keep):
    """Surfels where the rays cross surfaces (at most MAX_LAYERS per ray): keep(p, n,
    bundle) says which crossings stay and the area each stands for. Returns [p, n, uv,
    area, shape id] of the kept crossings, or None."""
    parts = []
    for _ in range(MAX_LAYERS):
        si = scene.ray_intersect(ray)
        hit = si.is_valid()
        kept, area = keep(si.p, si.n, bundle)
        part = [si.p, si.n, si.uv, area, dr.reinterpret_array(mi.UInt32, si.shape)]
        dr.eval(part, hit, kept)   # one kernel for the layer, then its gathers
        idx = dr.compress(hit & kept)
        if dr.width(idx) > 0:
            parts.append([dr.gather(type(v), v, idx) for v in part])
        # Only the rays that hit go on, compacted: a layer costs what reaches it.
        idx = dr.compress(hit)
        if dr.width(idx) == 0:
            break
        ray = dr.gather(mi.Ray3f, si.spawn_ray(ray.d), idx)
        bundle = dr.gather(mi.UInt32, bundle, idx)
        dr.eval(parts[-1] if parts else (), ray, bundle)
    if not parts:
        return None
    return [concat([part[i] for part in parts]) for i in range(5)]


def _line_wins(p, n, pinhole, grid, frustum_scale, line_cell):
    """Which of two lattices places surfels at p: the lines' where their largest spacing
    is the smaller one, else the camera's. The camera's rays cross a surface at spacing
    1 / sqrt(rho_across) across and that over |cos| along the view (rho = rho_across |cos|
    crossings per unit area); the nearest bundle's lattice is nearly square, of
    density cos_line / line_cell. So the lines win where rho |cos| < cos_line / line_cell."""
    rho, cos = pinhole.ray_density(p, n, grid, frustum_scale)
    bundle, cos_line = _nearest_line(n)
    return rho * cos < cos_line / line_cell, rho, bundle, cos_line


def _camera_mode_surfels(scene, sensor, pinhole, grid, frustum_scale, line_rays,
                         line_cell=None):
    """The kept crossings of the camera's grid and of the line bundles, with areas
    ([p, n, uv, area, shape id] each, or None). The lines win against a lattice of
    cell line_cell (default: their own grid's)."""
    ray, bundle_of_ray, cell = line_rays
    line_cell = cell if line_cell is None else line_cell

    def camera_keeps(p, n, _):
        lines_win, rho, _, _ = _line_wins(p, n, pinhole, grid, frustum_scale, line_cell)
        return ~lines_win, 1.0 / rho

    def lines_keep(p, n, bundle):
        lines_win, _, nearest, cos_line = _line_wins(p, n, pinhole, grid, frustum_scale,
                                                     line_cell)
        return lines_win & (bundle == nearest), cell / cos_line
    camera_ray = _camera_rays(sensor, grid, frustum_scale)
    return (_crossings(scene, camera_ray, dr.zeros(mi.UInt32, dr.width(camera_ray.o)),
                       camera_keeps),
            _crossings(scene, ray, bundle_of_ray, lines_keep))


def sample_camera(scene, count, frustum_scale, seed=0):
    """Surfels where rays through the enlarged frustum or bundles of parallel lines in
    every direction cross a surface (``camera`` mode).

    Why the lines: the frustum's rays alone cross a surface |cos| times as often as one
    facing the camera, and a surfel at a grazing hit stood as a round disc for a long
    thin strip, leaving gaps beside it (the tall box's top, at eye height, got one row
    of surfels: 20 % of the Cornell box's indirect light went through such gaps); and
    surfaces outside the frustum got none (a camera inside a closed cube saw a fifth of
    the furnace's light). Each surface point takes the surfels of one lattice only (two
    overlaid lattices would clump and leave gaps): the camera's where its spacing is the
    finer (near, facing surfaces: detail where the image looks), else the lattice of the
    bundle nearest to its normal (nearly square wherever it lies). A crossing stands
    for 1 / (its lattice's crossings per unit area): exact in expectation.
    """
    sensors = scene.sensors()
    if not sensors:
        raise ValueError("mi_pcb: surfel_mode='camera' needs a sensor in the scene")
    sensor = sensors[0]
    width, height = sensor.film().crop_size()
    pinhole = _Pinhole.of(sensor)

    # Pilot pass: the lines get the density the camera's rays have across at their
    # median hit; then both grids are scaled (keeping which lattice wins where) to `count`.
    pilot = (PILOT_RAYS, max(1, round(PILOT_RAYS * height / width)))
    pilot_lines = _line_rays(scene, PILOT_LINES, seed)
    median = _crossings(scene, _camera_rays(sensor, pilot, frustum_scale),
                        dr.zeros(mi.UInt32, pilot[0] * pilot[1]),
                        lambda p, n, _: (dr.full(mi.Bool, True, dr.width(p)),
                                           dr.ones(mi.Float, dr.width(p))))
    line_cell = pilot_lines[2]
    if median is not None:
        rho, cos = pinhole.ray_density(median[0], median[1], pilot, frustum_scale)
        line_cell = 1.0 / float(np.median((rho / dr.maximum(cos, 1e-6)).numpy()))
    camera, lines = _camera_mode_surfels(scene, sensor, pinhole, pilot, frustum_scale,
                                         pilot_lines, line_cell)
    # The pilot's line rays are spaced at their own cell, the lattice they stand for at
    # line_cell.
    expected = (dr.width(camera[0]) if camera else 0) + \
        (dr.width(lines[0]) * pilot_lines[2] / line_cell if lines else 0)
    if expected == 0:
        raise ValueError("mi_pcb: surfel_mode='camera' found no surface in the scene")
    scale = count / expected
    grid = (max(1, round(pilot[0] * scale ** 0.5)), max(1, round(pilot[1] * scale ** 0.5)))
    line_cell *= (pilot[0] * pilot[1]) / (grid[0] * grid[1])
    bbox = scene.bbox()
    diameter = float(dr.norm(bbox.max - bbox.min)) * 1.01 + 2e-6
    per_axis = max(2, int(np.ceil(diameter / line_cell ** 0.5)))
    fields = [f for f in _camera_mode_surfels(scene, sensor, pinhole, grid, frustum_scale,
                                              _line_rays(scene, per_axis, seed)) if f]
    p, n, uv, area, shape = (concat([f[i] for f in fields]) for i in range(5))
    s = SurfelSamples(p=p, n=n, n_geo=n, uv=uv, area=area, shape=shape)
    return _with_back_twins(s)


def sample_surfels(scene, settings):
    """Surfels of `scene` by settings.surfel_mode."""
    if settings.surfel_mode == 'area':
        s = sample_area(scene, settings.surfels)
    else:
        s = sample_camera(scene, settings.surfels, settings.frustum_scale, settings.seed)
    dr.eval(s.p, s.n, s.n_geo, s.uv, s.area, s.shape)
    return s
