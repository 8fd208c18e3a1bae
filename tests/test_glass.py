"""Glass in the point cloud: gathers refract through glass surfels (scenes/glass_furnace.xml
against its analytic radiance, a ball lens against the scene's own dielectric), and glass
occludes where max_depth leaves no path through it."""

import os

import drjit as dr
import mitsuba as mi
import mi_pcb
import numpy as np
import pytest

from mi_pcb.gather import GatherSettings, NO_ELEMENT, follow_mirrors
from mi_pcb.raycast import raycast_octree

from furnace_renders import path_mean, pcb_mean
from paths import SCENES

TEXT = open(os.path.join(SCENES, 'glass_furnace.xml')).read()


def test01_glass_furnace_is_10(variants_ad_rgb):
    # The closed cube furnace (albedo 0.9, radiance 1) with a glass sphere inside: glass
    # neither absorbs nor emits, so 1 / (1 - 0.9) = 10 everywhere at max_depth -1. The
    # cube furnace's error sources and 2 % bound (test_cube_furnace test01). A gather that
    # loses its rays inside the glass loses their share of the hemisphere, times the
    # 1 / (1 - a) gain: a ray circling inside by total internal reflection (disc normals
    # tilt grazing paths past the critical angle) put it at 9.77, a gather that sees
    # glass as black at 5.
    assert pcb_mean(TEXT, -1) == pytest.approx(10.0, rel=0.02)


def test02_glass_occludes_at_max_depth_3(variants_ad_rgb):
    # At max_depth 3 the gather carries the surfels' direct light (camera hit, surfel,
    # emitter): a path through glass has two vertices more, so the sphere must look black
    # to it. Reference: path at max_depth 3, 4096 spp (its mean's noise < 0.1 %); pcb's
    # error sources as in test_mirror_furnace test02: 1.5 %. Seeing through the sphere
    # (a cloud without glass surfels) put the walls behind it in its place: +3.3 %.
    assert pcb_mean(TEXT, 3) == pytest.approx(path_mean(TEXT, 3), rel=0.015)


def test03_a_gather_ray_refracts_through_a_ball_lens_as_the_scene_does(variants_ad_rgb):
    # Rays from above through a glass ball (radius 0.4, index 1.5) onto a floor: the
    # cloud's refraction at its glass surfels against Mitsuba's own at the sphere (the
    # transmitted lobe at both surfaces). A disc stands for the sphere's tangent plane at
    # its centre, so a ray meeting it off-centre refracts about a normal up to
    # r / R (radius over the ball's) off the true one, at each of two surfaces: the
    # median angle between the leaving directions stays below 2 r / R (the straight path
    # is 30 degrees off).
    T = mi.ScalarTransform4f
    scene = mi.load_dict({
        'type': 'scene',
        'ball': {'type': 'sphere', 'radius': 0.4,
                 'bsdf': {'type': 'dielectric', 'int_ior': 1.5}},
        'floor': {'type': 'rectangle', 'to_world': T().translate([0, -1, 0])
                  @ T().rotate([1, 0, 0], -90) @ T().scale(3)},
        'light': {'type': 'point', 'position': [0, 3, 0]}})
    host = mi_pcb.bake(scene, surfels=40000, light_samples=1)
    glass = host.ior > 0
    assert np.allclose(host.ior[glass], 1.5, rtol=1e-3) and np.all(host.albedo[glass] == 0)
    cloud, settings = host.device(), GatherSettings()
    rng = np.random.default_rng(0)
    count = 64
    origin = np.array([0.05, 1.5, 0.0])
    target = np.stack([rng.uniform(-0.3, 0.3, count), np.zeros(count),
                       rng.uniform(-0.3, 0.3, count)], 1)
    d = target - origin
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    o = mi.Point3f(np.tile(origin, (count, 1)).T.astype(np.float32))
    d = mi.Vector3f(d.T.astype(np.float32))
    t, hit, _ = raycast_octree(cloud, o, d, cloud.ray_tmin, dr.inf, settings.disc_scale, True)
    element, leaving, _, _, _ = follow_mirrors(
        cloud, None, o, d, t, hit, settings,
        cloud.ray_tmin, mi.Bool(True), 4, cloud.ior)
    ray, ctx = mi.Ray3f(o, d), mi.BSDFContext()
    for _ in range(2):
        si = scene.ray_intersect(ray)
        bs, _ = si.bsdf().sample(ctx, si, 0.999, mi.Point2f(0.5))
        ray = si.spawn_ray(si.to_world(bs.wo))
    cos = np.sum(np.array(ray.d) * np.array(leaving), axis=0)
    angle = np.arccos(np.clip(cos, -1.0, 1.0))
    disc_radius = np.sqrt(4 * 0.4 ** 2 / glass.sum()) * settings.disc_scale   # area / pi
    assert np.all(np.array(element) != NO_ELEMENT)
    assert np.median(angle) < 2 * disc_radius / 0.4


