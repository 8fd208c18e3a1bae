"""The environment's light through the gather raster (mi_pcb.env_light, env_light='auto'
and 'raster'): closed forms, a path reference, leaks into closed rooms, and the choice
of which light goes which way."""

import os

import drjit as dr
import mitsuba as mi
import numpy as np
import pytest

import mi_pcb
from mi_pcb import env_light
from mi_pcb.gather import GatherSettings, gather
from mi_pcb.metrics import relmse

from paths import SCENES



def T():
    return mi.ScalarTransform4f()


def floor_scene(extra=None, env=None, sensor=None):
    """A diffuse floor (albedo 0.5, y = 0, 4 x 4) seen from above by an orthographic
    camera (0.04 x 0.04 around the origin, box filter), under `env`, with `extra` shapes."""
    scene = {'type': 'scene',
             'sensor': sensor or {
                 'type': 'orthographic',
                 'to_world': T().look_at([0, 0.5, 0], [0, 0, 0], [0, 0, 1]) @ T().scale(0.02),
                 'film': {'type': 'hdrfilm', 'width': 16, 'height': 16,
                          'rfilter': {'type': 'box'}}},
             'floor': {'type': 'rectangle', 'bsdf': {'type': 'diffuse', 'reflectance': 0.5},
                       'to_world': T().rotate([1, 0, 0], -90).scale(2)},
             'env': env or {'type': 'constant', 'radiance': 2.0}}
    scene.update(extra or {})
    return mi.load_dict(scene)


def pcb(**params):
    return mi.load_dict(dict({'type': 'pcb', 'surfels': 2000, 'max_depth': 3, 'cache': ''},
                             **params))


def lambert_view_factor(p, n, corners):
    """Form factor from a point `p` of normal `n` to a polygon (Lambert's formula: the
    sum over its edges of the angle they subtend times the cosine of their plane's
    normal with n, over 2 pi)."""
    r = np.asarray(corners, np.float64) - p
    total = 0.0
    for r0, r1 in zip(r, np.roll(r, -1, axis=0)):
        cross = np.cross(r0, r1)
        angle = np.arctan2(np.linalg.norm(cross), np.dot(r0, r1))
        total += angle * np.dot(n, cross) / np.linalg.norm(cross)
    return abs(total) / (2.0 * np.pi)


def test01_open_plane_under_a_constant_environment_is_albedo_times_radiance(
        variants_ad_rgb):
    # Nothing above the floor: every raster pixel is open, and the pixels' cosine weights
    # sum to pi (float32 sum: ~1e-7), so the gather is exactly the cosine-weighted
    # hemisphere integral, pi L albedo / pi. The camera pass samples nothing (the
    # environment is the only emitter), so there is no noise.
    for mode in ('auto', 'raster'):
        image = np.array(mi.render(floor_scene(), integrator=pcb(env_light=mode), spp=4))
        assert np.allclose(image, 0.5 * 2.0, rtol=1e-5), mode


def test02_plane_beside_a_large_black_wall_matches_the_closed_form(variants_ad_rgb):
    # A black wall (20 x 10) at distance 0.5 hides a little more than half of the floor's
    # hemisphere (its edge through the raster's centre: under random raster turns each
    # pixel's share is unbiased); the floor then sees albedo L (1 - F) with F from
    # Lambert's formula. The gather's clusters over-occlude (-1.2 % measured here, -0.3 %
    # without them, cf. test_gather's cluster bias bound of 2 %); 256 gathers (one per
    # pixel) give a standard error of ~0.1 %: 2 % bounds both.
    a, half_width, height = 0.5, 10.0, 10.0
    wall = {'wall': {'type': 'rectangle', 'bsdf': {'type': 'diffuse', 'reflectance': 0.0},
                     'to_world': T().translate([a, height / 2, 0]).rotate([0, 1, 0], -90)
                     @ T().scale([half_width, height / 2, 1])}}
    corners = [[a, 0, -half_width], [a, height, -half_width], [a, height, half_width],
               [a, 0, half_width]]
    # The pixels' hits lie within 0.02 of the origin: F varies by 1e-3 there.
    open_share = 1.0 - lambert_view_factor(np.zeros(3), np.array([0, 1, 0]), corners)
    assert 0.5 < open_share < 0.55
    image = np.array(mi.render(floor_scene(wall), integrator=pcb(
        surfels=20000, gather_spacing=1), spp=1))
    assert image.mean() == pytest.approx(0.5 * 2.0 * open_share, rel=0.02)
    # Without clusters the raster alone: within 0.8 %.
    image = np.array(mi.render(floor_scene(wall), integrator=pcb(
        surfels=20000, gather_spacing=1, max_solid_angle=0.0), spp=1))
    assert image.mean() == pytest.approx(0.5 * 2.0 * open_share, rel=0.008)


