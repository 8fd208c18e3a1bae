"""Surfel placement (areas) and direct light (analytic cases)."""

import dataclasses
import math
import os

import drjit as dr
import mitsuba as mi
import numpy as np
import pytest

import mi_pcb

from meshes import triangle_mesh
from surfel_discs import disc_spread
from paths import SCENES


def shapes_scene():
    """One of each analytic shape, with its closed-form area."""
    T = mi.ScalarTransform4f
    d = {'type': 'scene',
         'sphere': {'type': 'sphere', 'radius': 0.5, 'center': [3, 0, 0]},
         'rect': {'type': 'rectangle', 'to_world': T().scale([2, 1, 1])},
         'cube': {'type': 'cube', 'to_world': T().translate([0, 3, 0]).scale(0.5)},
         'disk': {'type': 'disk', 'to_world': T().translate([0, -3, 0])},
         'cylinder': {'type': 'cylinder', 'radius': 0.3, 'p0': [-3, 0, -1], 'p1': [-3, 0, 1]}}
    area = math.pi + 8.0 + 6.0 + math.pi + 2 * math.pi * 0.3 * 2
    return mi.load_dict(d), area


def test01_area_mode_areas_sum_to_surface_area(variants_ad_rgb):
    scene, area = shapes_scene()
    cloud = mi_pcb.bake(scene, surfels=20000, light_samples=1)
    assert len(cloud) == pytest.approx(20000, abs=5)
    assert cloud.areas.sum() == pytest.approx(area, rel=0.01)
    # Every surfel lies on its shape: here, check the sphere's.
    on_sphere = np.abs(np.linalg.norm(cloud.positions - [3, 0, 0], axis=1) - 0.5) < 1e-4
    assert cloud.areas[on_sphere].sum() == pytest.approx(math.pi, rel=0.01)


def test02_two_sided_material_gets_back_twins(variants_ad_rgb):
    scene = mi.load_dict({'type': 'scene', 'rect': {
        'type': 'rectangle', 'bsdf': {'type': 'twosided', 'bsdf': {'type': 'diffuse'}}}})
    cloud = mi_pcb.bake(scene, surfels=1000, light_samples=1)
    assert len(cloud) == 2000
    assert np.sum(cloud.normals[:, 2] > 0.99) == 1000
    assert np.sum(cloud.normals[:, 2] < -0.99) == 1000


def test03_camera_mode_footprints_sum_to_area(variants_ad_rgb):
    # Two 2x2 squares, one behind the other, both well inside the frustum: camera
    # rays continue through surfaces, so both get their whole area.
    T = mi.ScalarTransform4f
    scene = mi.load_dict({
        'type': 'scene',
        'sensor': {'type': 'perspective', 'fov': 60,
                   'to_world': T().look_at(origin=[0.3, 0.2, 5], target=[0, 0, 0], up=[0, 1, 0]),
                   'film': {'type': 'hdrfilm', 'width': 64, 'height': 48}},
        'front': {'type': 'rectangle'},
        'back': {'type': 'rectangle', 'to_world': T().translate([0, 0, -1]).rotate([1, 0, 0], 20)}})
    cloud = mi_pcb.bake(scene, surfels=60000, surfel_mode='camera', frustum_scale=1.2,
                        light_samples=1)
    front = np.abs(cloud.positions[:, 2]) < 1e-4
    assert cloud.areas[front].sum() == pytest.approx(4.0, rel=0.01)
    assert cloud.areas[~front].sum() == pytest.approx(4.0, rel=0.01)
    assert len(cloud) == pytest.approx(60000, rel=0.1)


