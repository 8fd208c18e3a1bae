"""The ``pcb`` integrator: point-based color bleeding (Christensen 2008)."""

import drjit as dr
import mitsuba as mi
from mitsuba.ad.integrators.common import mis_weight

from mi_pcb.bounces import solve_bounces
from mi_pcb.env_light import environment_light
from mi_pcb.gather import (MAX_MIRROR_BOUNCES, GatherSettings, follow_mirrors, gather,
                           point_rotation)
from mi_pcb.raycast import NO_HIT, raycast_octree
from mi_pcb.cloud_cache import default_folder as default_cache_folder
from mi_pcb.direct_light import bends, delta_radiance, scene_bsdf_flags
from mi_pcb.parameters import read as read_parameters
from mi_pcb.parameters import to_string as parameters_string
from mi_pcb.parameters import with_parameter_rows
from mi_pcb.scene_cloud import CLOUD_METHODS, SceneCloud, warn_ignored_bake_settings
from mi_pcb.scene_fingerprint import scene_fingerprint
from mi_pcb.sparse_gather import sparse_indirect
from mi_pcb.settings import BakeSettings
from mi_pcb.timing import Stopwatch

#: The golden ratio's fraction: the second coordinate's shift between emitter samples.
GOLDEN = 0.6180339887498949

#: Most emitter samples per camera sample that ``emitter_samples=0`` takes (one per
#: emitter up to this many; each is a shadow ray).
MAX_AUTO_EMITTER_SAMPLES = 64

#: Most delta (mirror, glass) bounces followed before the first diffuse or glossy hit.
MAX_DELTA_BOUNCES = 16

AOV_CHANNELS = {'direct': ('direct.R', 'direct.G', 'direct.B'),
                'indirect': ('indirect.R', 'indirect.G', 'indirect.B'),
                'ao': ('ao',), 'cost': ('gather_cost',)}


def has_mixed_bsdf(scene):
    """Whether a shape of `scene` has a BSDF with both a delta and a smooth lobe."""
    return any(mi.has_flag(f, mi.BSDFFlags.Delta) and mi.has_flag(f, mi.BSDFFlags.Smooth)
               for f in (shape.bsdf().flags() for shape in scene.shapes()))


