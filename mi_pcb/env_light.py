"""The environment's light gathered through the raster, as point-based renderers do.

A gather raster pixel that no element of the cloud covers looks at the environment: the
gather adds the environment's radiance there, times the pixel's lobe weight, so that a
diffuse surface gets its environment light occluded by the cloud and free of the emitter
sampling's noise. The camera pass then leaves the environment out of its emitter and
BSDF samples on those surfaces (``plugins/pcb.py``); surfaces with glossy or delta lobes
keep sampling it, and the surfels' own direct light is baked by sampling as before.

The radiance is looked up in a prefiltered copy: a small latitude-longitude map (about
one texel per raster pixel) whose texels are the environment's mean over their solid
angle, loaded as Mitsuba's ``envmap`` in the environment's frame (its ``to_world``) and
looked up by ``Emitter.eval`` (bilinear). A uniform environment (``constant``) is looked
up as it is: exact.

Small bright peaks (a sun) would be blurred over a raster pixel, their shadows with them.
Mode ``auto`` splits an ``envmap``: of every texel brighter than ``PEAK_RATIO`` times the
map's mean luminance, the excess goes to a map of the environment's own resolution and
frame, which the camera pass samples with Mitsuba's emitter sampling (as it does area
lights); the raster takes the rest. Both maps are bilinear in the same texels, so their
sum is the environment. The modes (parameter ``env_light``):

* ``sample``: the environment is sampled like every other emitter;
* ``raster``: all of it through the raster;
* ``auto``: the raster with the peaks split off, where the cloud sees what the
  environment's light passes: not in scenes with see-through surfaces (``null`` ones
  hold no surfels, so the raster would see the environment through them unattenuated;
  glass surfels refract the raster's rays but leave out its reflection), nor for
  environment emitters other than ``envmap`` and uniform ones.
"""

from dataclasses import dataclass

import drjit as dr
import mitsuba as mi
import numpy as np

from .direct_light import scene_bsdf_flags

#: ``auto``: texels brighter than this multiple of the map's mean luminance (over the
#: sphere) keep their excess in the sampled peaks map. The sky of scenes/env_map.xml
#: stays below 1.2 x its mean, its sun lies at 640 x; at 2 to 32 its relMSE was 1.85e-4
#: to 1.92e-4 (64 spp, max_depth 3), at 128 4.6e-4 (the sun's rest blurred: -1.4 %).
PEAK_RATIO = 8.0

#: An environment other than an ``envmap`` is prefiltered from its radiance on a grid of
#: this many times the prefiltered map's texels per axis.
SOURCE_SCALE = 4

#: Camera-mode clouds: an open raster pixel sees the environment only where a cast with
#: discs of this multiple of their radius finds it open too. Their surfels leave gaps
#: that the gather's own cast (``radius_scale`` 1.5) lets the environment through: inside
#: a closed cube under a constant environment, gathers at 20 000 camera-ray hits saw
#: 1.4e-3 (2 000 surfels) and 4.9e-4 (20 000) of the hemisphere open on average, 67 % in
#: the worst; 1.8e-6 and 0 at 2.0 (the rest: hits on the cube's edges). Area-mode clouds
#: leak nothing at 1.5 (but there), and larger discs over-occlude past silhouettes: under
#: a black square canopy, open 0.472 at 1.5 and 0.467 at 2.0 (closed form 0.498; raster
#: res 8, 20 000 surfels), so they keep the one cast.
CAMERA_COVER_SCALE = 2.0

#: Mitsuba 3.9's ``envmap`` stores its texels with one halo column on each side
#: (``data`` is height x (width + 2) x 3).
ENVMAP_HALO_COLUMNS = 2

#: BSDF lobes the raster does not weight exactly (see :meth:`EnvironmentLight.gathered_by`).
SAMPLED_LOBES = int(mi.BSDFFlags.Glossy | mi.BSDFFlags.Delta)
#: Surfaces the environment's light passes (see ``auto`` above).
SEE_THROUGH = int(mi.BSDFFlags.Null | mi.BSDFFlags.DeltaTransmission)