def test03_envmap_scene_matches_path_within_its_noise(variants_ad_rgb):
    # scenes/env_map.xml (a sky with a sun) at 32 x 32, max_depth 3, against path at
    # 2048 spp in 8 independent passes: the passes' spread gives the reference mean's
    # standard error (~3e-4 relative). pcb's channel means lie within 4 of those plus
    # 1 % (its cloud's own bias: +0.2 % at 256 x 256, +0.8 % here with the environment
    # sampled, +0.2 % through the raster). At 16 spp the raster's image has a quarter
    # of the sampled one's error (measured 1.4e-3 against 6.3e-3).
    res, passes = 32, 8
    scene = mi.load_file(os.path.join(SCENES, 'env_map.xml'), res=res, max_depth=3)
    path = mi.load_dict({'type': 'path', 'max_depth': 3})
    refs = np.stack([np.array(mi.render(scene, integrator=path, spp=256, seed=100 + k))
                     for k in range(passes)])
    ref = refs.mean(axis=0)
    standard_error = np.sqrt(refs.var(axis=0, ddof=1).sum(axis=(0, 1)) / passes) / res ** 2
    images = {mode: np.array(mi.render(scene, integrator=pcb(surfels=30000, env_light=mode),
                                       spp=16))
              for mode in ('auto', 'sample')}
    deviation = np.abs(images['auto'].mean(axis=(0, 1)) - ref.mean(axis=(0, 1)))
    assert np.all(deviation <= 4 * standard_error + 0.01 * ref.mean(axis=(0, 1)))
    assert relmse(images['auto'], ref) < 0.5 * relmse(images['sample'], ref)


@pytest.mark.parametrize('surfel_mode', ['area', 'camera'])
def test04_closed_box_under_an_environment_stays_dark(variants_ad_rgb, surfel_mode):
    # Inside a closed two-sided cube nothing of the constant environment outside may
    # arrive. Gathers at 4096 camera-ray hits inside, the cloud's own light set to 0, the
    # environment 1 and the cover scale pcb uses for the mode: what they gather is the
    # share of the hemisphere they see open. Camera-mode surfels leave gaps the cast at
    # radius_scale lets 1.4e-3 of it through (CAMERA_COVER_SCALE closes them); what
    # remains are hits on the cube's edges (1 in 20 000 measured).
    scene = mi.load_dict({
        'type': 'scene',
        'sensor': {'type': 'perspective', 'fov': 90,
                   'to_world': T().look_at([0, 0, 0.5], [0, -0.3, -1], [0, 1, 0]),
                   'film': {'type': 'hdrfilm', 'width': 32, 'height': 32}},
        'box': {'type': 'cube', 'bsdf': {'type': 'twosided',
                                         'bsdf': {'type': 'diffuse', 'reflectance': 0.5}}},
        'env': {'type': 'constant', 'radiance': 1.0}})
    cloud = mi_pcb.bake(scene, surfels=2000, light_samples=1, surfel_mode=surfel_mode)
    device = cloud.device()
    rng = np.random.default_rng(0)
    ray, _ = scene.sensors()[0].sample_ray(
        0.0, 0.5, mi.Point2f(*rng.random((2, 4096)).astype(np.float32)), mi.Point2f(0.5))
    si = scene.ray_intersect(ray)
    n = si.sh_frame.n * dr.sign(dr.dot(si.sh_frame.n, -ray.d))
    cover_scale = env_light.CAMERA_COVER_SCALE if surfel_mode == 'camera' else None
    environment = (mi.Bool(True), lambda d, active: dr.select(active, mi.Color3f(1.0), 0.0),
                   cover_scale)
    g = gather(device, si.p, n, GatherSettings(),
               radiance=dr.zeros(mi.Color3f, len(cloud)),
               sh_power=dr.zeros(mi.Float, dr.width(device.sh_power)),
               environment=environment, rotation=mi.Float(rng.random(4096).astype(np.float32)))
    seen_open = np.array(g.radiance)[0] / np.pi
    assert seen_open.mean() < 1e-5
    assert np.quantile(seen_open, 0.999) < 1e-3


