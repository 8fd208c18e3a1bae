"""Direct light, albedo and emission of surfels, on the device with Mitsuba's emitter sampling.

A surfel reflects like a diffuse disc: outgoing radiance = albedo / pi x irradiance,
where albedo is the BSDF's directional albedo for light leaving along the surfel's
normal (exact for diffuse materials, the energy-preserving diffuse stand-in for
glossy ones) and irradiance is estimated with ``light_samples`` emitter samples with
visibility. Delta (mirror, glass) and black materials get albedo 0: their surfels
occlude but do not bleed. Emission is stored apart and is not bled.
"""

from dataclasses import dataclass

import drjit as dr
import mitsuba as mi


@dataclass
class SurfelLighting:
    albedo: object     # mi.Color3f
    emission: object   # mi.Color3f: emitted radiance along the normal (area emitters)
    radiance: object   # mi.Color3f: reflected direct light, leaving along the normal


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


def surfel_lighting(scene, s, light_samples, seed=0):
    """Albedo, emission and direct outgoing radiance of the surfels `s`."""
    n = len(s)
    si = surfel_interaction(s)
    bsdf = si.bsdf()
    smooth = mi.has_flag(bsdf.flags(), mi.BSDFFlags.Smooth)
    ctx = mi.BSDFContext()
    rng = mi.PCG32(size=n, initstate=mi.UInt64(seed) * 0x9E3779B97F4A7C15)
    # Light samples: a Hammersley set of light_samples points, shifted per surfel
    # (Cranley-Patterson rotation, unbiased). Independent samples left the surfels'
    # light 14 % RMS noisy at 16 samples on the Cornell box (blotches in the indirect
    # light); stratified over the emitters (the first coordinate picks one) and over
    # each emitter's surface the error falls faster than 1 / sqrt(samples).
    shift = mi.Point2f(rng.next_float32(), rng.next_float32())

    # Irradiance by emitter sampling and directional albedo by BSDF sampling.
    def body(k, irradiance, albedo, rng):
        u = mi.Point2f((mi.Float(k) + 0.5) / light_samples + shift.x,
                       mi.radical_inverse_2(k, mi.UInt32(0)) + shift.y)
        u = u - dr.floor(u)
        ds, weight = scene.sample_emitter_direction(si, u, True)
        cos = dr.dot(ds.d, s.n)
        irradiance += dr.select(cos > 0, weight * cos, 0.0)
        bs, bsdf_weight = bsdf.sample(ctx, si, rng.next_float32(),
                                      mi.Point2f(rng.next_float32(), rng.next_float32()),
                                      smooth)
        albedo += dr.select(smooth & (bs.pdf > 0), bsdf_weight, 0.0)
        return k + 1, irradiance, albedo, rng

    k, irradiance, albedo, rng = dr.while_loop(
        state=(mi.UInt32(0), dr.zeros(mi.Color3f, n), dr.zeros(mi.Color3f, n), rng),
        cond=lambda k, irradiance, albedo, rng: k < light_samples,
        body=body,
        labels=('k', 'irradiance', 'albedo', 'rng'),
        label='mi_pcb.surfel_lighting')
    inv = 1.0 / light_samples
    albedo = dr.clip(albedo * inv, 0.0, 1.0)
    radiance = albedo * irradiance * (inv / dr.pi)

    emitter = si.emitter(scene)
    emission = emitter.eval(si)  # zero where the surfel's shape emits nothing
    dr.eval(albedo, radiance, emission)
    return SurfelLighting(albedo=mi.Color3f(albedo), emission=mi.Color3f(emission),
                          radiance=mi.Color3f(radiance))