def test04_point_light_over_diffuse_plane(variants_ad_rgb):
    # L = rho / pi * I cos(theta) / d^2 with cos(theta) = h / d, at the centre; each light
    # sample is taken at a point of the surfel's disc, so within the most L varies over
    # the disc (disc_spread).
    rho, intensity, h = 0.6, 5.0, 0.7
    scene = mi.load_dict({
        'type': 'scene',
        'plane': {'type': 'rectangle', 'bsdf': {'type': 'diffuse', 'reflectance': rho}},
        'light': {'type': 'point', 'position': [0.2, -0.1, h], 'intensity': intensity}})
    cloud = mi_pcb.bake(scene, surfels=4000, light_samples=4)

    def radiance(xy):
        d2 = np.sum((xy - [0.2, -0.1]) ** 2, axis=1) + h * h
        return rho / np.pi * intensity * h / d2 ** 1.5

    xy = cloud.positions[:, :2]
    spread = disc_spread(radiance, xy, np.sqrt(np.asarray(cloud.areas) / np.pi))
    error = np.abs(cloud.radiance - radiance(xy)[:, None])
    assert np.all(error <= spread[:, None] + 1e-4 * radiance(xy)[:, None]), \
        (error / spread[:, None]).max()
    assert np.allclose(cloud.albedo, rho, rtol=1e-6)
    assert np.all(cloud.emission == 0)


DISK_RADIANCE = 3.0


def disk_light_ratio(light_samples):
    """(cloud, surfels on the plane, their radiance over the exact one) under a disk light
    of radius a at height h over a diffuse plane. Form factor from a point at offset r:
    F = (1 - (h^2 + r^2 - a^2) / sqrt((h^2 + r^2 + a^2)^2 - 4 a^2 r^2)) / 2, E = pi Le F,
    and the surfel reflects rho E / pi = rho Le F."""
    rho, le, a, h = 0.5, DISK_RADIANCE, 0.1, 0.5
    T = mi.ScalarTransform4f
    scene = mi.load_dict({
        'type': 'scene',
        'plane': {'type': 'rectangle', 'bsdf': {'type': 'diffuse', 'reflectance': rho}},
        'light': {'type': 'disk',
                  'to_world': T().translate([0, 0, h]).scale(a).rotate([1, 0, 0], 180),
                  'emitter': {'type': 'area', 'radiance': le}}})
    cloud = mi_pcb.bake(scene, surfels=20000, light_samples=light_samples)
    on_plane = np.abs(cloud.positions[:, 2]) < 1e-4
    r2 = np.sum(cloud.positions[on_plane, :2] ** 2, axis=1)
    s = h * h + r2 + a * a
    form_factor = 0.5 * (1 - (h * h + r2 - a * a) / np.sqrt(s * s - 4 * a * a * r2))
    return cloud, on_plane, cloud.radiance[on_plane] / (rho * le * form_factor)[:, None]


def test05_small_disk_light_over_diffuse_plane(variants_ad_rgb):
    # Surfel light under a disk light against its form factor (disk_light_ratio).
    cloud, on_plane, ratio = disk_light_ratio(64)
    assert ratio.mean() == pytest.approx(1.0, abs=0.005)
    assert np.sqrt(np.mean((ratio - 1) ** 2)) < 0.03   # 64 samples of Monte Carlo noise
    # The emitter's own surfels carry its emission, facing down.
    light = ~on_plane
    assert np.allclose(cloud.emission[light], DISK_RADIANCE)
    assert np.allclose(cloud.normals[light], [0, 0, -1], atol=1e-5)


def test06_delta_and_black_surfaces_occlude_but_do_not_bleed(variants_ad_rgb):
    scene = mi.load_dict({
        'type': 'scene',
        'mirror': {'type': 'rectangle', 'bsdf': {'type': 'conductor'}},
        'black': {'type': 'rectangle', 'to_world': mi.ScalarTransform4f().translate([3, 0, 0]),
                  'bsdf': {'type': 'diffuse', 'reflectance': 0.0}},
        'light': {'type': 'point', 'position': [0, 0, 1], 'intensity': 1.0}})
    cloud = mi_pcb.bake(scene, surfels=2000, light_samples=2)
    assert len(cloud) == 2000
    assert np.all(cloud.albedo == 0) and np.all(cloud.radiance == 0)