def test05_auto_rasters_what_the_raster_takes_and_samples_the_rest(variants_ad_rgb):
    sky = {'type': 'envmap', 'filename': os.path.join(SCENES, 'textures', 'sky.exr')}
    light = {'light': {'type': 'rectangle', 'emitter': {'type': 'area', 'radiance': 5.0},
                       'to_world': T().translate([0, 2, 0]).rotate([1, 0, 0], 90)}}
    glass = {'pane': {'type': 'rectangle', 'bsdf': {'type': 'dielectric'},
                      'to_world': T().translate([0, 1, 0])}}
    # A constant environment: looked up as it is, nothing split off.
    light_of, _, how = env_light.environment_light(floor_scene(light), 'auto', 8)
    assert light_of.filtered is light_of.emitter and light_of.peaks is None
    assert not light_of.alone and '1 other emitter sampled' in how
    # The sky: its sun split off and sampled, the rest prefiltered to 16 x 9 texels.
    light_of, _, how = env_light.environment_light(floor_scene(env=sky), 'auto', 8)
    assert mi.traverse(light_of.filtered)['data'].shape[:2] == (9, 16 + 2)
    assert 0.3 < light_of.peak_share < 0.6 and 'peaks sampled' in how
    # 'raster' takes all of it; 'sample', and glass in 'auto', none.
    assert env_light.environment_light(floor_scene(env=sky), 'raster', 8)[0].peaks is None
    assert env_light.environment_light(floor_scene(env=sky), 'sample', 8)[0] is None
    light_of, _, how = env_light.environment_light(floor_scene(glass), 'auto', 8)
    assert light_of is None and 'see-through' in how
    light_of, level, how = env_light.environment_light(floor_scene(glass), 'raster', 8)
    assert light_of is not None and level == mi.LogLevel.Warn and 'see-through' in how
    # Only diffuse lobes are gathered.
    bsdfs = {'diffuse': True, 'roughconductor': False, 'plastic': False, 'conductor': False}
    for name, gathered in bsdfs.items():
        bsdf = mi.load_dict({'type': name})
        lanes = env_light.EnvironmentLight.gathered_by(mi.BSDFPtr(bsdf), mi.Bool(True))
        assert bool(lanes[0]) == gathered, name


def test06_peaks_and_prefiltered_copy_add_up_to_the_envmap(variants_ad_rgb):
    # The texel directions follow Mitsuba's envmap (its own texels come back from them);
    # the peaks and the rest share those texels, so their sum is the map; the box filter
    # keeps the rest's power to 1 %.
    scene = floor_scene(env={'type': 'envmap',
                             'filename': os.path.join(SCENES, 'textures', 'sky.exr')})
    env = scene.environment()
    data = np.array(mi.traverse(env)['data'])
    rows, columns = data.shape[0], data.shape[1] - env_light.ENVMAP_HALO_COLUMNS
    texels = np.array(env_light.eval_towards(env, env_light.lat_long_directions(columns,
                                                                              rows)))
    texels = texels.T.reshape(rows, columns, 3)
    own = data[:, 1:-1]
    assert np.allclose(texels, own, rtol=1e-4, atol=1e-5 * own.max())
    light, _, _ = env_light.environment_light(scene, 'auto', 8)
    peaks = np.array(mi.traverse(light.peaks)['data'])[:, 1:-1]
    excess = env_light.split_peaks(texels, env_light.PEAK_RATIO * env_light.power(texels)
                                   / (4 * np.pi))
    assert np.allclose(peaks, excess, rtol=1e-6, atol=1e-6)
    rest = texels - excess
    filtered = env_light.box_filter(rest, 16, 9)
    assert env_light.power(filtered) == pytest.approx(env_light.power(rest), rel=0.01)
    assert light.peak_share == pytest.approx(
        1 - env_light.power(rest) / env_light.power(texels))


