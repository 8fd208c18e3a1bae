"""Direct light, albedo and emission of surfels, on the device with Mitsuba's emitter sampling.

A surfel reflects like a diffuse disc: outgoing radiance = albedo / pi x irradiance,
where albedo is the BSDF's directional albedo for light leaving along the surfel's
normal (exact for diffuse materials, the energy-preserving diffuse stand-in for
glossy ones) and irradiance is estimated with ``light_samples`` emitter samples with
visibility, weighted against as many cosine-sampled rays (multiple importance sampling),
each pair, and a BSDF sample for the albedo, taken at its own point of the surfel's disc
(spread_point): a surfel's light and albedo approach the means over the area it stands
for. Its emission is read at its centre.
Shadow rays pass see-through surfaces (``null``, ``thindielectric``, ``mask``) with
their null transmission; the cosine rays follow them and delta bounces, and light that
reaches a surfel by way of mirrors and glass is theirs alone. Delta (mirror,
glass), see-through and black materials get albedo 0: their surfels occlude but do not
bleed (mirror and glass surfels keep their reflectance and index of refraction, which
the gathers follow). Emission is stored apart and is not bled.
"""

from dataclasses import dataclass

import drjit as dr
import mitsuba as mi

from .edge_clips import CLIP_ARRAYS
from .raycast import edge_reach
from .surfels import glass_flags


#: Most surfaces a shadow ray passes (see-through) or a delta ray follows (mirror,
#: glass, see-through) before it is given up.
MAX_DELTA_VERTICES = 8

#: Most light samples per surfel that a scene's number of emitters raises
#: ``light_samples`` to (a shadow ray each, per surfel).
MAX_LIGHT_SAMPLES = 1024

#: float32 spacings (ulps) of a surfel's largest coordinate that its rays start off its
#: surface at the least (surfel_offset).
OFFSET_SPACINGS = 64


def bends(flags):
    """Whether `flags` hold a delta lobe that turns a ray (mi.BSDFFlags.Delta holds Null too)."""
    return mi.has_flag(flags, mi.BSDFFlags.DeltaReflection) | \
        mi.has_flag(flags, mi.BSDFFlags.DeltaTransmission)


@dataclass
class SurfelLighting:
    albedo: object     # mi.Color3f
    emission: object   # mi.Color3f: emitted radiance along the normal (area emitters)
    radiance: object   # mi.Color3f: reflected direct light, leaving along the normal
    mirror: object     # mi.Color3f: reflectance of a mirror surfel (0 elsewhere)
    caustic: object    # mi.Color3f: the part of `radiance` by way of mirrors and glass
    ior: object        # mi.Float: a glass surfel's inside over outside index of refraction
                       # (0 elsewhere)


def surfel_interaction(s):
    """A SurfaceInteraction3f at each surfel, looking along the surfel's normal."""
    si = dr.zeros(mi.SurfaceInteraction3f, len(s))
    si.p = s.p
    si.n = s.n_geo
    si.sh_frame = mi.Frame3f(s.n_geo)
    si.uv = s.uv
    si.shape = dr.reinterpret_array(mi.ShapePtr, s.shape)
    si.t = dr.zeros(mi.Float, len(s))
    # Back-side twins look along -n_geo: wi points below the shading frame.
    si.wi = mi.Vector3f(0.0, 0.0, dr.sign(dr.dot(s.n, s.n_geo)))
    si.time = 0.0
    return si


def scene_bsdf_flags(scene):
    """Union of the BSDF flags of the scene's shapes (all flags where one cannot be read)."""
    flags = 0
    for shape in scene.shapes():
        bsdf = shape.bsdf()
        # An instance's shapes sit in its shape group, out of reach: assume anything.
        flags |= 0xFFFFFFFF if bsdf is None or shape.class_name() == 'Instance' \
            else int(bsdf.flags())
    return flags