def test07_settings_are_validated(variants_ad_rgb):
    scene, _ = shapes_scene()
    for bad, name in (({'surfels': -1}, 'surfels'), ({'surfel_mode': 'grid'}, 'surfel_mode'),
                      ({'leaf_size': 0}, 'leaf_size'), ({'light_samples': 0}, 'light_samples'),
                      ({'frustum_scale': 0.5}, 'frustum_scale')):
        with pytest.raises(ValueError, match=f"'{name}'"):
            mi_pcb.bake(scene, **bad)


def closed_cube(rho):
    """Camera at the centre of a closed diffuse cube of albedo rho emitting 1 inwards:
    radiance 1 / (1 - rho) everywhere; most of the cube lies outside the frustum."""
    return mi.load_dict({
        'type': 'scene',
        'sensor': {'type': 'perspective', 'fov': 90,
                   'film': {'type': 'hdrfilm', 'width': 16, 'height': 16}},
        'cube': {'type': 'cube', 'flip_normals': True, 'to_world': mi.ScalarTransform4f().scale(2),
                 'bsdf': {'type': 'diffuse', 'reflectance': rho},
                 'emitter': {'type': 'area', 'radiance': 1.0}}})


def test08_camera_mode_covers_surfaces_outside_the_frustum(variants_ad_rgb):
    # The frustum sees a fifth of the cube; the line bundles must cover the rest. A
    # face of side 4 takes the points of a lattice of spacing h = sqrt(96 / 6000): its
    # count is off by at most a row along each edge, 2 h / 4 (8 %); the whole cube's
    # errors average out (1 %).
    cloud = mi_pcb.bake(closed_cube(0.9), surfels=6000, surfel_mode='camera', light_samples=1)
    assert cloud.areas.sum() == pytest.approx(96.0, rel=0.01)
    h = math.sqrt(96 / 6000)
    for axis in range(3):
        for side in (-2, 2):
            face = np.abs(cloud.positions[:, axis] - side) < 1e-4
            assert cloud.areas[face].sum() == pytest.approx(16.0, rel=2 * h / 4)
    # Furnace: 10 where rho = 0.9. Tolerance 4 %: area mode loses 2.8 % here (the cube's
    # edges, issue 8, a gather fault); camera mode may not lose more than that plus 1 %.
    # 64 light samples: emitter sampling of the cube from points near its edges is
    # heavy-tailed (1 / r^2), its mean over the cloud is +-8 % at 4 samples, 0.5 % at 64.
    image = np.array(mi.render(closed_cube(0.9), integrator=mi.load_dict(
        {'type': 'pcb', 'surfels': 6000, 'surfel_mode': 'camera', 'light_samples': 64}), spp=4))
    assert image.mean() == pytest.approx(10.0, rel=0.04)


def test09_camera_mode_indirect_light_matches_area_mode(variants_ad_rgb):
    # Cornell box: the tall box's top lies at eye height, seen edge-on by the camera.
    # Both modes gather with the same kernel from clouds of one density, so their
    # indirect light may differ by the clouds' discretisation only: 3 % (issue 8).
    scene = mi.load_file(os.path.join(SCENES, 'cornell_box.xml'), res=32)
    indirect = {}
    for mode in ('area', 'camera'):
        integrator = mi.load_dict({'type': 'pcb', 'max_depth': 3, 'surfels': 30000,
                                   'surfel_mode': mode, 'aovs': 'indirect'})
        indirect[mode] = np.array(mi.render(scene, integrator=integrator, spp=4))[..., 3:6]
    ratio = indirect['camera'].mean(axis=(0, 1)) / indirect['area'].mean(axis=(0, 1))
    assert ratio == pytest.approx(np.ones(3), abs=0.03)


def test10_stratified_light_samples_beat_independent_ones(variants_ad_rgb):
    # test05's disk light at 16 samples. One independent sample has a relative standard
    # deviation of 0.17 here (16 independent samples: RMS 0.044, measured); a
    # Hammersley set shifted per surfel converges at least as N^-3/4 on this smooth
    # integrand, 16^-3/4 x 0.17 = 0.021. Bound: 0.025, below half of independent sampling.
    cloud, on_plane, ratio = disk_light_ratio(16)
    assert ratio.mean() == pytest.approx(1.0, abs=0.005)
    assert np.sqrt(np.mean((ratio - 1) ** 2)) < 0.025