def lat_long_directions(width, height):
    """Local directions (mi.Vector3f, row-major) of the texels of a width x height
    latitude-longitude map as Mitsuba 3.9's ``envmap`` maps them: column x at longitude
    2 pi (x + 0.5) / width, row y at polar angle pi y / (height - 1) from +y (the rows
    reach from pole to pole)."""
    k = dr.arange(mi.Float, width * height)
    y = dr.floor(k / width)
    phi = 2.0 * dr.pi * (k - y * width + 0.5) / width
    return _direction(phi, dr.cos(dr.pi * y / (height - 1)))


def _direction(phi, cos_theta):
    sin_theta = dr.safe_sqrt(1.0 - cos_theta * cos_theta)
    sin_phi, cos_phi = dr.sincos(phi)
    return mi.Vector3f(sin_phi * sin_theta, cos_theta, -cos_phi * sin_theta)


def eval_towards(emitter, d, active=True):
    """Radiance (mi.Color3f) an environment `emitter` sends from world directions `d`."""
    si = dr.zeros(mi.SurfaceInteraction3f, dr.width(d))
    si.wi = -d
    return emitter.eval(si, active)


def envmap_of(texels, to_world):
    """An ``envmap`` emitter of (height, width, 3) `texels` in the frame `to_world`
    (an AffineTransform4f of one matrix)."""
    bitmap = mi.Bitmap(np.ascontiguousarray(texels, np.float32), mi.Bitmap.PixelFormat.RGB)
    matrix = mi.ScalarTransform4f(np.array(to_world.matrix)[..., 0])
    return mi.load_dict({'type': 'envmap', 'bitmap': bitmap, 'to_world': matrix})


def texel_solid_angles(width, height):
    """Per row of a width x height map, the solid angle of one texel (row y: the polar
    angles within half a row of its own, clipped at the poles); numpy."""
    row = np.pi / (height - 1)
    y = np.arange(height)
    cos_lo, cos_hi = (np.cos(np.clip((y + s) * row, 0.0, np.pi)) for s in (-0.5, 0.5))
    return (2.0 * np.pi / width) * (cos_lo - cos_hi)


def box_filter(texels, width, height):
    """A (height, width, 3) map of the solid-angle weighted means of the (H, W, 3)
    `texels` (numpy) over the target texels' footprints (a source texel falls in the
    target column its centre lies in and the nearest target row); `texels` as they are
    where they are not finer than the target."""
    rows, columns = texels.shape[:2]
    if rows <= height or columns <= width:
        return texels
    column = ((np.arange(columns) + 0.5) * width / columns).astype(int)
    row = np.rint(np.arange(rows) * (height - 1) / (rows - 1)).astype(int)
    target = (row[:, None] * width + column[None, :]).ravel()
    weight = np.repeat(texel_solid_angles(columns, rows), columns)
    sums = np.zeros((width * height, 3))
    np.add.at(sums, target, texels.reshape(-1, 3) * weight[:, None])
    return (sums / np.bincount(target, weight)[:, None]).reshape(height, width, 3)


def power(texels):
    """Luminous power of a (H, W, 3) latitude-longitude map (numpy): sum of luminance x
    solid angle."""
    rows, columns = texels.shape[:2]
    return float(np.sum(_luminance(texels)
                        * texel_solid_angles(columns, rows)[:, None]))


@dataclass
class EnvironmentLight:
    """The scene's environment as the gather sees it (see the module's docstring)."""
    emitter: object    # the scene's environment emitter
    filtered: object   # the emitter the raster looks up (a prefiltered copy, or itself)
    peaks: object      # the sampled excess of its bright texels (an envmap), or None
    peak_share: float  # share of the environment's luminous power in `peaks`
    alone: bool        # whether the scene has no other emitter
    cover_scale: object = None  # disc scale of the cast confirming open pixels, or None

    def radiance(self, d, active):
        """Radiance the raster takes from world directions `d` (0 where not active)."""
        return dr.select(active, eval_towards(self.filtered, d, active), 0.0)

    def is_emitter(self, emitter):
        """Per lane (mi.EmitterPtr): whether it is this environment."""
        return emitter == mi.EmitterPtr(self.emitter)

    def sky(self, bsdf, active):
        """The gather's `environment` argument at interactions of BSDFs `bsdf`."""
        return self.gathered_by(bsdf, active), self.radiance, self.cover_scale

    @staticmethod
    def gathered_by(bsdf, active):
        """Lanes whose environment light the raster takes: BSDFs of diffuse lobes only,
        which the raster weights exactly (glossy lobes see the environment sharper than
        a raster pixel; delta lobes are followed by the camera pass)."""
        return active & ((bsdf.flags() & SAMPLED_LOBES) == 0)