def null_transmittance(scene, ref, ds, active):
    """Light passed by the see-through surfaces between `ref` and the emitter sample `ds`.

    Follows the shadow ray through every surface whose BSDF transmits light unscattered
    (``null``, ``mask``, ``thindielectric``), multiplying their null transmission, as
    Mitsuba's volumetric path tracers do; any other surface blocks (0).
    """
    ray = ref.spawn_ray_to(ds.p)

    # One surface per step; the ray keeps its direction and the remaining distance.
    def body(ray, transmittance, active, depth):
        si = scene.ray_intersect(ray, active)
        hit = active & si.is_valid()
        passed = si.bsdf(ray).eval_null_transmission(si, hit)
        transmittance[hit] *= passed
        remaining = ray.maxt - si.t
        ray[hit] = si.spawn_ray(ray.d)
        ray.maxt = dr.select(hit, remaining, ray.maxt)
        active = hit & dr.any(transmittance > 0.0)
        return ray, transmittance, active, depth + 1

    ray, transmittance, active, depth = dr.while_loop(
        state=(ray, mi.Color3f(1.0), mi.Bool(active), mi.UInt32(0)),
        cond=lambda ray, transmittance, active, depth: active & (depth < MAX_DELTA_VERTICES),
        body=body,
        labels=('ray', 'transmittance', 'active', 'depth'),
        label='mi_pcb.null_transmittance')
    # A ray still inside a stack of see-through surfaces is given up (counted as blocked).
    return dr.select(active, 0.0, transmittance)


def mis_weight(pdf_a, pdf_b):
    """Mitsuba's power heuristic (its module needs a variant set: imported on first use)."""
    from mitsuba.ad.integrators.common import mis_weight as power_heuristic
    return power_heuristic(pdf_a, pdf_b)


def _uniform(rng, active):
    """The next uniform number of `rng`: a mi.PCG32 or a Mitsuba sampler."""
    return rng.next_1d(active) if isinstance(rng, mi.Sampler) else rng.next_float32(active)


def delta_radiance(scene, si, d, rng, active, limit=MAX_DELTA_VERTICES, pdf=None):
    """Emitted radiance that reaches the point `si` from direction `d` through delta bounces.

    Emitter sampling cannot find a light seen in a mirror or through glass (a shadow ray
    meets the mirror). This follows the ray through delta bounces (mirror, dielectric,
    sampled as Mitsuba's path does) and see-through surfaces, and counts the emitter it
    reaches when at least one vertex reflected or refracted (in full: no other strategy
    finds it). The straight and see-through paths are emitter sampling's: where `pdf`
    (the solid-angle density `d` was drawn with, per lane) is given, the emitter such a
    path reaches is counted too, weighted against emitter sampling (power heuristic),
    else not at all; the ray then starts at `si.p` itself, which must lie off the
    surface already (surfel_lighting's), so that the weight sees the direction `d` from
    the point emitter sampling starts at. A surface with a smooth (diffuse, glossy) lobe
    ends the path: that is indirect light, the cloud's. An emitter is counted at the
    k-th surface along the ray only for k <= `limit` (a path length that max_depth
    allows; per lane or one number), at most MAX_DELTA_VERTICES. `rng`: a mi.PCG32 or
    a Mitsuba sampler. Returns the radiance by way of bends, that of the straight path
    (0 without `pdf`) and the advanced `rng`.
    """
    ctx = mi.BSDFContext()

    # One surface per step: count its emission (in full after a delta vertex, weighted on
    # a straight path), then sample on.
    def body(ray, throughput, bent, active, depth, rng, radiance, straight):
        hit = scene.ray_intersect(ray, active)
        # Emission counts after a bend, and on the straight path only where it is weighed.
        seen = active if pdf is not None else active & bent
        emitted = throughput * hit.emitter(scene, seen).eval(hit, seen)
        radiance += dr.select(active & bent, emitted, 0.0)
        if pdf is not None:
            unbent = active & ~bent
            pdf_emitter = scene.pdf_emitter_direction(si, mi.DirectionSample3f(scene, hit, si),
                                                      unbent)
            straight += dr.select(unbent, emitted * mis_weight(pdf, pdf_emitter), 0.0)
        # A surface with a smooth lobe ends the path: its surfels carry all its light,
        # its delta lobes included (albedo's stand-in); following its coat counted the
        # light twice (mirror blend furnace 14.2 for path's 8.4).
        bsdf = hit.bsdf(ray)
        smooth = active & hit.is_valid() & mi.has_flag(bsdf.flags(), mi.BSDFFlags.Smooth)
        # A straight path passes such a surface's see-through part (a mask's) as a shadow
        # ray does: stopping there lost 3 % of the light behind a mask of opacity 0.
        passes = smooth & ~bent if pdf is not None else mi.Bool(False)
        passed = bsdf.eval_null_transmission(hit, passes)
        active &= hit.is_valid() & ~smooth
        bs, weight = bsdf.sample(ctx, hit, _uniform(rng, active),
                                 mi.Point2f(_uniform(rng, active), _uniform(rng, active)),
                                 active)
        active &= bs.pdf > 0
        bent |= active & bends(bs.sampled_type)
        throughput[active] *= weight
        ray[active] = hit.spawn_ray(hit.to_world(bs.wo))
        passes &= dr.any(passed > 0.0)
        throughput[passes] *= passed
        ray[passes] = hit.spawn_ray(ray.d)
        active |= passes
        return ray, throughput, bent, active, depth + 1, rng, radiance, straight

    state = dr.while_loop(
        state=(si.spawn_ray(d) if pdf is None else mi.Ray3f(si.p, d), mi.Color3f(1.0),
               mi.Bool(False), mi.Bool(active), mi.UInt32(0), rng, mi.Color3f(0.0),
               mi.Color3f(0.0)),
        cond=lambda ray, throughput, bent, active, depth, rng, radiance, straight:
            active & (depth <= dr.minimum(limit, MAX_DELTA_VERTICES)),
        body=body,
        labels=('ray', 'throughput', 'bent', 'active', 'depth', 'rng', 'radiance',
                'straight'),
        label='mi_pcb.delta_radiance')
    return state[-2], state[-1], state[-3]