@pytest.mark.parametrize('shape', ['cube', 'triangle', 'long_box'])
def test11_area_mode_discs_cover_meshes_up_to_their_edges(variants_ad_rgb, shape):
    # The gather draws every disc at COVER_SCALE times its radius. A mesh's lattice of cells
    # whose surfels lie half a cell inside the sides covers the whole surface with such
    # discs (a cell of aspect up to 2.4 lies within 1.5 r of its centre), so every point
    # of the surface must lie in the plane of some disc and within its reach: 0 points
    # uncovered of 20 000 uniform ones, up to the edges and corners (the old placement
    # through the mesh's triangle sampling left 1e-3 of a cube's hemispheres uncovered).
    # A lone triangle (no partner to form a quad) is covered once its sides span several
    # cells (here ~30); with ~5 cells a side its corners stick out (2 of 20 000 points at
    # 300 surfels, 1.03 times the reach), and angles far below 45 degrees leave slivers.
    from mi_pcb.gather import COVER_SCALE
    T = mi.ScalarTransform4f
    shapes = {'cube': {'type': 'cube', 'to_world': T().scale([1.0, 0.5, 2.0])},
              'triangle': triangle_mesh([[0, 0, 0], [2, 0, 0], [0.2, 1.8, 0]], [[0, 1, 2]]),
              'long_box': {'type': 'cube', 'to_world': T().scale([10.0, 1.0, 0.2])}}
    scene = mi.load_dict({'type': 'scene', 'shape': shapes[shape]})
    cloud = mi_pcb.bake(scene, surfels=1500, light_samples=1)
    rng = np.random.default_rng(1)
    sample = mi.Point2f(rng.random(20000).astype(np.float32), rng.random(20000).astype(np.float32))
    x = np.array(scene.shapes()[0].sample_position(0.0, sample).p).T
    reach = COVER_SCALE * cloud.radii
    covered = np.zeros(len(x), bool)
    for p, n, r in zip(cloud.positions, cloud.normals, reach):
        d = x - p
        height = d @ n
        covered |= (np.abs(height) < 1e-5) & (np.sum(d * d, axis=1) - height ** 2 <= r * r)
    assert np.count_nonzero(~covered) == 0
    assert cloud.areas.sum() == pytest.approx(float(scene.shapes()[0].surface_area()[0]),
                                              rel=1e-5)


def zero_area_mesh():
    """Two triangles whose corners lie on one line (zero area)."""
    return triangle_mesh([[0, 0, 0], [1, 1, 1], [2, 2, 2], [3, 3, 3]], [[0, 1, 2], [1, 2, 3]])


def test12_zero_area_shapes_are_skipped_with_one_warning(variants_ad_rgb):
    # A rectangle (area 4) beside a mesh of zero-area triangles: the mesh gets no
    # surfels, the rectangle all of them, and the bake warns once, naming the count.
    scene = mi.load_dict({'type': 'scene', 'flat': {'type': 'rectangle'},
                          'line': zero_area_mesh()})
    with pytest.warns(UserWarning, match='1 shape') as record:
        cloud = mi_pcb.bake(scene, surfels=1000, light_samples=1)
    assert len(record) == 1
    assert len(cloud) == 1000
    assert cloud.areas.sum() == pytest.approx(4.0, rel=1e-5)
    assert np.all(np.abs(cloud.positions[:, 2]) < 1e-6)


def test13_scene_of_zero_area_has_no_cloud_and_renders_direct_light(variants_ad_rgb):
    # The only shape has no area: no cloud, and pcb renders what it sees directly, here
    # the constant environment (radiance 0.5 exactly, wherever the camera looks).
    scene = mi.load_dict({
        'type': 'scene', 'line': zero_area_mesh(),
        'env': {'type': 'constant', 'radiance': 0.5},
        'sensor': {'type': 'perspective', 'film': {'type': 'hdrfilm', 'width': 8, 'height': 8}}})
    with pytest.warns(UserWarning, match='zero or non-finite area'):
        assert mi_pcb.bake(scene, surfels=1000) is None
    with pytest.warns(UserWarning, match='zero or non-finite area'):
        image = np.array(mi.render(scene, integrator=mi.load_dict(
            {'type': 'pcb', 'surfels': 1000, 'cache': ''}), spp=1))
    assert np.allclose(image, 0.5, rtol=1e-6)