def test07_glossy_surfaces_keep_sampling_the_environment(variants_ad_rgb):
    # Glossy lanes take none of the environment from the raster and sample it as before,
    # drawing the same samples: an all-glossy scene renders as with env_light 'sample'.
    scene = mi.load_dict({
        'type': 'scene',
        'sensor': {'type': 'perspective', 'fov': 60,
                   'to_world': T().look_at([0, 2, 2], [0, 0, 0], [0, 1, 0]),
                   'film': {'type': 'hdrfilm', 'width': 16, 'height': 16}},
        'floor': {'type': 'rectangle', 'bsdf': {'type': 'roughconductor', 'alpha': 0.3},
                  'to_world': T().rotate([1, 0, 0], -90).scale(2)},
        'ball': {'type': 'sphere', 'radius': 0.5, 'center': [0, 0.5, 0],
                 'bsdf': {'type': 'roughplastic'}},
        'env': {'type': 'constant', 'radiance': 1.0}})
    images = [np.array(mi.render(scene, integrator=pcb(env_light=mode), spp=4))
              for mode in ('auto', 'sample')]
    assert np.allclose(images[0], images[1], rtol=1e-5, atol=1e-6)


def test08_other_emitters_keep_their_samples_and_weights(variants_ad_rgb):
    # An area light beside a gathered environment: samples of the environment count
    # zero, the light's MIS weights are unchanged and the same samples are drawn, so
    # with a black environment the image is the one rendered with it sampled (float
    # rounding apart).
    light = {'light': {'type': 'rectangle', 'emitter': {'type': 'area', 'radiance': 5.0},
                       'to_world': T().translate([0.3, 1, 0]).rotate([1, 0, 0], 90)
                       @ T().scale(0.3)}}
    sensor = {'type': 'perspective', 'fov': 60,
              'to_world': T().look_at([0, 2, 2], [0, 0, 0], [0, 1, 0]),
              'film': {'type': 'hdrfilm', 'width': 16, 'height': 16}}
    scene = floor_scene(light, env={'type': 'constant', 'radiance': 0.0}, sensor=sensor)
    images = [np.array(mi.render(scene, integrator=pcb(env_light=mode), spp=16))
              for mode in ('auto', 'sample')]
    assert images[1].max() > 0.1
    assert np.allclose(images[0], images[1], rtol=1e-5, atol=1e-6)


def test09_pixels_of_diffuse_and_glossy_samples_share_gathers_by_kind(variants_ad_rgb):
    # A glossy ball on a diffuse floor under the sky: at the ball's silhouette a pixel's
    # samples are of both kinds (diffuse ones take the sky through the raster, glossy
    # ones sample it). A gather per sample, a grid gather at every pixel, and a sparse
    # grid must give the same image: the last two differ from one per sample by
    # -0.010 and -0.069 % (the raster turned per gather; at 658c035). Bound: 0.5 %.
    # Lending a pixel's gather to samples of the other kind moved the image's mean by
    # -0.56 % (measured with the per-pixel branch that gather_spacing 1 had before
    # 8788145): it fails. (The split by kind is not seen at the sparse grid's level: its
    # samples that gather alone are few.)
    T = mi.ScalarTransform4f
    scene = mi.load_dict({
        'type': 'scene',
        'sensor': {'type': 'perspective', 'fov': 40,
                   'to_world': T().look_at([0, 2.5, 3], [0, 0.3, 0], [0, 1, 0]),
                   'film': {'type': 'hdrfilm', 'width': 32, 'height': 32,
                            'rfilter': {'type': 'box'}}},
        'floor': {'type': 'rectangle', 'bsdf': {'type': 'diffuse', 'reflectance': 0.5},
                  'to_world': T().rotate([1, 0, 0], -90).scale(3)},
        'ball': {'type': 'sphere', 'center': [0, 0.5, 0], 'radius': 0.5,
                 'bsdf': {'type': 'roughconductor', 'alpha': 0.3}},
        'sky': {'type': 'constant', 'radiance': 1.0}})
    means = {}
    for name, gathers in (('each', dict(gather_samples=4, gather_spacing=1)),
                          ('shared', dict(gather_samples=1, gather_spacing=1)),
                          ('sparse', dict(gather_samples=1, gather_spacing=4))):
        image = mi.render(scene, integrator=pcb(surfels=4000, **gathers), spp=4, seed=3)
        means[name] = np.array(image).mean()
    assert means['shared'] == pytest.approx(means['each'], rel=0.005)
    assert means['sparse'] == pytest.approx(means['each'], rel=0.005)