def surfel_offset(s):
    """How far off its surface a surfel's rays start: 1e-4 of its radius, at least 64
    float32 spacings of its largest coordinate (clear of its own surface's intersection
    round-off)."""
    reach = dr.maximum(dr.maximum(dr.abs(s.p.x), dr.abs(s.p.y)), dr.abs(s.p.z))
    return dr.maximum(1e-4 * dr.sqrt(s.area / dr.pi), OFFSET_SPACINGS * 2.0 ** -23 * reach)


#: The R2 sequence's steps (Roberts' plastic-number sequence): the k-th light sample's
#: place on its surfel's disc, a low-discrepancy set of any size, unlike the
#: Hammersley set the emitter samples use, and not aligned with it.
SPREAD_STEPS = (0.7548776662466927, 0.5698402909980532)


def spread_point(scene, s, origin, k, shift, frame):
    """Where surfel `s`'s k-th light sample is taken, and its uv: a point of the surfel's
    surface under its disc (its own area, radius sqrt(area / pi), in the plane `frame`
    spans at `origin`, which lies just off the surfel), the k-th of the R2 sequence
    shifted by `shift` (per surfel), pulled in to the mesh edges the disc stops at. The
    centre `origin` (and the surfel's uv) where the way there, parallel to the surface,
    is blocked (a crease: a wall standing on the floor; a surface that curves up, so
    concave surfaces are hardly spread), or where the surfel's own shape does not lie
    under the point within a radius (past the rim of a shape that has no edge lines, a
    disk; a strip narrower than the disc). Not told apart: another part of the same
    shape within a radius under the point (another instance of its shape group, a
    second sheet of one mesh).

    A surfel lit and coloured at its centre alone is lit or not as a whole, and its
    colour is one texel's: a light boundary with straight edges (a sun patch, a hard
    shadow) aliases against the surfel lattice, a sun patch's captured power swung by
    +-4 % with the surfel count, and so does a texture as fine as the lattice (a
    checkerboard's mean albedo by +-20 %). Spread over the disc, a surfel's light and
    albedo are close to the means over the area it stands for: the samples that cannot
    move weigh its centre more, and those past an edge line sit on it."""
    w = mi.Point2f(dr.fma(mi.Float(k), SPREAD_STEPS[0], shift.x),
                   dr.fma(mi.Float(k), SPREAD_STEPS[1], shift.y))
    w = w - dr.floor(w)
    radius = dr.sqrt(s.area / dr.pi)
    disc = mi.warp.square_to_uniform_disk_concentric(w) * radius
    q = frame.to_world(mi.Vector3f(disc.x, disc.y, 0.0))
    # Pulled in along its radius to the nearest edge line it crosses.
    q = q / edge_reach(q, [getattr(s, name) for name in CLIP_ARRAYS])
    # The way there, parallel to the surface just off it, must be free.
    distance = dr.norm(q)
    moved = distance > 0.0
    ray = mi.Ray3f(origin, q / dr.select(moved, distance, 1.0))
    ray.maxt = distance
    moved &= ~scene.ray_test(ray, moved)
    # The surfel's own shape lies under the point, within a radius of the surfel's plane
    # (the ray starts off it: far from the origin, the offset outgrows the radius).
    down = mi.Ray3f(origin + q, -s.n)
    down.maxt = radius + dr.norm(origin - s.p)
    hit = scene.ray_intersect(down, mi.RayFlags.Minimal | mi.RayFlags.UV, False, moved)
    moved &= hit.is_valid() & (dr.reinterpret_array(mi.UInt32, hit.shape) == s.shape)
    return (dr.select(moved, hit.p + (origin - s.p), origin),
            dr.select(moved, hit.uv, s.uv))