def test14_surfel_count_beyond_host_memory_is_refused_before_baking(variants_ad_rgb):
    # The bound is the host's memory over the bake's measured peak bytes per surfel: the
    # largest count that fits is accepted (settings only, nothing allocated), one more
    # is refused at once, naming the parameter and the memory.
    from mi_pcb.parameters import BAKE_BYTES_PER_SURFEL, host_memory_bytes, max_surfels
    from mi_pcb.settings import BakeSettings
    limit = max_surfels()
    assert limit * BAKE_BYTES_PER_SURFEL <= host_memory_bytes() < (limit + 1) * BAKE_BYTES_PER_SURFEL
    assert BakeSettings(surfels=limit).surfels == limit
    with pytest.raises(ValueError, match=rf"'surfels' must be at most {limit}: .* GiB of memory"):
        BakeSettings(surfels=limit + 1)
    scene, _ = shapes_scene()
    with pytest.raises(ValueError, match="'surfels' must be at most") as error:
        mi_pcb.bake(scene, surfels=999_999_999_999)
    assert '\n' not in str(error.value)


def test15_one_integrator_renders_a_scene_without_area_after_one_with(variants_ad_rgb):
    # The same pcb and pcb_surfels integrators render a lit room, then a scene whose only
    # shape has no area: that one has no cloud and shows its constant environment (0.5).
    room = mi.load_dict({
        'type': 'scene', 'flat': {'type': 'rectangle'},
        'env': {'type': 'constant', 'radiance': 0.5},
        'sensor': {'type': 'perspective', 'film': {'type': 'hdrfilm', 'width': 8, 'height': 8},
                   'to_world': mi.ScalarTransform4f().look_at([0, 0, 3], [0, 0, 0], [0, 1, 0])}})
    empty = mi.load_dict({
        'type': 'scene', 'line': zero_area_mesh(),
        'env': {'type': 'constant', 'radiance': 0.5},
        'sensor': {'type': 'perspective', 'film': {'type': 'hdrfilm', 'width': 8, 'height': 8}}})
    for plugin in ('pcb', 'pcb_surfels'):
        integrator = mi.load_dict({'type': plugin, 'surfels': 500, 'light_samples': 2})
        assert np.array(mi.render(room, integrator=integrator, spp=1)).mean() > 0
        with pytest.warns(UserWarning, match='zero or non-finite area'):
            image = np.array(mi.render(empty, integrator=integrator, spp=1))
        assert np.allclose(image, 0.5, rtol=1e-6)


def row_of_shapes(count, scale):
    """`count` rectangles, cubes and spheres in a row, every fourth one two-sided."""
    T = mi.ScalarTransform4f
    scene = {'type': 'scene'}
    for i in range(count):
        bsdf = {'type': 'twosided', 'bsdf': {'type': 'diffuse'}} if i % 4 == 0 else \
            {'type': 'diffuse'}
        scene[f'shape{i}'] = {'type': ('rectangle', 'cube', 'sphere')[i % 3], 'bsdf': bsdf,
                              'to_world': T().translate([2.0 * i, 0, 0]).scale(scale + 0.01 * i)}
    return mi.load_dict(scene)