def test04_a_gather_sees_the_sky_through_glass(variants_ad_rgb):
    # A floor (albedo 0.5) under a glass ball and a constant sky of radiance 1, the sky
    # taken through the gather raster: a gather pixel whose path through the ball leaves
    # the cloud sees the sky along its last ray. Glass neither absorbs nor emits, so the
    # floor keeps nearly all of its open-sky light (path's reference: 4096 spp). pcb's
    # floor is free of sampling noise (the raster weights a uniform sky exactly); the
    # camera's view of the ball follows its delta chain at 64 spp: 3 % on the mean, 5 %
    # on a block of 4 x 4 pixels. Taken as black, the refracted sky left the floor under
    # the ball at 0.57 of path's (the mean 12.8 % low).
    T = mi.ScalarTransform4f

    def scene(integrator):
        return mi.load_dict({
            'type': 'scene', 'integrator': integrator,
            'sensor': {'type': 'perspective', 'fov': 40,
                       'to_world': T().look_at([0, 3, 0.01], [0, 0, 0], [0, 0, -1]),
                       'film': {'type': 'hdrfilm', 'width': 16, 'height': 16,
                                'rfilter': {'type': 'box'}}},
            'sky': {'type': 'constant', 'radiance': 1.0},
            'floor': {'type': 'rectangle', 'bsdf': {'type': 'diffuse', 'reflectance': 0.5},
                      'to_world': T().rotate([1, 0, 0], -90).scale(2)},
            'ball': {'type': 'sphere', 'center': [0.6, 0.5, 0], 'radius': 0.4,
                     'bsdf': {'type': 'dielectric', 'int_ior': 1.5}}})

    pcb = np.array(mi.render(scene({'type': 'pcb', 'surfels': 8000, 'max_depth': -1,
                                    'env_light': 'raster'}), spp=64))
    path = np.array(mi.render(scene({'type': 'path', 'max_depth': -1}), spp=4096))
    assert pcb.mean() == pytest.approx(path.mean(), rel=0.03)
    blocks = pcb.reshape(4, 4, 4, 4, 3).mean(axis=(1, 3, 4)) / \
        path.reshape(4, 4, 4, 4, 3).mean(axis=(1, 3, 4))
    assert np.all(np.abs(blocks - 1) < 0.05)


def test05_a_thin_glass_slab_passes_a_gather_ray_parallel_to_itself(variants_ad_rgb):
    # A slab of glass 2 cm thick (less than its discs' radius at 20 000 surfels), rays at
    # 30 degrees to its normal: refracted in at the front face and out at the back, a ray
    # leaves parallel to itself. Its faces are planes, so the discs' normals are exact:
    # the angle stays at float round-off (0.05 degrees bounds it). Skipping the discs
    # near the entry by distance missed the back face of so thin a slab: 9.9 degrees.
    T = mi.ScalarTransform4f
    scene = mi.load_dict({
        'type': 'scene',
        'slab': {'type': 'cube', 'to_world': T().scale([1, 0.01, 1]),
                 'bsdf': {'type': 'dielectric', 'int_ior': 1.5}},
        'floor': {'type': 'rectangle', 'to_world': T().translate([0, -1, 0])
                  @ T().rotate([1, 0, 0], -90) @ T().scale(3)},
        'light': {'type': 'point', 'position': [0, 3, 0]}})
    host = mi_pcb.bake(scene, surfels=20000, light_samples=1)
    cloud, settings = host.device(), GatherSettings()
    count = 32
    x = np.linspace(-0.4, 0.4, count)
    d = np.array([np.sin(np.radians(30)), -np.cos(np.radians(30)), 0.0])
    o = np.stack([x - 0.5 * d[0] / -d[1], np.full(count, 0.5), np.zeros(count)], 1)
    o = mi.Point3f(o.T.astype(np.float32))
    d = mi.Vector3f(np.tile(d, (count, 1)).T.astype(np.float32))
    t, hit, _ = raycast_octree(cloud, o, d, cloud.ray_tmin, dr.inf, settings.disc_scale, True)
    assert np.all(host.ior[np.array(hit)] > 0)
    element, leaving, _, _, _ = follow_mirrors(
        cloud, None, o, d, t, hit, settings,
        cloud.ray_tmin, mi.Bool(True), 4, cloud.ior)
    cos = np.sum(np.array(leaving) * np.array(d), axis=0)
    assert np.all(np.array(element) != NO_ELEMENT)
    assert np.degrees(np.arccos(np.clip(cos, -1, 1))).max() < 0.05