class PcbIntegrator(mi.SamplingIntegrator):
    r"""
    .. _integrator-pcb:

    Point-based color bleeding (:monosp:`pcb`)
    ------------------------------------------

    .. pluginparameters::

    The camera ray follows delta BSDFs as ``path`` does. At the first diffuse or
    glossy hit it adds direct light by Mitsuba's emitter sampling (``emitter_samples``
    of them, one stratified set) and one BSDF sample with multiple importance sampling
    (a BSDF sample that meets a mirror or glass goes on to the emitter it reaches:
    caustics), and indirect light from the point cloud: the
    octree is rasterized into a per-lane raster and integrated with the BSDF (exact
    cosine weights for diffuse lobes, ``bsdf.eval`` per pixel direction otherwise).
    Light of further bounces is computed in the point cloud (see ``mi_pcb.bounces``).
    With ``env_light`` (see ``mi_pcb.env_light``), diffuse surfaces take the
    environment's light from the gather too: raster pixels that no cloud element covers
    look it up, and the camera pass leaves the environment out of its samples there
    (a sample of it counts zero; the other emitters' MIS weights are unchanged), but
    for the bright peaks split off it, sampled on their own.
    Work a scene does not need is left out: no point cloud is baked for ``max_depth``
    1 or 2, a scene without shapes or one without a diffuse or glossy surface (mirrors
    and glass only), and no gather runs when no surfel sends any light (black surfaces,
    or no emitter reaching them), unless the ``ao`` or ``cost`` output asks for it.

    .. tabs::

        .. code-tab::  xml

            <integrator type="pcb">
                <integer name="max_depth" value="-1"/>
                <integer name="surfels" value="200000"/>
            </integrator>

        .. code-tab:: python

            'type': 'pcb',
            'max_depth': -1,
            'surfels': 200000

    (``import mi_pcb`` registers the plugin; the rows above come from the table in
    ``mi_pcb.parameters``.)
    """

    def __init__(self, props):
        super().__init__(props)
        values = read_parameters(props, 'pcb', defaults={'cache': default_cache_folder()})
        self.parameters = values
        self.bake_settings = BakeSettings(**{n: values[n] for n in BakeSettings.names()})
        self.gather_settings = GatherSettings(max_solid_angle=values['max_solid_angle'],
                                              raster_res=values['raster_res'],
                                              radius_scale=values['radius_scale'],
                                              max_spread_solid_angle=values[
                                                  'max_spread_solid_angle'])
        self.max_depth = values['max_depth']
        self.gather_samples = values['gather_samples']
        self.emitter_samples = values['emitter_samples']
        self.gather_spacing = values['gather_spacing']
        self.gather_lattice = values['gather_lattice']
        self.bounce_tolerance = values['bounce_tolerance']
        self.max_bounces = values['max_bounces']
        self.hide_emitters = values['hide_emitters']
        self.env_light = values['env_light']
        self.aovs = [a.strip() for a in values['aovs'].split(',') if a.strip()]
        unknown = [a for a in self.aovs if a not in AOV_CHANNELS]
        if unknown:
            raise ValueError(f"mi_pcb: parameter 'aovs' has unknown entries {unknown}; "
                             f"choose from {', '.join(AOV_CHANNELS)}")
        warn_ignored_bake_settings(props, BakeSettings.names())
        self.clouds = SceneCloud(self.bake_settings, values['point_cloud'], values['cache'],
                                 values['force_point_cloud'])
        self.solution = (None, None)
        self.timings = {}
        self._pixel_count = 1
        self._film_size = (1, 1)
        self._mirror_tint = None
        self._glass_ior = None
        self._environment = None   # the EnvironmentLight the gather takes, or None,
        self._environment_how = None   # (log level, the line saying so),
        self._environment_key = None   # for this (scene, lights, camera-mode surfels)
        self._rendering = None   # the scene a render() in progress prepared,
        self._prepared = (None, None)   # and its (cloud, solution)

    # The public side of the point cloud: cloud(), cloud_for(scene),
    # pin_cloud(scene, cloud), cloud_report() (mi_pcb.scene_cloud).
    cloud, cloud_for, pin_cloud, cloud_report = CLOUD_METHODS

    # -- pre-pass: bake, then the bounces inside the cloud -------------------------------

    def surfel_bounces(self):
        """Gathers at the surfels that the camera gather needs: max_depth - 3 (or -1)."""
        return -1 if self.max_depth == -1 else max(0, self.max_depth - 3)

    def cloud_and_solution(self, scene):
        """(cloud, bounce solution) of `scene`. Both are None where no cloud is needed
        (no indirect bounce asked for, or no shapes or no area to place surfels on); the
        solution is None where no surfel sends any light and no ``ao`` or ``cost``
        output asks for the gather."""
        cloud = self.clouds.get(scene) if self.needs_gather(scene) else None
        if cloud is None:
            self.solution, self.timings = (None, None), {}
            return self.solution
        if self.solution[0] is not cloud:
            watch = Stopwatch()
            with watch.stage('bounces', sync_device=True):
                # A surfel's caustic light reaches the camera by a path of at least four
                # vertices (camera hit, surfel, mirror or glass, emitter).
                # The surfels' gathers follow mirrors and glass where the bounces
                # converge (each lengthens a path past a finite max_depth's count).
                solution = solve_bounces(cloud, self.gather_settings, self.surfel_bounces(),
                                         self.bounce_tolerance, self.max_bounces,
                                         caustics=self.max_depth == -1 or self.max_depth >= 4,
                                         delta_surfels=self.max_depth == -1)
            L = solution.radiance
            dark = dr.max(dr.maximum(dr.maximum(L.x, L.y), L.z))[0] <= 0.0
            if dark and 'ao' not in self.aovs and 'cost' not in self.aovs:
                solution = None
            self.solution = (cloud, solution)
            self.timings = dict(cloud.timings, **watch.timings)
            # The camera gather follows mirror and glass surfels where the cloud has any.
            self._mirror_tint = cloud.device().mirror if cloud.has_mirrors else None
            self._glass_ior = cloud.device().ior if cloud.has_glass else None
        return self.solution

    def _prepare_scene(self, scene):
        """(cloud, bounce solution) of `scene`, as :meth:`cloud_and_solution`, and the way
        its environment's light goes (``self._environment``: an EnvironmentLight where
        the gather takes it, else None), logged."""
        cloud, solution = self.cloud_and_solution(scene)
        if solution is None:
            self._environment, self._environment_key = None, None
            level, how = mi.LogLevel.Info, 'every emitter sampled (no gather)'
        else:
            # Made again only when the scene or its lights change.
            fingerprint = self.clouds.fingerprint or scene_fingerprint(scene)
            camera_surfels = cloud.settings.get('surfel_mode') == 'camera'
            # The geometry too: the peaks' shadow rays leave from the scene's bounds.
            key = (scene, fingerprint['light'], fingerprint['geometry'], camera_surfels)
            if key != self._environment_key:
                light, level, how = environment_light(
                    scene, self.env_light, self.gather_settings.raster_res, camera_surfels)
                self._environment, self._environment_how = light, (level, how)
                self._environment_key = key
            level, how = self._environment_how
        count = self.emitter_sample_count(scene)
        mi.Log(level, f'mi_pcb: pcb: {how}; {count} emitter sample{"s" * (count > 1)} per '
                      f'camera sample')
        return cloud, solution

    def emitter_sample_count(self, scene):
        """Emitter samples per camera sample: ``emitter_samples``, or where it is 0 one per
        emitter of `scene` (the stratified set then visits each once), at most
        MAX_AUTO_EMITTER_SAMPLES."""
        return self.emitter_samples or \
            max(1, min(len(scene.emitters()), MAX_AUTO_EMITTER_SAMPLES))

    def camera_mirror_bounces(self):
        """Mirror reflections and glass refractions a camera gather pixel follows: each
        lengthens the path (camera hit, k mirror or glass vertices, then the surfels'
        light, which holds max_depth - 3 bounces already), so a finite max_depth allows
        none (following mirrors at 3 put mirror_glass's ceiling 10 % above path's, seeing
        through glass 5-14 %; at 4 the mirror furnace +22 %), -1 up to
        MAX_MIRROR_BOUNCES."""
        return MAX_MIRROR_BOUNCES if self.max_depth == -1 else 0

    def bounce_solution(self):
        """The surfel bounces of the last render (a BounceSolution: radiance, sh_power,
        bounces, tail), or None where no gather was needed."""
        return self.solution[1]

    def needs_gather(self, scene):
        """Whether rendering `scene` can need the gather at all: a surface with a smooth
        (diffuse, glossy) lobe to send the cloud's light, or the ``ao`` or ``cost``
        output."""
        if not (self.max_depth == -1 or self.max_depth >= 3) or len(scene.shapes()) == 0:
            return False
        smooth = scene_bsdf_flags(scene) & int(mi.BSDFFlags.Smooth)
        return bool(smooth) or 'ao' in self.aovs or 'cost' in self.aovs

    def render(self, scene, sensor=0, seed=0, spp=0, develop=True, evaluate=True):
        # The cloud and the bounces are made ready once per render: Mitsuba's render
        # re-enters this override once, and `sample` reads what this prepared.
        outer = self._rendering is not scene
        if outer:
            self._prepared = self._prepare_scene(scene)
            self._rendering = scene
        # Lanes of one pixel are consecutive in Mitsuba's wavefront; a wavefront holds
        # every pixel of the film's crop once per sample of the pass actually traced
        # (Mitsuba splits a render into passes by `samples_per_pass`, and by itself past
        # 2^32 samples), so `sample` derives the pass's spp from its width and this count.
        film_sensor = scene.sensors()[sensor] if isinstance(sensor, int) else sensor
        size = film_sensor.film().crop_size()
        self._film_size = (int(size[0]), int(size[1]))
        self._pixel_count = self._film_size[0] * self._film_size[1]
        try:
            return super().render(scene, sensor, seed, spp, develop, evaluate)
        finally:
            if outer:
                self._rendering = None

    # -- per sample -----------------------------------------------------------------------
    def sample(self, scene, sampler, ray, medium=None, active=True):
        cloud, solution = self._prepared if self._rendering is scene else \
            self._prepare_scene(scene)
        width = dr.width(ray.o)
        active = mi.Bool(active)
        ctx = mi.BSDFContext()
        max_depth = self.max_depth if self.max_depth > 0 else 2 ** 30

        # Follow delta BSDFs (mirror, glass) to the first diffuse or glossy hit; the loop
        # keeps that hit's interaction, so it is intersected once.
        def delta_body(sampler, ray, si, beta, L, depth, shade, active):
            si = scene.ray_intersect(ray, active)
            visible = active & ((depth > 0) | (not self.hide_emitters))
            L += beta * si.emitter(scene).eval(si, visible)
            hit = active & si.is_valid()
            bsdf = si.bsdf(ray)
            smooth = mi.has_flag(bsdf.flags(), mi.BSDFFlags.Smooth)
            shade |= hit & smooth & (depth + 2 <= max_depth)
            go_on = hit & ~smooth & (depth + 2 <= max_depth) & (depth < MAX_DELTA_BOUNCES)
            bs, weight = bsdf.sample(ctx, si, sampler.next_1d(go_on), sampler.next_2d(go_on),
                                     go_on)
            go_on &= bs.pdf > 0
            beta = dr.select(go_on, beta * weight, beta)
            ray = dr.select(go_on, si.spawn_ray(si.to_world(bs.wo)), ray)
            return sampler, ray, si, beta, L, depth + 1, shade, go_on

        sampler, ray, si, beta, L, depth, shade, _ = dr.while_loop(
            state=(sampler, mi.Ray3f(ray), dr.zeros(mi.SurfaceInteraction3f, width),
                   dr.full(mi.Color3f, 1.0, width), dr.zeros(mi.Color3f, width),
                   dr.zeros(mi.UInt32, width), dr.zeros(mi.Bool, width), active),
            cond=lambda sampler, ray, si, beta, L, depth, shade, active: active,
            body=delta_body,
            labels=('sampler', 'ray', 'si', 'beta', 'L', 'depth', 'shade', 'active'),
            label='mi_pcb.pcb_delta_chain')

        # The shaded hit: direct light with MIS (the environment left to the gather where
        # it takes it), and the cloud's light by the delta lobe of a mixed BSDF (plastic's
        # coat).
        bsdf = si.bsdf(ray)
        wants_indirect = shade & (depth + 2 <= max_depth)
        environment = self._environment
        gathered_env = None if environment is None else \
            environment.gathered_by(bsdf, wants_indirect)
        # Caustics at the shaded hit: emitters seen through at most this many surfaces
        # after it (the path length max_depth leaves), where the scene bends light.
        caustic_limit = None if not bends(scene_bsdf_flags(scene)) else \
            dr.select(depth + 1 < max_depth, mi.UInt32(max_depth) - depth - 1, 0)
        direct = self._direct_light(scene, sampler, si, bsdf, ctx, shade, environment,
                                    gathered_env, caustic_limit)
        if solution is not None and has_mixed_bsdf(scene):
            direct += self._delta_lobe_light(sampler, si, bsdf, cloud.device(), solution,
                                             wants_indirect)
        L += beta * direct

        # Indirect light from the point cloud, gathered at a grid of pixels (or by every
        # sample).
        indirect = dr.zeros(mi.Color3f, width)
        ao = dr.zeros(mi.Float, width)
        cost = dr.zeros(mi.Float, width)
        if solution is not None:
            indirect, ao, cost = self._indirect(sampler, si, ctx, cloud.device(), solution,
                                                wants_indirect, width, (L, beta, direct),
                                                gathered_env)
        L += beta * indirect

        aovs = []
        for name in self.aovs:
            if name == 'direct':
                aovs += [direct.x, direct.y, direct.z]
            elif name == 'indirect':
                aovs += [indirect.x, indirect.y, indirect.z]
            elif name == 'ao':
                aovs.append(ao)
            else:
                aovs.append(cost)
        return L, active, aovs

    def _direct_light(self, scene, sampler, si, bsdf, ctx, active, environment=None,
                      gathered_env=None, caustic_limit=None):
        """Direct light by emitter and BSDF sampling with MIS. Where `gathered_env`
        (lanes whose environment light the gather takes from `environment`, an
        EnvironmentLight), a sample of the environment counts zero and its peaks are
        sampled on their own instead (with MIS against the BSDF sample). With
        `caustic_limit`, a BSDF sample that meets a mirror or glass is followed through
        at most that many surfaces to an emitter (see delta_radiance)."""
        # Emitter sampling, emitter_samples of them; where the environment is the only
        # emitter and the gather takes it, there is nothing to sample.
        sampled = active if environment is None or not environment.alone else \
            active & ~gathered_env
        count = self.emitter_sample_count(scene)
        result = self._emitter_light(scene, si, bsdf, ctx, sampler.next_2d(active), count,
                                     sampled, environment, gathered_env)
        peaks = None if environment is None else environment.peaks
        if peaks is not None:
            result += self._peak_light(scene, sampler, si, bsdf, ctx, peaks, gathered_env)
        # BSDF sampling, counting emitters it hits (but a gathered environment; of that
        # only its peaks, weighted against their own sampling).
        bs, weight = bsdf.sample(ctx, si, sampler.next_1d(active), sampler.next_2d(active),
                                 active)
        valid = active & (bs.pdf > 0)
        if environment is not None and environment.alone and peaks is None:
            valid &= ~gathered_env
        ray = si.spawn_ray(si.to_world(bs.wo))
        si_e = scene.ray_intersect(ray, valid)
        emitter = si_e.emitter(scene)
        ds_e = mi.DirectionSample3f(scene, si_e, si)
        pdf_e = scene.pdf_emitter_direction(si, ds_e, valid & ~mi.has_flag(bs.sampled_type,
                                                                            mi.BSDFFlags.Delta))
        mis_b = dr.select(mi.has_flag(bs.sampled_type, mi.BSDFFlags.Delta), 1.0,
                          mis_weight(bs.pdf, count * pdf_e))
        emitted = emitter.eval(si_e, valid)
        if environment is not None:
            to_env = valid & gathered_env & environment.is_emitter(emitter)
            emitted = dr.select(to_env, 0.0, emitted)
            if peaks is not None:
                emitted = dr.select(to_env, peaks.eval(si_e, to_env), emitted)
                mis_b = dr.select(to_env, mis_weight(bs.pdf, peaks.pdf_direction(si, ds_e,
                                                                                  to_env)),
                                  mis_b)
        result += dr.select(valid, weight * emitted * mis_b, 0.0)
        # A BSDF sample that meets a surface of delta lobes only (mirror, glass) goes on
        # through it: light from an emitter that way (a caustic) has no other strategy
        # (emitter sampling's shadow ray stops at that surface), so it counts in full.
        # Path tracing finds it the same way; without it the floor under a glass sphere
        # lost 69 % of its light (mirror_glass).
        if caustic_limit is not None:
            through = valid & si_e.is_valid() & ~mi.has_flag(si_e.bsdf(ray).flags(),
                                                             mi.BSDFFlags.Smooth)
            caustic, _, _ = delta_radiance(scene, si, ray.d, sampler, through, caustic_limit)
            result += dr.select(through, weight * caustic, 0.0)
        return result

    @staticmethod
    def _emitter_light(scene, si, bsdf, ctx, u, count, active, environment, gathered_env):
        """Direct light by `count` emitter samples with shadow rays, weighted against one
        BSDF sample (power heuristic with the sample counts), averaged. The samples are
        one stratified set made from the 2D sample `u`: the first coordinate (which picks
        the emitter) in `count` strata, the second shifted by the golden ratio per sample;
        each is uniform, so the average stays unbiased, and its variance falls as 1 /
        count or faster (the strata take the choice of emitter's share out)."""
        # One sample per step; the sums stay per lane.
        def body(k, result):
            uk = mi.Point2f((mi.Float(k) + u.x) / count, u.y + mi.Float(k) * GOLDEN)
            uk.y -= dr.floor(uk.y)
            ds, em_weight = scene.sample_emitter_direction(si, uk, True, active)
            bsdf_value, bsdf_pdf = bsdf.eval_pdf(ctx, si, si.to_local(ds.d), active)
            mis = dr.select(ds.delta, 1.0, mis_weight(count * ds.pdf, bsdf_pdf))
            counted = active & (ds.pdf > 0)
            if environment is not None:
                counted &= ~(gathered_env & environment.is_emitter(ds.emitter))
            result += dr.select(counted, em_weight * bsdf_value * mis, 0.0)
            return k + 1, result

        if count == 1:
            return body(mi.UInt32(0), dr.zeros(mi.Color3f, dr.width(si.p)))[1]
        _, result = dr.while_loop(
            state=(mi.UInt32(0), dr.zeros(mi.Color3f, dr.width(si.p))),
            cond=lambda k, result: k < count, body=body, labels=('k', 'result'),
            label='mi_pcb.emitter_light')
        return result * (1.0 / count)

    def _peak_light(self, scene, sampler, si, bsdf, ctx, peaks, active):
        """Light of the environment's `peaks` (an emitter of their own) by one emitter
        sample with its shadow ray, weighted against BSDF sampling (power heuristic)."""
        ds, weight = peaks.sample_direction(si, sampler.next_2d(active), active)
        sampled = active & (ds.pdf > 0)
        visible = sampled & ~scene.ray_test(si.spawn_ray_to(ds.p), sampled)
        bsdf_value, bsdf_pdf = bsdf.eval_pdf(ctx, si, si.to_local(ds.d), visible)
        return dr.select(visible, weight * bsdf_value * mis_weight(ds.pdf, bsdf_pdf), 0.0)

    def _delta_lobe_light(self, sampler, si, bsdf, device, solution, active):
        """Light from the point cloud by the delta lobes of a mixed BSDF (plastic's coat, a
        blend of a mirror and a diffuse BSDF): one sample of those lobes alone (unbiased:
        its weight is the lobe's share), and the surfel the ray meets. Emitters seen
        this way are counted by the direct light's BSDF sample; the cloud holds no
        emission."""
        ctx = mi.BSDFContext()
        ctx.type_mask = mi.BSDFFlags.Delta
        # A shaded BSDF has a smooth lobe: one with a delta lobe too is mixed.
        mixed = active & mi.has_flag(bsdf.flags(), mi.BSDFFlags.Delta)
        bs, weight = bsdf.sample(ctx, si, sampler.next_1d(mixed), sampler.next_2d(mixed),
                                 mixed)
        mixed &= bs.pdf > 0
        d = si.to_world(bs.wo)
        t, hit, _ = raycast_octree(device, si.p, d, device.ray_tmin, dr.inf,
                                   self.gather_settings.radius_scale, mixed)
        element = dr.select(mixed, hit, NO_HIT)
        # Mirror and glass surfels are followed as in the gather, where max_depth allows.
        bounces, tint = self.camera_mirror_bounces(), 1.0
        if bounces > 0 and (self._mirror_tint is not None or self._glass_ior is not None):
            element, d, tint, _, _ = follow_mirrors(
                device, self._mirror_tint, si.p, d, t, element, self.gather_settings,
                device.ray_tmin, mixed, bounces, self._glass_ior)
        hit_some = mixed & (element != NO_HIT)
        # A disc met from behind occludes but sends nothing this way.
        seen = hit_some & (dr.dot(dr.gather(mi.Vector3f, device.normals, element, hit_some),
                                  d) < 0)
        return dr.select(seen, weight * tint * dr.gather(mi.Color3f, solution.radiance,
                                                         element, seen), 0.0)

    def _indirect(self, sampler, si, ctx, device, solution, active, width, carried,
                  gathered_env=None):
        spp = max(1, width // self._pixel_count)
        per_pixel = min(self.gather_samples, spp)
        if per_pixel == spp and self.gather_spacing == 1:
            # Every sample gathers: nothing to share, and the gather joins the render's
            # one kernel.
            g = self.gather_at(si, ctx, device, solution, active)
            return g.radiance, 1.0 - g.occlusion, mi.Float(g.cost)
        # The gathers take some lanes (a sparse grid of pixels, every pixel with
        # gather_spacing 1, at their first `per_pixel` samples). The camera rays, the delta
        # chain, the intersection and the direct light are evaluated once (with the sampler
        # state and the `carried` values the rest of the sample goes on from), so that
        # neither gathering their lanes nor finishing the sample recomputes them. So are
        # the BSDF facts that decide how a lane gathers (a glossy lobe, the environment),
        # which later kernels then need not look up.
        diffuse = ~mi.has_flag(si.bsdf().flags(), mi.BSDFFlags.Glossy)
        sampler.schedule_state()
        dr.eval(si, active, carried, diffuse, gathered_env)
        # Gathers at the grid's pixels, interpolated in between; those with the
        # environment's light lend it only to lanes that take it too. A sample that no grid
        # pixel stands in for gathers itself, or shares a gather of its pixel's surface.
        return sparse_indirect(
            si, active, self._film_size, spp, self.gather_spacing,
            lambda s, a, unit, kind: self.gather_at(s, ctx, device, solution, a, unit, kind),
            diffuse, gathered_env, per_pixel, self.gather_lattice)

    def gather_at(self, si, ctx, device, solution, active, unit_albedo=False, kind=None):
        """The point-based gather at `si`, on the side the ray arrived from, weighted by
        the BSDF (exact cosine weights for purely diffuse BSDFs), or with `unit_albedo`
        (True, or a mi.Bool per lane) by the cosine lobe of albedo 1 (irradiance, asked
        at diffuse lanes only): a GatherResult, with the environment's light where it
        takes it (``self._environment``), in the lanes `kind` (mi.Bool), or by default
        where their BSDF's lobes are diffuse only. With `unit_albedo` True and `kind` no
        BSDF is looked up. Every gather of a render goes through here (a subclass or a
        test may replace it)."""
        bsdf = si.bsdf()
        side = dr.sign(si.wi.z)
        normal = si.sh_frame.n * side
        frame = mi.Frame3f(normal)
        if unit_albedo is True:
            def lobe(local, cos_weight):
                return mi.Color3f(cos_weight / dr.pi)
        else:
            diffuse_only = ~mi.has_flag(bsdf.flags(), mi.BSDFFlags.Glossy)
            albedo = bsdf.eval_diffuse_reflectance(si, active)
            if unit_albedo is not False:
                albedo = dr.select(unit_albedo, 1.0, albedo)

            def lobe(local, cos_weight):
                wo = si.to_local(frame.to_world(local))
                f_cos = bsdf.eval(ctx, si, wo, active & ~diffuse_only)
                glossy = f_cos * (cos_weight / dr.maximum(local.z, 1e-6))
                return dr.select(diffuse_only, albedo * (cos_weight / dr.pi), glossy)

        # Pixels open to the environment take its light on the surfaces it is gathered by.
        environment = self._environment
        if environment is None:
            sky = None
        elif kind is None:
            sky = environment.sky(bsdf, active)
        else:   # EnvironmentLight.sky's triple, with the lanes given
            sky = (active & kind, environment.radiance, environment.cover_scale)

        # The raster turned by an angle hashed from the shading point (the compacted lanes
        # here have no sampler of their own): its error is noise, not stripes.
        return gather(device, si.p, normal, self.gather_settings, radiance=solution.radiance,
                      sh_power=solution.sh_power, light_spread=solution.light_spread,
                      lobe=lobe, active=active,
                      rotation=point_rotation(si.p), mirror_tint=self._mirror_tint,
                      environment=sky, mirror_bounces=self.camera_mirror_bounces(),
                      glass_ior=self._glass_ior)

    def aov_names(self):
        return [c for name in self.aovs for c in AOV_CHANNELS[name]]

    def to_string(self):
        return parameters_string('PcbIntegrator', self.parameters)


PcbIntegrator.__doc__ = with_parameter_rows(PcbIntegrator.__doc__, 'pcb')
mi.register_integrator('pcb', lambda props: PcbIntegrator(props))