def test16_area_mode_compiles_once_for_any_number_of_shapes(variants_ad_rgb):
    # Area mode places every shape's surfels in one kernel whose per-shape values (vertex
    # buffers, shape ids, where each shape's surfels start) reach it as arrays, never as
    # literals in its code. So once it has run, neither the same scene again nor a scene
    # of another number of shapes, sizes and places compiles a kernel: 0 kernels missed
    # Dr.Jit's in-memory cache. (The placement before it compiled one per shape of every
    # new scene, their offsets in one concatenation being literals: 49 for 50 shapes.)
    from mi_pcb.settings import BakeSettings
    from mi_pcb.surfels import sample_surfels
    settings = BakeSettings(surfels=5000)
    first = row_of_shapes(12, 0.5)
    sample_surfels(first, settings)
    for scene in (first, row_of_shapes(31, 0.3)):
        dr.set_flag(dr.JitFlag.KernelHistory, True)
        try:
            dr.kernel_history()
            samples = sample_surfels(scene, settings)
            history = dr.kernel_history()
        finally:
            dr.set_flag(dr.JitFlag.KernelHistory, False)
        assert len(samples) > 5000   # the surfels and the two-sided shapes' twins
        compiled = [k for k in history if k['type'] == dr.KernelType.JIT and not k['cache_hit']]
        assert len(compiled) == 0


def test17_area_mode_beside_a_live_instanced_scene(variants_ad_rgb):
    # Shapes of other scenes alive in the process (here an instance and its shape group,
    # which have no sample_position) do not enter the placement of this one: its sphere
    # and rectangle get their surfels, over their exact areas.
    from mi_pcb.settings import BakeSettings
    from mi_pcb.surfels import sample_surfels
    instanced = mi.load_dict({'type': 'scene',
                              'group': {'type': 'shapegroup', 'ball': {'type': 'sphere'}},
                              'copy': {'type': 'instance',
                                       'shape': {'type': 'ref', 'id': 'group'}}})
    scene = mi.load_dict({'type': 'scene', 'ball': {'type': 'sphere'},
                          'square': {'type': 'rectangle'}})
    samples = sample_surfels(scene, BakeSettings(surfels=1000))
    assert len(samples) == 1000
    assert abs(float(dr.sum(samples.area)[0]) - (4 * math.pi + 4)) < 1e-3 * (4 * math.pi + 4)
    del instanced


def test18_a_small_sphere_gets_enough_discs_for_its_outline(variants_ad_rgb):
    # A 2.5-cm sphere beside a 24 m^2 floor: by area alone 10 of 30 000 surfels, whose
    # discs (drawn at COVER_SCALE times their radius) widened its outline 1.9 times.
    # With the floor of MIN_SURFELS_PER_SHAPE the outline grows by at most
    # 4 COVER_SCALE^2 / N of pi R^2 (a disc tangent near the outline overhangs it by
    # (COVER_SCALE r)^2 / 2R, r = 2R / sqrt(N)), the 5 % the floor is chosen for. The
    # union of the projected discs is measured by 40 000 uniform points over
    # [-2R, 2R]^2 (1 % standard error): within 5 % plus 3 standard errors, and not below
    # pi R^2 by more than those (measured: 1.043-1.044; 1.78-1.81 without the floor).
    from mi_pcb.gather import COVER_SCALE
    from mi_pcb.parameters import MIN_SURFELS_PER_SHAPE
    R, total = 0.025, 30000
    T = mi.ScalarTransform4f
    scene = mi.load_dict({'type': 'scene',
                          'floor': {'type': 'rectangle', 'to_world': T().scale([6.0, 1.0, 1.0])},
                          'ball': {'type': 'sphere', 'radius': R, 'center': [0, 0, 1]}})
    cloud = mi_pcb.bake(scene, surfels=total, light_samples=1)
    assert len(cloud) == total
    on_ball = np.abs(np.linalg.norm(cloud.positions - [0, 0, 1], axis=1) - R) < 1e-4
    count = int(on_ball.sum())
    assert count >= MIN_SURFELS_PER_SHAPE
    p, n = cloud.positions[on_ball] - [0, 0, 1], cloud.normals[on_ball]
    reach = COVER_SCALE * cloud.radii[on_ball]
    rng = np.random.default_rng(3)
    samples = rng.uniform(-2 * R, 2 * R, (40000, 2))
    bound = 1 + 4 * COVER_SCALE ** 2 / count
    assert bound <= 1.05
    for view in ([0, 0, 1], [1, 0, 0], [0.6, 0.8, 0]):
        v = np.array(view, np.float64)
        u = np.cross(v, [0, 0, 1] if abs(v[2]) < 0.9 else [1, 0, 0])
        u /= np.linalg.norm(u)
        w = np.cross(v, u)
        q = samples[:, :1] * u + samples[:, 1:] * w                   # points on the image plane
        # Where the line q + t v meets each disc's plane, and whether it lies within reach.
        vn = n @ v
        t = ((p @ n.T).diagonal()[None, :] - q @ n.T) / np.where(np.abs(vn) > 1e-6, vn, 1e-6)
        hit = q[:, None, :] + t[:, :, None] * v - p[None, :, :]
        inside = np.sum(hit * hit, axis=2) <= reach[None, :] ** 2
        area = inside.any(axis=1).mean() * (4 * R) ** 2 / (math.pi * R * R)
        assert 1 - 0.03 <= area <= 1.05 + 0.03, (view, area, count)