def environment_light(scene, mode, raster_res, camera_surfels=False):
    """(EnvironmentLight or None, log level, a line saying which light goes which way)
    for `scene`'s environment under `mode`; None: every emitter is sampled. The level is
    Warn where ``raster`` is asked for what ``auto`` would sample. `raster_res` sets the
    prefiltered map's size: 2 raster_res x (raster_res + 1) texels; `camera_surfels`:
    whether the cloud has camera-mode surfels (see CAMERA_COVER_SCALE)."""
    env = scene.environment()
    others = len(scene.emitters()) - (env is not None)
    sampled_others = f'{others} other emitter{"s" * (others != 1)} sampled'
    info = mi.LogLevel.Info
    if env is None or mode == 'sample':
        why = 'no environment' if env is None else "env_light 'sample'"
        return None, info, f'every emitter sampled ({why})'
    name = env.class_name()
    uniform = not mi.has_flag(env.flags(), mi.EmitterFlags.SpatiallyVarying)
    is_envmap = name == 'EnvironmentMapEmitter'
    # What 'auto' leaves to sampling.
    doubt = None
    if scene_bsdf_flags(scene) & SEE_THROUGH:
        doubt = ('the scene may have see-through surfaces (glass, null; or instances): '
                 'the raster sees the environment through null ones unattenuated, and '
                 'through glass refracted but without its reflection')
    elif not (uniform or is_envmap):
        doubt = 'the raster takes envmap and uniform environments exactly'
    if mode == 'auto' and doubt:
        return None, info, f'environment {name} sampled ({doubt}); {sampled_others}'
    how = f'environment {name} gathered through the raster on diffuse surfaces'
    level = info
    if doubt:
        how, level = f"{how} (env_light 'raster', though {doubt})", mi.LogLevel.Warn
    peaks, share, filtered = None, 0.0, env
    if not uniform:
        # The environment's texels (an envmap's own, another's on a grid of SOURCE_SCALE
        # x the prefiltered map's), less the peaks, box-filtered.
        to_world = env.world_transform()
        if is_envmap:
            data = mi.traverse(env)['data']
            rows, columns = data.shape[0], data.shape[1] - ENVMAP_HALO_COLUMNS
        else:
            rows, columns = SOURCE_SCALE * raster_res + 1, SOURCE_SCALE * 2 * raster_res
        texels = np.array(eval_towards(env, to_world @ lat_long_directions(columns, rows)))
        texels = texels.T.reshape(rows, columns, 3)
        if mode == 'auto' and is_envmap:
            total = power(texels)
            excess = split_peaks(texels, PEAK_RATIO * total / (4.0 * np.pi))
            if excess is not None:
                peaks = envmap_of(excess, to_world)
                peaks.set_scene(scene)
                texels = texels - excess
                share = 1.0 - power(texels) / total
                how += f', its peaks sampled ({100 * share:.0f} % of its power)'
        # One texel per raster pixel: finer copies came out worse on scenes/env_map.xml
        # (64 spp, max_depth 3: relMSE 1.9e-4, 1.9e-4, 2.7e-4, 3.3e-4 at 1, 2, 4, 8 texel
        # rows per raster row; channel means +0.2 % to +0.9 %), the horizon's step and the
        # pixel-centre lookups aliasing more.
        filtered = envmap_of(box_filter(texels, 2 * raster_res, raster_res + 1), to_world)
    message = f'{how}; sampled: the environment on glossy and delta surfaces, {sampled_others}'
    return EnvironmentLight(env, filtered, peaks, share, others == 0,
                            CAMERA_COVER_SCALE if camera_surfels else None), level, message


def split_peaks(texels, threshold):
    """The excess of (H, W, 3) `texels` (numpy) over the luminance `threshold`, keeping
    their colour, or None where no texel exceeds it."""
    excess = np.maximum(0.0, 1.0 - threshold / np.maximum(_luminance(texels), 1e-30))
    if threshold <= 0 or not np.any(excess > 0):
        return None
    return texels * excess[..., None]


def _luminance(texels):
    """(H, W) luminance of (H, W, 3) `texels` (numpy), by Mitsuba's weights."""
    return np.array(mi.luminance(mi.Color3f(texels.reshape(-1, 3).T))).reshape(texels.shape[:2])