def light_sample_count(scene, light_samples):
    """Light samples per surfel: `light_samples`, raised to the scene's number of emitters
    (at most MAX_LIGHT_SAMPLES). The samples' first coordinate picks the emitter in
    strata, so this many visit every emitter once: with fewer, each surfel saw a few of
    many_lights' 64 small lights (its light 2.3x RMS off at 16 samples, 0.16 at 64)."""
    return max(light_samples, min(len(scene.emitters()), MAX_LIGHT_SAMPLES))


def surfel_lighting(scene, s, light_samples, seed=0):
    """Albedo, emission and direct outgoing radiance of the surfels `s`, from
    light_sample_count(scene, light_samples) light samples each."""
    n = len(s)
    light_samples = light_sample_count(scene, light_samples)
    si = surfel_interaction(s)
    # Both strategies start at one point just off the surfel on its side, the cosine
    # rays' origin: their weight needs the direction from the point emitter sampling
    # uses. Mitsuba's own ray offset, (1 + max |p|) x 8.9e-5, is 45 % of the sphere
    # furnace's radius at scale 1e-4 (its surfels were 12 % dark there) and 0.9 at
    # x = 1e4; this one is relative to the surfel and to float32's spacing at p.
    si.p = s.p + s.n * surfel_offset(s)
    bsdf = si.bsdf()
    smooth = mi.has_flag(bsdf.flags(), mi.BSDFFlags.Smooth)
    ctx = mi.BSDFContext()
    rng = mi.PCG32(size=n, initstate=mi.UInt64(seed) * 0x9E3779B97F4A7C15)
    flags = scene_bsdf_flags(scene)
    # Shadow rays follow see-through surfaces only where the scene has some (the plain
    # visibility test is one ray).
    see_through = bool(flags & int(mi.BSDFFlags.Null))
    frame = mi.Frame3f(s.n)
    # Light samples: a Hammersley set of light_samples points, shifted per surfel
    # (Cranley-Patterson rotation, unbiased). Independent samples left the surfels'
    # light 14 % RMS noisy at 16 samples on the Cornell box (blotches in the indirect
    # light); stratified over the emitters (the first coordinate picks one) and over
    # each emitter's surface the error falls faster than 1 / sqrt(samples).
    shift = mi.Point2f(rng.next_float32(), rng.next_float32())
    spread_shift = mi.Point2f(rng.next_float32(), rng.next_float32())

    # Irradiance by emitter sampling and cosine-sampled rays, weighted against each
    # other (power heuristic; the cosine rays also follow delta bounces), and
    # directional albedo by BSDF sampling. Emitter sampling alone has no bound near an
    # emitter's edge (1 / r^2): in a closed emitting cube its surfels' light was 1.8x RMS
    # off at 16 samples (up to 160x at a corner) and 0.55x at 256; the cosine rays find
    # a near emitter with low variance.
    def body(k, irradiance, caustic, albedo, rng):
        u = mi.Point2f((mi.Float(k) + 0.5) / light_samples + shift.x,
                       mi.radical_inverse_2(k, mi.UInt32(0)) + shift.y)
        u = u - dr.floor(u)
        # Each sample starts at its own point of the surfel's disc (spread_point).
        here = mi.SurfaceInteraction3f(si)
        here.p, here.uv = spread_point(scene, s, si.p, k, spread_shift, frame)
        ds, weight = scene.sample_emitter_direction(here, u, not see_through)
        if see_through:
            weight *= null_transmittance(scene, here, ds, ds.pdf > 0)
        cos = dr.dot(ds.d, s.n)
        # Both weights take the emitter's density from pdf_emitter_direction, so that they
        # sum to 1 wherever it and the sampling's ds.pdf disagree in float: at a point on
        # a sphere emitter they do (ds.pdf 0.225, the pdf 0.183 at scale 100), and
        # weighting by ds.pdf put the sphere furnace 2.5 % high there and 11.6 % low at
        # scale 1e-4.
        pdf = scene.pdf_emitter_direction(here, ds, ~ds.delta)
        mis = dr.select(ds.delta, 1.0, mis_weight(pdf, dr.maximum(cos, 0.0) / dr.pi))
        irradiance += dr.select(cos > 0, weight * cos * mis, 0.0)
        # Cosine-distributed: irradiance = pi x mean radiance.
        local = mi.warp.square_to_cosine_hemisphere(u)
        bent, straight, rng = delta_radiance(scene, here, frame.to_world(local), rng, smooth,
                                             pdf=local.z / dr.pi)
        irradiance += dr.pi * straight
        caustic += dr.pi * bent
        bs, bsdf_weight = bsdf.sample(ctx, here, rng.next_float32(),
                                      mi.Point2f(rng.next_float32(), rng.next_float32()),
                                      smooth)
        # Light a sampled null lobe (a mask's see-through part) passes on is not
        # reflected: counting it gave a mask of opacity 0 albedo 1 (+17 % light behind
        # it). A delta lobe beside smooth ones (plastic's coat) stays in, as the
        # energy-preserving stand-in the cloud's bounces need.
        albedo += dr.select(~mi.has_flag(bs.sampled_type, mi.BSDFFlags.Null) & (bs.pdf > 0),
                            bsdf_weight, 0.0)
        return k + 1, irradiance, caustic, albedo, rng

    k, irradiance, caustic, albedo, rng = dr.while_loop(
        state=(mi.UInt32(0), dr.zeros(mi.Color3f, n), dr.zeros(mi.Color3f, n),
               dr.zeros(mi.Color3f, n), rng),
        cond=lambda k, irradiance, caustic, albedo, rng: k < light_samples,
        body=body,
        labels=('k', 'irradiance', 'caustic', 'albedo', 'rng'),
        label='mi_pcb.surfel_lighting')
    inv = 1.0 / light_samples
    albedo = dr.clip(albedo * inv, 0.0, 1.0)
    # The caustic part is kept apart as well: a path by way of it is longer, and the
    # integrator leaves it out where max_depth does not reach it.
    caustic = albedo * caustic * (inv / dr.pi)
    radiance = albedo * irradiance * (inv / dr.pi) + caustic

    emitter = si.emitter(scene)
    emission = emitter.eval(si)  # zero where the surfel's shape emits nothing
    # A mirror (delta reflection, no smooth lobe, no transmission) reflects but sends no
    # light of its own: its reflectance at normal incidence lets the camera gather follow
    # it (gather's mirror_tint).
    mirror_like = ~smooth & mi.has_flag(bsdf.flags(), mi.BSDFFlags.DeltaReflection) & \
        ~mi.has_flag(bsdf.flags(), mi.BSDFFlags.Transmission)
    bs, tint = bsdf.sample(ctx, si, 0.5, mi.Point2f(0.5), mirror_like)
    mirror = dr.select(mirror_like & (bs.pdf > 0), tint, 0.0)
    # Glass (delta transmission, no smooth lobe) refracts the gathers that meet it: its
    # relative index, read off the transmission a ray along the normal samples (Fresnel
    # reflects 4 % there at index 1.5, so the sample 0.999 transmits).
    glass = glass_flags(bsdf.flags())
    bs, _ = bsdf.sample(ctx, si, 0.999, mi.Point2f(0.5), glass)
    ior = dr.select(glass & (bs.pdf > 0) &
                    mi.has_flag(bs.sampled_type, mi.BSDFFlags.DeltaTransmission), bs.eta, 0.0)
    dr.eval(albedo, radiance, emission, mirror, caustic, ior)
    return SurfelLighting(albedo=mi.Color3f(albedo), emission=mi.Color3f(emission),
                          radiance=mi.Color3f(radiance), mirror=mi.Color3f(mirror),
                          caustic=mi.Color3f(caustic), ior=mi.Float(ior))