def test19_a_bake_without_a_count_chooses_it_from_the_scene(variants_ad_rgb):
    # surfels=0 (the default): AUTO_SURFELS, or 1 / FLOOR_SHARE times every shape's
    # floor where the scene has many shapes (so each gets MIN_SURFELS_PER_SHAPE), at
    # most AUTO_SURFELS_MAX. Area mode places exactly the count (one-sided shapes here).
    from mi_pcb.parameters import (AUTO_SURFELS, AUTO_SURFELS_MAX, FLOOR_SHARE,
                                   MIN_SURFELS_PER_SHAPE, auto_surfel_count)
    T = mi.ScalarTransform4f
    floor = {'type': 'rectangle', 'to_world': T().scale([3.0, 3.0, 1.0])}
    few = mi.load_dict({'type': 'scene', 'floor': floor})
    assert len(mi_pcb.bake(few, light_samples=1)) == AUTO_SURFELS
    shapes = {f'ball{k}': {'type': 'sphere', 'radius': 0.05, 'center': [k % 8 - 4, k // 8, 1]}
              for k in range(40)}
    many = mi.load_dict({'type': 'scene', 'floor': floor, **shapes})
    expected = int(np.ceil(41 * MIN_SURFELS_PER_SHAPE / FLOOR_SHARE))
    assert expected > AUTO_SURFELS
    cloud = mi_pcb.bake(many, light_samples=1)
    assert len(cloud) == expected
    on_ball = cloud.positions[:, 2] > 0.5
    assert on_ball.sum() >= 40 * MIN_SURFELS_PER_SHAPE
    assert auto_surfel_count(10 ** 6) == AUTO_SURFELS_MAX


def test20_the_placement_is_evaluated_in_one_kernel(variants_ad_rgb):
    # Every field of the placement, and again once the hidden surfels are left out (the
    # floor under the Cornell box's blocks), is evaluated together, so gathering all of
    # them runs one kernel. A field left unevaluated was traced again by each gather from
    # it, one kernel per component: the edge clips' nine kernels of the whole placement's
    # code (a third of the CPU's sampling stage at 200 000 surfels); the kept surfels'
    # fields 23.
    from mi_pcb.bake import _unhidden
    from mi_pcb.scenes import cornell_box
    from mi_pcb.settings import BakeSettings
    from mi_pcb.surfels import sample_surfels

    def gather_kernels(samples):
        fields = [getattr(samples, field.name) for field in dataclasses.fields(samples)]
        index = len(samples) - 1 - dr.arange(mi.UInt32, len(samples))    # reversed
        dr.eval(index)
        with dr.scoped_set_flag(dr.JitFlag.KernelHistory, True):
            dr.kernel_history()
            dr.eval(*(dr.gather(type(value), value, index) for value in fields))
            history = dr.kernel_history()
        return sum(k['type'] == dr.KernelType.JIT for k in history)

    scene = cornell_box(8)
    placement = sample_surfels(scene, BakeSettings(surfels=4000))
    assert gather_kernels(placement) == 1
    kept, _ = _unhidden(scene, placement)
    assert len(kept) < len(placement)
    assert gather_kernels(kept) == 1
