"""The octree gather against the brute-force reference gather, and its helpers."""

import os

import drjit as dr
import mitsuba as mi
import numpy as np
import pytest

import mi_pcb
from mi_pcb.gather import (NODE_FLAG, GatherSettings, gather, index_rotation, is_cap,
                           reference_gather, regather)
from mi_pcb.raster import make_raster
from mi_pcb.scenes import cornell_box

from camera_hits import camera_hits
from harmonics_reference import node_harmonics
from meshes import triangle_mesh
from paths import SCENES


@pytest.fixture
def cornell_cloud(variants_ad_rgb):
    scene = cornell_box(16)
    cloud = mi_pcb.bake(scene, surfels=20000, light_samples=4)
    # Gather points: where random camera rays first hit the scene.
    si = camera_hits(scene, 512)
    return cloud, si.p, si.sh_frame.n


def relative_l1(a, b):
    return float(np.abs(a - b).sum() / np.abs(b).sum())


def test01_octree_gather_converges_to_brute_force(variants_ad_rgb, cornell_cloud):
    host, p, n = cornell_cloud
    cloud = host.device()
    ref = reference_gather(cloud, p, n, GatherSettings())
    ref_radiance = ref.radiance.numpy()
    errors = {}
    for max_solid_angle in (0.1, 0.03, 0.0):
        g = gather(cloud, p, n, GatherSettings(max_solid_angle=max_solid_angle))
        errors[max_solid_angle] = relative_l1(g.radiance.numpy(), ref_radiance)
        # Mean light within 5 % at every setting (clusters' harmonics approximate).
        assert g.radiance.numpy().mean(axis=1) == pytest.approx(ref_radiance.mean(axis=1),
                                                                 rel=0.05)
        if max_solid_angle == 0.0:
            # No clusters: the same discs, so the same covered hemisphere.
            assert np.allclose(g.occlusion.numpy(), ref.occlusion.numpy(), atol=1e-5)
            # and the same nearest disc but for ties between coplanar neighbours (their
            # ray distances are equal, a fifth of the pixels here): those swap one
            # surfel's light-sample noise for its neighbour's, unbiased, ~0.1 % on the
            # mean of ~5000 swapped pixels with 4 light samples. 0.5 % bounds it.
            assert g.radiance.numpy().mean(axis=1) == pytest.approx(
                ref_radiance.mean(axis=1), rel=5e-3)
        if max_solid_angle == 0.03:
            # The default clusters' bias (see the comment at `accept` in gather.py):
            # -1.0..+0.2 % per channel here over raster_res 8 to 12 with round caps
            # (5ddc260; +2.1..+2.4 % when caps had rims, which sent pixels to the exact
            # cast); 1.5 % bounds that plus
            # the tie swaps' 0.5 %.
            assert g.radiance.numpy().mean(axis=1) == pytest.approx(
                ref_radiance.mean(axis=1), rel=0.015)
    # Stated tolerances (relative L1 over the hits of 512 camera rays), tightening towards 0;
    # at 0 only the tie swaps above remain (a fifth of the pixels, ~10 % apart: ~2 %).
    assert errors[0.1] < 0.12 and errors[0.03] < 0.09 and errors[0.0] < 0.03
    assert errors[0.0] < errors[0.03] < errors[0.1]


def test02_without_clusters_gather_equals_reference_for_uniform_light(variants_ad_rgb,
                                                                     cornell_cloud):
    # Every disc sends 1 (0 from behind): without clusters the gather sees the nearest
    # disc the reference's exact ray cast sees, so both sum the same pixel weights, for
    # the same raster rotation per lane. Only a tie of a front and a back disc at one
    # distance (a solid's edge) may differ, in a few lanes: a pixel (weight <= 4 / res^2
    # = 0.0625) whose direction grazes the edge, or two where the edge line crosses
    # two pixel directions of a turned raster within float error (seen once in 473 lanes).
    host, p, n = cornell_cloud
    cloud = host.device()
    ones = dr.full(mi.Color3f, 1.0, len(host))
    power = host.node_harmonics().power(ones)
    settings = GatherSettings(max_solid_angle=0.0)
    rotation = index_rotation(dr.arange(mi.UInt32, dr.width(p)))
    g = gather(cloud, p, n, settings, radiance=ones, sh_power=power,
               rotation=rotation).radiance.numpy()[0]
    ref = reference_gather(cloud, p, n, settings, radiance=ones,
                           rotation=rotation).radiance.numpy()[0]
    diff = np.abs(g - ref)
    assert np.mean(diff <= 1e-5) >= 0.99
    assert diff.max() <= 2 * 0.0625 + 1e-5
    # So the means agree within 1 % of the lanes x 0.125 over the mean (~2.27): 5.5e-4.
    assert g.mean() == pytest.approx(ref.mean(), rel=0.01 * 0.125 / 2.27)


@pytest.mark.parametrize('radius_scale', [1.0, 1.5])
def test03_cosine_lobe_of_uniform_closed_scene_is_pi(variants_ad_rgb, radius_scale):
    # Inside a closed sphere of uniform radiance 1 every pixel sees 1: the sum is pi, at
    # every radius_scale of the documented range (true discs alone leave gaps: 1.0 once
    # saw 0.951 pi).
    scene = mi.load_dict({'type': 'scene', 'sphere': {
        'type': 'sphere', 'flip_normals': True, 'bsdf': {'type': 'diffuse', 'reflectance': 0.5},
        'emitter': {'type': 'area', 'radiance': 1.0}}})
    host = mi_pcb.bake(scene, surfels=5000, light_samples=4)
    cloud = host.device()
    idx = mi.UInt32(np.arange(0, len(host), 25, dtype=np.uint32))
    p = dr.gather(mi.Point3f, cloud.positions, idx)
    n = dr.gather(mi.Vector3f, cloud.normals, idx)
    ones = dr.full(mi.Color3f, 1.0, len(host))
    power = host.node_harmonics().power(ones)
    g = gather(cloud, p, n, GatherSettings(radius_scale=radius_scale), radiance=ones,
               sh_power=power)
    # Energy lost between discs: at most 2e-4 on average (what albedo 0.99 tolerates)
    # and one raster pixel (the largest pixel weight, 1.9 % of pi) anywhere: a gap
    # between the discs that the exact cast against every disc sees too (reference_gather).
    pixel = make_raster(GatherSettings().raster_res).cos_weight.max()
    assert g.radiance.numpy().mean() == pytest.approx(np.pi, rel=2e-4)
    assert g.radiance.numpy().min() >= np.pi - 1.01 * pixel
    assert g.occlusion.numpy().mean() == pytest.approx(1.0, abs=2e-4)


def test04_node_harmonics_on_device_match_the_host_reference(variants_ad_rgb, cornell_cloud):
    # The bake's node harmonics (summed on the device, level by level) against every
    # node's float64 sum over its own surfels: equal to float32 rounding.
    host, _, _ = cornell_cloud
    device = host.device()
    # The cloud's surfels are in octree order already.
    sh_area, sh_power = node_harmonics(host.octree, host.normals, host.radii, host.radiance,
                                       order=np.arange(len(host)))
    area = device.sh_area.numpy().reshape(-1, 9)
    power = device.sh_power.numpy().reshape(-1, 3, 9)
    assert np.allclose(area, sh_area, atol=1e-5 * np.abs(sh_area).max())
    assert np.allclose(power, sh_power, atol=1e-5 * np.abs(sh_power).max())


def test05_settings_are_validated():
    for kwargs, name in (({'max_solid_angle': -1.0}, 'max_solid_angle'),
                         ({'raster_res': 1}, 'raster_res'),
                         ({'radius_scale': 0.5}, 'radius_scale')):
        with pytest.raises(ValueError, match=f"'{name}'"):
            GatherSettings(**kwargs)


def rectangle_irradiance(corners, p):
    """Irradiance at p (normal +z) from a rectangle of radiance 1 with these corners:
    Lambert's formula, 1/2 sum over edges of the edge's angle times the z component of
    the unit normal of the plane through p and the edge."""
    v = corners - p
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    total = 0.0
    for a, b in zip(v, np.roll(v, -1, axis=0)):
        c = np.cross(a, b)
        total += np.arccos(np.clip(a @ b, -1.0, 1.0)) * c[2] / np.linalg.norm(c)
    return abs(total) / 2


def autocorrelation(e, lag):
    e = e - e.mean()
    return float((e[:-lag] * e[lag:]).sum() / (e * e).sum())


def wall_lit_floor(count, surfels, **extra):
    """A floor lit only by a wall of radiance 1 (x in [-1, 1], y = 1, z in [0, 1]), baked:
    (cloud, wall radiance, its node power, `count` points on a line across the floor,
    the wall's corners)."""
    T = mi.ScalarTransform4f
    scene = mi.load_dict(dict({
        'type': 'scene', 'floor': {'type': 'rectangle'},
        'wall': {'type': 'rectangle', 'to_world': T().translate([0, 1, 0.5])
                 @ T().rotate([1, 0, 0], 90) @ T().scale([1, 0.5, 1])},
        'light': {'type': 'point', 'position': [0, 0, 3]}}, **extra))
    host = mi_pcb.bake(scene, surfels=surfels, light_samples=1)
    wall = (host.normals[:, 1] < -0.5).astype(np.float32)
    radiance = mi.Color3f(np.repeat(wall[None], 3, axis=0))
    power = host.node_harmonics().power(radiance)
    points = np.stack([np.linspace(-0.5, 0.5, count), np.full(count, 0.2), np.zeros(count)], 1)
    corners = np.array([[-1, 1, 0], [1, 1, 0], [1, 1, 1], [-1, 1, 1]], np.float64)
    return host, radiance, power, points, corners


def test06_raster_error_is_not_a_pattern_along_a_floor(variants_ad_rgb):
    # A floor lit only by a wall of radiance 1 (x in [-1, 1], y = 1, z in [0, 1]): at
    # N = 512 points along a line across the floor the wall's irradiance is Lambert's
    # closed form. A raster fixed to the tangent frame gives every point the same pixel
    # layout, so its error is one smooth function of position: neighbours share it
    # (autocorrelation 0.91-0.98 at lags 1-4) and it is biased (+22 % here: the wall is a
    # crescent along the raster's rim). Turned by an angle per point, the errors at
    # distinct points are independent draws about the turned raster's mean error: their
    # sample autocorrelation is 0 +- 1 / sqrt(N) = 0.044, plus the share of the mean
    # error's slow variation along the line, var(b) / var(e) < (0.02 / 0.1)^2 = 0.04
    # (b, e: rms of the mean error and of the error, relative to the irradiance).
    # Bound: 4 / sqrt(N) + 0.07 = 0.25.
    host, radiance, power, points, corners = wall_lit_floor(512, 20000)
    count = len(points)
    exact = np.array([rectangle_irradiance(corners, q) for q in points])
    p = mi.Point3f(points.T.astype(np.float32))
    n = dr.zeros(mi.Vector3f, count) + mi.Vector3f(0, 0, 1)

    def error(rotation):
        g = gather(host.device(), p, n, GatherSettings(), radiance=radiance, sh_power=power,
                   rotation=rotation)
        return g.radiance.numpy()[0] - exact

    bound = 4 / np.sqrt(count) + 0.07
    turned = error(index_rotation(dr.arange(mi.UInt32, count)))
    assert max(autocorrelation(turned, lag) for lag in (1, 2, 3, 4)) < bound
    # The fixed raster fails the same bound.
    assert min(autocorrelation(error(None), lag) for lag in (1, 2, 3, 4)) > bound
    # Mean: each pixel sampled at a jittered point is unbiased (measured -0.2 % +- 0.3 %);
    # the pixels' centroids kept the radial quadrature's error of rings 0.17 wide in the
    # unit disc on a crescent this thin (+3.2 %). Bound: 4 standard errors of the mean
    # plus 1 % for the discs (as test16).
    bound = 4 * turned.std() / np.sqrt(count) + 0.01 * exact.mean()
    assert turned.mean() == pytest.approx(0.0, abs=bound)


def test07_pixels_that_see_a_mirror_follow_it(variants_ad_rgb):
    # The floor and wall of test06 and a mirror (conductor: albedo-0 surfels) in the plane
    # x = 1 facing -x. At points across the floor the wall and its mirror image (x -> 2 - x)
    # send light; the mirror's reflected rays cross x = 1 at y in [0.2, 1], z in [0, 1],
    # inside the mirror, so the exact irradiance is Lambert's formula for both
    # rectangles. Tolerance: the turned 8x8 raster's mean error on such crescents at the
    # horizon, +3.2 % for the wall alone (test06): 5 %.
    T = mi.ScalarTransform4f
    host, radiance, power, points, corners = wall_lit_floor(256, 30000, mirror={
        'type': 'rectangle', 'bsdf': {'type': 'conductor'},
        'to_world': T().translate([1, 0, 0.5]) @ T().rotate([0, 1, 0], -90)
        @ T().scale([0.5, 1, 1])})
    count = len(points)
    mirror = (host.normals[:, 0] < -0.5).astype(np.float32)
    assert mirror.sum() > 0 and np.all(host.albedo[mirror > 0] == 0)
    tint = mi.Color3f(np.repeat(mirror[None], 3, axis=0))
    image = corners * [-1, 1, 1] + [2, 0, 0]
    direct = np.array([rectangle_irradiance(corners, q) for q in points])
    mirrored = np.array([rectangle_irradiance(image, q) for q in points])
    p = mi.Point3f(points.T.astype(np.float32))
    n = dr.zeros(mi.Vector3f, count) + mi.Vector3f(0, 0, 1)
    rotation = index_rotation(dr.arange(mi.UInt32, count))

    def gathered(mirror_tint):
        return gather(host.device(), p, n, GatherSettings(), radiance=radiance, sh_power=power,
                      rotation=rotation, mirror_tint=mirror_tint).radiance.numpy()[0]

    assert gathered(tint).mean() == pytest.approx((direct + mirrored).mean(), rel=0.05)
    # Without the tints the mirror is black: the wall's light alone.
    assert gathered(None).mean() == pytest.approx(direct.mean(), rel=0.05)
    # The image sends 12 % of the wall's light: beyond the 5 %, so the first assertion fails
    # without the reflection (gathered +1.9 % with it, the image's share -6 %).
    assert mirrored.mean() > 0.1 * direct.mean()
    # No mirror bounce allowed (max_depth 3's camera gather): the mirror is black again.
    allowed = gather(host.device(), p, n, GatherSettings(), radiance=radiance, sh_power=power,
                     rotation=rotation, mirror_tint=tint, mirror_bounces=0)
    assert np.array_equal(allowed.radiance.numpy()[0], gathered(None))


def test08_a_recorded_gather_keeps_its_mirror_reflections(variants_ad_rgb):
    # test07's floor and wall and its mirror, tinted (reflectance 0.5): a gather recorded
    # through the mirror and re-integrated (the surfel bounces' regather) for new light
    # sees what a fresh gather of that light sees, pixel for pixel: the same sums up to
    # float32 round-off (1e-5). The fresh gather's cut reads the first light's spread, as
    # the recorded walk's did (the cut opens nodes whose light varies: the new light's
    # noise would open others).
    from mi_pcb.node_harmonics import node_light_spread
    T = mi.ScalarTransform4f
    host, radiance, power, points, _ = wall_lit_floor(64, 30000, mirror={
        'type': 'rectangle',
        'bsdf': {'type': 'conductor', 'specular_reflectance': {'type': 'rgb', 'value': 0.5}},
        'to_world': T().translate([1, 0, 0.5]) @ T().rotate([0, 1, 0], -90)
        @ T().scale([0.5, 1, 1])})
    count = len(points)
    cloud = host.device()
    tint = host.device().mirror
    assert np.allclose(host.mirror[host.normals[:, 0] < -0.5], 0.5)
    p = mi.Point3f(points.T.astype(np.float32))
    n = dr.zeros(mi.Vector3f, count) + mi.Vector3f(0, 0, 1)
    rotation = index_rotation(dr.arange(mi.UInt32, count))
    first = gather(cloud, p, n, GatherSettings(), radiance=radiance, sh_power=power,
                   record=True, rotation=rotation, mirror_tint=tint)
    # New light: the wall's, and the floor's own surfels (which the mirror shows) too.
    rng = np.random.default_rng(1)
    new = mi.Color3f(np.asarray(radiance.numpy()) + rng.random((3, len(host.radii)),
                                                                 dtype=np.float32))
    new_power = host.node_harmonics().power(new)
    spread = node_light_spread(radiance, cloud.radii, cloud.start, cloud.count)
    fresh = gather(cloud, p, n, GatherSettings(), radiance=new, sh_power=new_power,
                   rotation=rotation, mirror_tint=tint, light_spread=spread).radiance.numpy()
    again = regather(cloud, n, GatherSettings(), first.elements, new, new_power,
                     rotation=rotation, tints=first.tints, arrivals=first.arrivals).numpy()
    assert np.allclose(again, fresh, rtol=1e-5, atol=1e-6)
    # Without the recorded tints the mirror's image is counted at full strength.
    untinted = regather(cloud, n, GatherSettings(), first.elements, new, new_power,
                        rotation=rotation).numpy()
    assert not np.allclose(untinted, fresh, rtol=1e-2)


def test09_clusters_keep_the_floor_light_of_a_room(variants_ad_rgb):
    # bleeding_room (walls lit mostly by the red floor's bounce): the surfels' converged
    # light with the default clusters against every surfel splatted as a disc
    # (max_solid_angle 0), area-weighted means per channel. 1 % is what the accuracy
    # target allows the image mean, of which this light is the indirect part. Measured
    # with round caps (5ddc260): -0.43 / -0.16 / +0.01 %. Round caps without rims: +1.29 / +0.13 / -0.59 % (with the
    # covered surfels left out, which had hidden the excess in red; blue -1.2 % before).
    from mi_pcb.bounces import solve_bounces
    scene = mi.load_file(os.path.join(SCENES, 'bleeding_room.xml'), res=16, max_depth=-1)
    host = mi_pcb.bake(scene, surfels=10000)
    area = np.pi * host.radii ** 2
    light = {}
    for max_solid_angle in (GatherSettings().max_solid_angle, 0.0):
        radiance = np.array(solve_bounces(
            host, GatherSettings(max_solid_angle=max_solid_angle), -1).radiance)
        light[max_solid_angle] = (area * radiance).sum(axis=1) / area.sum()
    clusters, discs = light.values()
    assert clusters == pytest.approx(discs, rel=0.01)


def strip_mesh(length, width):
    """A scene of a flat rectangle length x width in z = 0, a mesh of two triangles (open
    edges)."""
    x, y = 0.5 * length, 0.5 * width
    return mi.load_dict({'type': 'scene', 'strip': triangle_mesh(
        [[-x, -y, 0], [x, -y, 0], [x, y, 0], [-x, y, 0]], [[0, 1, 2], [0, 2, 3]])})


def gather_looking_down(scene, surfels, points):
    """The default gather at `points` (N, 3), facing -z, from `scene`'s cloud of
    `surfels`, each with its own turned raster; and Mitsuba's rays from each point,
    cosine-weighted over the lower hemisphere on a 256 x 256 stratified grid (a function
    of the point: its mi.Ray3f)."""
    host = mi_pcb.bake(scene, surfels=surfels, light_samples=1)
    count = len(points)
    p = mi.Point3f(points.T.astype(np.float32))
    n = dr.zeros(mi.Vector3f, count) + mi.Vector3f(0, 0, -1)
    g = gather(host.device(), p, n, GatherSettings(),
               rotation=index_rotation(dr.arange(mi.UInt32, count)))
    side = 256
    u = ((np.arange(side * side) // side + 0.5) / side, (np.arange(side * side) % side + 0.5) / side)
    local = mi.warp.square_to_cosine_hemisphere(mi.Point2f(*(c.astype(np.float32) for c in u)))
    down = mi.Vector3f(local.x, local.y, -local.z)

    def rays(q):
        return mi.Ray3f(mi.Point3f(*(float(c) for c in q)), down)
    return g, rays


@pytest.mark.parametrize('surfels', [20, 160])
def test10_discs_stop_at_the_edges_of_a_strip(variants_ad_rgb, surfels):
    # A strip 1 m x 7 cm (a slat of thin_blind's) under one row of discs 3.3 cm in radius
    # (20 surfels) or three rows of 1.2 cm (160), seen from 5 cm above along its middle:
    # the gather's covered fraction of the hemisphere (cosine-weighted) against
    # Mitsuba's rays at the strip itself. Discs whose rims reached past the long edges
    # covered +21 % and +11 % (the rows lie half a cell inside the edges, the rims 0.85
    # cells out); stopped at the edges, what is left is the raster's quantization of
    # the strip's outline, about half a pixel of 12 along each side, averaged over 64
    # turned rasters: -0.4 % measured. 5 % bounds it.
    scene = strip_mesh(1.0, 0.07)
    count = 64
    points = np.stack([np.linspace(-0.3, 0.3, count), np.zeros(count), np.full(count, 0.05)],
                      axis=1)
    g, rays = gather_looking_down(scene, surfels, points)
    exact = np.mean([scene.ray_test(rays(q)).numpy().mean() for q in points])
    assert g.occlusion.numpy().mean() == pytest.approx(exact, rel=0.05)


def test11_nearness_is_the_mean_inverse_distance(variants_ad_rgb):
    # 1 m above a square 20 m across, the cosine-weighted mean of 1 / distance (the
    # inverse of Ward's harmonic mean distance, which bounds how far the sparse gather
    # lends light) is 2 / (3 h) for an infinite plane, less the square's missing rim:
    # Mitsuba's rays at the square give it. The raster's pixels take the distance of the
    # disc or cluster they see: a cluster's centre stands for its extent, an error of
    # second order in its angular size, up to (size / distance)^2 = max_solid_angle
    # (0.03): 3 % bounds it (measured +1.6 % with round caps, 5ddc260).
    scene = strip_mesh(20.0, 20.0)
    count = 64
    rng = np.random.default_rng(1)
    points = np.concatenate([rng.uniform(-1, 1, (count, 2)), np.ones((count, 1))], axis=1)
    g, rays = gather_looking_down(scene, 20000, points)
    exact = []
    for q in points:
        si = scene.ray_intersect(rays(q))
        exact.append(np.where(si.is_valid().numpy(), 1.0 / si.t.numpy(), 0.0).mean())
    assert np.mean(exact) == pytest.approx(2.0 / 3.0, rel=0.01)   # the plane's 2 / (3 h)
    assert g.nearness.numpy().mean() == pytest.approx(np.mean(exact), rel=0.03)


def numpy_spread(host, start, count):
    """Per node, numpy's area-weighted covariance of its discs' points (the centres'
    spread plus r^2 / 4 (I - n n^T) per disc), as DeviceCloud.spread defines it."""
    p = host.positions.astype(np.float64)
    w, normals = host.radii.astype(np.float64) ** 2, host.normals.astype(np.float64)
    spreads = []
    for s, c in zip(start, count):
        x = p[s:s + c] - np.average(p[s:s + c], axis=0, weights=w[s:s + c])
        n, ws = normals[s:s + c], w[s:s + c]
        spreads.append((np.einsum('i,ij,ik->jk', ws, x, x)
                        + np.einsum('i,jk->jk', ws * ws / 4, np.eye(3))
                        - np.einsum('i,ij,ik->jk', ws * ws / 4, n, n)) / ws.sum())
    return np.array(spreads)


def test12_node_moments_are_the_area_weighted_means(variants_ad_rgb, cornell_cloud):
    # The caps' centres (DeviceCloud.centroid) and spreads (DeviceCloud.spread: the
    # covariance of the discs' points, each disc adding r^2 / 4 (I - n n^T)), float64
    # prefix sums on the device, against numpy over each node's surfel range. float32
    # positions of a 2-m box: 1e-6 m bounds the centres' rounding, 1e-5 of the trace
    # the spreads' (float32 of a difference of float64 moments).
    from mi_pcb.point_cloud import SPREAD_TERMS
    host = cornell_cloud[0]
    cloud = host.device()
    start, count = cloud.start.numpy().astype(np.int64), cloud.count.numpy().astype(np.int64)
    p, area = host.positions.astype(np.float64), host.radii.astype(np.float64) ** 2
    expected = np.array([np.average(p[s:s + c], axis=0, weights=area[s:s + c])
                         for s, c in zip(start, count)])
    assert np.allclose(cloud.centroid.numpy().T, expected, atol=1e-6)
    spread = cloud.spread.numpy().reshape(-1, len(SPREAD_TERMS))
    expected = numpy_spread(host, start, count)
    for a, (j, k) in enumerate(SPREAD_TERMS):
        assert np.all(np.abs(spread[:, a] - expected[:, j, k])
                      <= 1e-5 * np.trace(expected, axis1=1, axis2=2))


@pytest.mark.parametrize('angle, size, floor', ((0, 1.0, 4.0), (45, 1.0, 4.0), (0, 0.05, 300.0)))
def test13_caps_of_a_turned_block_keep_its_light(variants_ad_rgb, angle, size, floor):
    # A block on a floor, turned about the vertical: its octree nodes' boxes are
    # axis-aligned, so at 45 degrees its top and side faces fill half of many of them.
    # Only the block sends light (1 from its top, or from its sides), seen from 1 024
    # points of a plane above, facing down: the default clusters against every surfel
    # splatted as a disc. Caps centred on their boxes spilled onto the empty halves, in
    # front of the dark floor behind, while the exact cast found the faces' own surfels
    # in the parts the caps left open: +24 % (top), -14 % (sides). Round caps about the
    # surfels' mean covered a disc's width of each thin strip a vertical face's node
    # shows from above: the sides at 0 degrees -6.6 %. Caps are now the ellipses of
    # their surfels' spread within their boxes: of a node its face fills, one holds
    # 0.9095 (test14), and a node an edge cuts in half (a right triangle) spills past it
    # a part of that order; only the nodes along the faces' edges are cut: 10 % bounds
    # each face's light. Measured: 0 degrees +0.6 % (top), -1.2 % (sides); 45 degrees
    # +2.8 %, -0.1 %. The bound does not separate the round caps at 0 degrees (-6.6 %):
    # test14 checks the ellipse itself. The same block at `size` 0.05 on a 300-m
    # `floor`: its nodes' spreads are lost in the float64 prefix sums over the floor,
    # and made round they sent -14.9 % (sides); summed again, -2.9 % (test15).
    T = mi.ScalarTransform4f
    scene = mi.load_dict({
        'type': 'scene', 'floor': {'type': 'rectangle', 'to_world': T().scale(floor / 2)},
        'block': {'type': 'cube', 'to_world': T().translate([0, 0, 0.3 * size])
                  @ T().rotate([0, 0, 1], angle) @ T().scale(0.3 * size)},
        'light': {'type': 'point', 'position': [0, 0, 3]}})
    host = mi_pcb.bake(scene, surfels=20000, light_samples=1)
    cloud = host.device()
    count = 1024
    rng = np.random.default_rng(1)
    points = size * np.concatenate([rng.uniform(-1.5, 1.5, (count, 2)),
                                    np.full((count, 1), 2.0)], 1)
    p = mi.Point3f(points.T.astype(np.float32))
    n = dr.zeros(mi.Vector3f, count) + mi.Vector3f(0, 0, -1)
    rotation = index_rotation(dr.arange(mi.UInt32, count))
    block = (host.positions[:, 2] > 1e-3 * size) & (np.abs(host.positions[:, 0]) < size)
    for face in (block & (host.normals[:, 2] > 0.99), block & (np.abs(host.normals[:, 2]) < 0.01)):
        radiance = mi.Color3f(np.repeat(face[None].astype(np.float32), 3, axis=0))
        power = host.node_harmonics().power(radiance)
        light = [gather(cloud, p, n, GatherSettings(max_solid_angle=max_solid_angle),
                        radiance=radiance, sh_power=power, rotation=rotation).radiance.numpy()[0].sum()
                 for max_solid_angle in (GatherSettings().max_solid_angle, 0.0)]
        assert light[0] == pytest.approx(light[1], rel=0.10)


@pytest.mark.parametrize('aspect', (1.0, 10.0))
def test14_cap_ellipse_holds_its_nodes_rectangle(variants_ad_rgb, aspect):
    # A node whose surfels fill a rectangle L x w (covariance L^2 / 12, w^2 / 12 in its
    # plane), seen face-on from 10 L away, turned 30 degrees in its plane: the cap is the
    # ellipse of that covariance with the rectangle's area. Such an ellipse (semi-axes
    # L / sqrt(pi), w / sqrt(pi)) holds pi - 4 (acos(h) - h sqrt(1 - h^2)), h =
    # sqrt(pi) / 2, of pi: 0.9095 of the rectangle, exactly (its four overhanging
    # segments do not meet: the semi-axes are below the half-diagonals), whatever the
    # aspect. A round cap of that area holds 2 sqrt(1 / (pi a)) of a thin one (a = 10:
    # 0.36): the vertical faces seen from above, -6.6 %. Measured by 200 000 directions
    # uniform over the rectangle (standard error 6.4e-4): within 0.005 either way.
    from types import SimpleNamespace
    from mi_pcb.gather import _cap_ellipse, _in_ellipse
    L = 1.0
    w = L / aspect
    turn = np.radians(30.0)
    u = np.array([np.cos(turn), np.sin(turn), 0.0])
    v = np.array([-np.sin(turn), np.cos(turn), 0.0])
    C = L * L / 12 * np.outer(u, u) + w * w / 12 * np.outer(v, v)
    cloud = SimpleNamespace(spread=mi.Float(np.array([C[0, 0], C[1, 1], C[2, 2], C[0, 1],
                                                      C[0, 2], C[1, 2]], np.float32)))
    dist = 10.0 * L
    e_dir = mi.Vector3f(0, 0, 1)
    inverse, cap_sin = _cap_ellipse(cloud, mi.UInt32(0), mi.Bool(True), e_dir,
                                    mi.Float(dist), mi.Float(L * w))
    rng = np.random.default_rng(5)
    a, b = rng.uniform(-0.5, 0.5, (2, 200000))
    points = a[:, None] * L * u + b[:, None] * w * v + [0.0, 0.0, dist]
    d = points / np.linalg.norm(points, axis=1)[:, None]
    d_k = mi.Vector3f(d.T.astype(np.float32))
    inside = _in_ellipse(d_k, d_k.z, dr.zeros(mi.Vector3f, len(d)) + e_dir, mi.Float(dist),
                         dr.zeros(mi.Vector3f, len(d)) + inverse).numpy()
    h = np.sqrt(np.pi) / 2
    held = (np.pi - 4 * (np.arccos(h) - h * np.sqrt(1 - h * h))) / np.pi
    assert inside.mean() == pytest.approx(held, abs=0.005)
    # Its pixel box reaches the longest semi-axis, L / sqrt(pi) (to MIN_SPREAD's
    # widening of a thin ellipse: 1e-5 of the trace on each axis).
    assert cap_sin.numpy()[0] == pytest.approx(L / np.sqrt(np.pi) / dist, rel=2e-3)


@pytest.mark.parametrize('size', (2.0, 300.0))
def test15_spreads_that_prefix_sums_lose_are_summed_again(variants_ad_rgb, monkeypatch, size):
    # A 2.5-cm sphere beside a ground plane of `size` metres. The spreads are
    # differences of float64 prefix sums over the whole cloud: beside a 300-m plane a
    # sphere leaf's variance came out negative. Where SPREAD_PRECISION says the sums do
    # not resolve a spread, it is summed again over the node's own surfels. Every spread
    # is finite and numpy's to 1e-3 of its trace; some nodes took the second sum beside
    # either plane (the bound is set for 5e-4 of a trace).
    from mi_pcb import point_cloud
    from mi_pcb.point_cloud import SPREAD_TERMS
    summed_again = []
    second_sum = point_cloud._direct_spread

    def counted(nodes, *args):
        summed_again.append(dr.width(nodes))
        return second_sum(nodes, *args)
    monkeypatch.setattr(point_cloud, '_direct_spread', counted)
    T = mi.ScalarTransform4f
    centre = np.array([0.3, 0.2, 0.5])
    scene = mi.load_dict({'type': 'scene',
                          'floor': {'type': 'rectangle', 'to_world': T().scale(size / 2)},
                          'ball': {'type': 'sphere', 'radius': 0.025, 'center': centre.tolist()}})
    host = mi_pcb.bake(scene, surfels=30000, light_samples=1)
    cloud = host.device()
    start, count = cloud.start.numpy().astype(np.int64), cloud.count.numpy().astype(np.int64)
    got = cloud.spread.numpy().reshape(-1, len(SPREAD_TERMS))
    assert np.isfinite(got).all()
    expected = numpy_spread(host, start, count)
    expected = np.stack([expected[:, a, b] for a, b in SPREAD_TERMS], axis=1)
    trace = expected[:, :3].sum(axis=1)
    assert np.all(np.abs(got - expected) <= 1e-3 * trace[:, None])
    assert sum(summed_again) > 0


def low_walls(height, surfels):
    """Four inward-facing walls (rectangles: meshes, whose discs stop at their edges) of a
    square of half-side 1 about the origin, from z = 0 to `height`, baked; with the
    irradiance they give the origin (normal +z) at radiance 1 (Lambert's formula)."""
    T = mi.ScalarTransform4f
    walls = {f'wall{k}': {'type': 'rectangle', 'to_world': T().rotate([0, 0, 1], 90 * k)
                          @ T().translate([0, 1, height / 2]) @ T().rotate([1, 0, 0], 90)
                          @ T().scale([1, height / 2, 1])} for k in range(4)}
    scene = mi.load_dict(dict(type='scene', light={'type': 'point', 'position': [0, 0, 3]},
                              **walls))
    corners = np.array([[-1, 1, 0], [1, 1, 0], [1, 1, height], [-1, 1, height]], np.float64)
    exact = 0.0
    for k in range(4):
        c, s = round(np.cos(np.pi / 2 * k)), round(np.sin(np.pi / 2 * k))
        turn = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]], np.float64)
        exact += rectangle_irradiance(corners @ turn.T, np.zeros(3))
    return mi_pcb.bake(scene, surfels=surfels, light_samples=1), exact


@pytest.mark.parametrize('height', [0.15, 0.3])
def test16_light_near_the_horizon_is_gathered(variants_ad_rgb, height):
    # Walls of radiance 1 that the origin sees only within 8.5 (or 16.7) degrees of its
    # tangent plane, gathered by N = 2048 lanes at the origin with their own raster
    # rotations: the mean over lanes estimates the raster's expectation, which is
    # Lambert's irradiance once each pixel is sampled at a jittered point (at the pixels'
    # centroids the same lanes gave -94 % at 0.15 and -71 % at 0.3: a centroid never
    # looks below 10 degrees at raster_res 12).
    # Allowance: 4 standard errors of the mean, plus 1 % for the discs (flat, stopped at
    # the walls' edges; measured -0.1 to -1.1 % with and without clusters).
    host, exact = low_walls(height, 20000)
    count = 2048
    p = dr.zeros(mi.Point3f, count)
    n = dr.zeros(mi.Vector3f, count) + mi.Vector3f(0, 0, 1)
    ones = dr.full(mi.Color3f, 1.0, len(host))
    power = host.node_harmonics().power(ones)
    rotation = index_rotation(dr.arange(mi.UInt32, count))
    for settings in (GatherSettings(), GatherSettings(max_solid_angle=0.0)):
        g = gather(host.device(), p, n, settings, radiance=ones, sh_power=power,
                   rotation=rotation).radiance.numpy()[0]
        error = 4 * g.std() / np.sqrt(count) + 0.01 * exact
        assert g.mean() == pytest.approx(exact, abs=error), (settings, g.mean(), exact)


def test17_overlapping_discs_of_a_plane_go_to_the_nearest_centre(variants_ad_rgb):
    # The raster's twin of test_raycast test04: lanes above a baked floor looking down at
    # it, discs only (max_solid_angle 0), recorded. A pixel whose ray meets the floor sees
    # the surfel centred nearest its hit point, not the first of the overlapping discs
    # splatted (with CENTRE_BIAS 0: 89 % of them did; now 99.9 %, near-ties aside).
    from test_raycast import floor_hits, nearest_centres
    from mi_pcb.gather import NO_ELEMENT, device_raster, pixel_sample, raster_frame, raster_jitter
    host, o, _, _ = floor_hits(64, seed=3)
    count = 64
    n = dr.zeros(mi.Vector3f, count) + mi.Vector3f(0, 0, -1)
    rotation = index_rotation(dr.arange(mi.UInt32, count))
    settings = GatherSettings(max_solid_angle=0.0)
    elements = gather(host.device(), o, n, settings, record=True, rotation=rotation).elements
    # Each slot's pixel direction, as the gather samples it (lane * pixels + q).
    raster = device_raster(settings.raster_res)
    slot = dr.arange(mi.UInt32, count * raster.count)
    lane, q = slot // raster.count, slot % raster.count
    frame = raster_frame(dr.gather(mi.Vector3f, n, lane), dr.gather(mi.Float, rotation, lane))
    local, w = pixel_sample(raster, dr.gather(mi.UInt32, raster.pixels, q),
                            raster_jitter(dr.gather(mi.Float, rotation, lane)))
    d = np.asarray(frame.to_world(local).numpy()).T
    origin = np.asarray(o.numpy()).T[np.asarray(lane.numpy())]
    down = d[:, 2] < -1e-3
    t = np.divide(-origin[:, 2], d[:, 2], out=np.full(len(d), np.inf), where=down)
    target = origin + np.where(down, t, 0.0)[:, None] * d
    seen = np.asarray(elements.numpy())
    # Pixels with weight whose ray meets the floor well inside its edges.
    inner = (np.asarray(w.numpy()) > 0) & down & np.all(np.abs(target[:, :2]) < 0.9, axis=1)
    assert inner.sum() > 2000 and np.all(seen[inner] != NO_ELEMENT)
    assert np.mean(seen[inner] == nearest_centres(host, target[inner])) > 0.99


def partitioned_room(surfels):
    """A room 4 x 2 x 4 (x, y, z) split at x = -0.3 by a partition from the floor to 0.25
    below the ceiling, baked to `surfels`; its surfels' light 1 on the left (x < -0.3,
    with the partition's face towards it) and 0 on the right: (host cloud, radiance
    (N,) numpy, octree order)."""
    T = mi.ScalarTransform4f

    def rect(*tf):
        m = T()
        for t in tf:
            m = m @ t
        return {'type': 'rectangle', 'to_world': m}
    quarter, x_axis, y_axis = 90, [1, 0, 0], [0, 1, 0]
    scene = mi.load_dict({
        'type': 'scene',
        'floor': rect(T().translate([0, -1, 0]), T().rotate(x_axis, -quarter), T().scale([2, 2, 1])),
        'ceiling': rect(T().translate([0, 1, 0]), T().rotate(x_axis, quarter), T().scale([2, 2, 1])),
        'back': rect(T().translate([0, 0, -2]), T().scale([2, 1, 1])),
        'front': rect(T().translate([0, 0, 2]), T().rotate(y_axis, 2 * quarter), T().scale([2, 1, 1])),
        'left': rect(T().translate([-2, 0, 0]), T().rotate(y_axis, quarter), T().scale([2, 1, 1])),
        'right': rect(T().translate([2, 0, 0]), T().rotate(y_axis, -quarter), T().scale([2, 1, 1])),
        'partition': rect(T().translate([-0.3, -0.125, 0]), T().rotate(y_axis, quarter),
                          T().scale([2, 0.875, 1])),
        'light': {'type': 'point', 'position': [-1.3, 0.9, 0]}})
    host = mi_pcb.bake(scene, surfels=surfels, light_samples=1)
    x, normal = host.positions, host.normals
    on_partition = np.abs(x[:, 0] + 0.3) < 1e-4
    lit = (x[:, 0] < -0.3) & ~on_partition | on_partition & (normal[:, 0] < 0)
    return host, lit.astype(np.float32)


def test18_clusters_straddling_a_partition_keep_its_dark_side_dark(variants_ad_rgb):
    # The hidden-light room (docs/RESULTS.md, "A light behind a partition"): a room whose
    # left part alone is lit, seen from 64 points of the right part's floor, which see
    # the light only over the partition. Octree nodes of the ceiling, walls and floor
    # that straddle the partition's line, half lit and half dark, showed their mean on
    # the dark side: the default cut of max_solid_angle alone read +53 % against
    # reference_gather (same light, every pixel cast against every disc), +41 % with
    # caps disputed by rims in front of their boxes. The cut now opens a node until
    # solid x spread / 2 < max_spread_solid_angle (gather.py, at `accept`), which bounds
    # each accepted cluster's misplaced light by max_spread_solid_angle x its mean
    # radiance (cosine weights <= 1). Tolerance: that bound summed over the varying
    # clusters the pixels saw (from the record; none here: they are all opened), plus
    # 5 % of the light, test01's bound for the mean light of clusters at any cut.
    # Measured: +1.4 %.
    from mi_pcb.node_harmonics import node_light_spread
    host, light = partitioned_room(5000)
    cloud = host.device()
    radiance = mi.Color3f(np.repeat(light[None], 3, axis=0))
    power = host.node_harmonics().power(radiance)
    count = 64
    rng = np.random.default_rng(1)
    points = np.stack([rng.uniform(0.0, 1.9, count), np.full(count, -0.999),
                       rng.uniform(-1.9, 1.9, count)], 1)
    p = mi.Point3f(points.T.astype(np.float32))
    n = dr.zeros(mi.Vector3f, count) + mi.Vector3f(0, 1, 0)
    rotation = index_rotation(dr.arange(mi.UInt32, count))
    settings = GatherSettings()
    ref = reference_gather(cloud, p, n, settings, radiance=radiance,
                           rotation=rotation).radiance.numpy()[0]
    g = gather(cloud, p, n, settings, radiance=radiance, sh_power=power, rotation=rotation,
               record=True)
    # The bound: max_spread_solid_angle x the mean light of each varying node seen.
    spread = node_light_spread(radiance, cloud.radii, cloud.start, cloud.count).numpy()
    start, size = host.octree.start, host.octree.count
    area = np.pi * host.radii ** 2
    sums = [np.concatenate([[0.0], np.cumsum(a, dtype=np.float64)]) for a in (area * light, area)]
    mean = (sums[0][start + size] - sums[0][start]) / (sums[1][start + size] - sums[1][start])
    elements = g.elements.numpy().reshape(count, -1)
    nodes = elements[is_cap(elements)] & (NODE_FLAG - 1)
    seen = [np.unique(row[is_cap(row)] & (NODE_FLAG - 1))
            for row in elements]
    bound = settings.max_spread_solid_angle * np.mean(
        [mean[s[spread[s] > 0]].sum() for s in seen])
    assert len(nodes) > 0    # clusters are seen: the cut is on
    error = abs(g.radiance.numpy()[0].mean() - ref.mean())
    assert error <= bound + 0.05 * ref.mean()


@pytest.mark.parametrize('height', [0.1, 0.3])
def test19_a_thin_slab_seen_from_near_shows_no_back_face(variants_ad_rgb, height):
    # A slab 1 cm thick (a thin wall, as thin_blind's walls and slats), every disc
    # sending 1 (0 from behind), gathered at the default cut by 64 points `height` above
    # its front face. Between the front face's true-size cores its back face's cores lie
    # 1 cm behind, which the front's rims cover at a depth ratio of 0.91 (or 0.97): a rim
    # less than the margin nearer (1 - sqrt(max_solid_angle), 0.83) left the back core
    # the pixel, black, where the exact cast sees the front disc. Measured -5.6 % (0.1)
    # and -2.0 % (0.3) of reference_gather, 1 and 7 of the 64 lanes exact; now every core
    # seen from behind is disputed by any rim in front: +0.01 / +0.02 %, 63 lanes exact
    # (the other differs by 0.028, under one pixel's weight, 0.0625).
    # Allowance: test16's 1 % for the discs, and most lanes exact as without clusters
    # (test02).
    T = mi.ScalarTransform4f
    scene = mi.load_dict({'type': 'scene',
                          'slab': {'type': 'cube', 'to_world': T().scale([1, 1, 0.005])},
                          'light': {'type': 'point', 'position': [0, 0, 2]}})
    host = mi_pcb.bake(scene, surfels=5000, light_samples=1)
    cloud = host.device()
    ones = dr.full(mi.Color3f, 1.0, len(host))
    power = host.node_harmonics().power(ones)
    count = 64
    rng = np.random.default_rng(1)
    points = np.stack([rng.uniform(-0.5, 0.5, count), rng.uniform(-0.5, 0.5, count),
                       np.full(count, 0.005 + height)], 1)
    p = mi.Point3f(points.T.astype(np.float32))
    n = dr.zeros(mi.Vector3f, count) + mi.Vector3f(0, 0, -1)
    rotation = index_rotation(dr.arange(mi.UInt32, count))
    settings = GatherSettings()
    ref = reference_gather(cloud, p, n, settings, radiance=ones,
                           rotation=rotation).radiance.numpy()[0]
    g = gather(cloud, p, n, settings, radiance=ones, sh_power=power,
               rotation=rotation).radiance.numpy()[0]
    assert g.mean() == pytest.approx(ref.mean(), rel=0.01)
    assert np.mean(np.abs(g - ref) <= 1e-5) >= 0.9


def test20_uniform_light_is_cut_by_solid_angle_alone(variants_ad_rgb):
    # Nodes of uniform light have no spread (node_light_spread: 0), and the spread test
    # leaves them to max_solid_angle alone, whatever max_spread_solid_angle: at its
    # range's low end, 0, too. So the partitioned room under uniform light gathers the
    # same with the spread threshold at 0 as at its default, in the same loop steps, with
    # clusters seen. (The test `solid x spread < 0` opened every node at 0: 26 211 loop
    # steps instead of 6 587 and no cluster, where the parameter's doc says uniform nodes
    # are cut by max_solid_angle alone.)
    host, light = partitioned_room(5000)
    cloud = host.device()
    ones = mi.Color3f(np.ones((3, len(light)), np.float32))
    power = host.node_harmonics().power(ones)
    count = 64
    rng = np.random.default_rng(2)
    points = np.stack([rng.uniform(-1.9, 1.9, count), np.full(count, -0.999),
                       rng.uniform(-1.9, 1.9, count)], 1)
    p = mi.Point3f(points.T.astype(np.float32))
    n = dr.zeros(mi.Vector3f, count) + mi.Vector3f(0, 1, 0)
    rotation = index_rotation(dr.arange(mi.UInt32, count))
    results = [gather(cloud, p, n, GatherSettings(max_spread_solid_angle=threshold),
                      radiance=ones, sh_power=power, rotation=rotation, record=True)
               for threshold in (GatherSettings().max_spread_solid_angle, 0.0)]
    elements = results[0].elements.numpy()
    assert np.any(is_cap(elements))   # clusters seen
    assert np.array_equal(results[1].cost.numpy(), results[0].cost.numpy())
    assert np.array_equal(results[1].radiance.numpy(), results[0].radiance.numpy())


def test21_a_walk_split_per_normal_class_is_the_same_walk(variants_ad_rgb, cornell_cloud):
    # gather's `split` walks each subtree of the root (the normal classes) in a lane of
    # its own and merges their rasters in subtree order: every pixel must see what one
    # walk sees, the same element (a tie goes to the first subtree, as in one walk) and
    # so the same light to the bit, at camera hits and at the surfels (recorded). Each
    # lane tests every node but the root once: one loop step fewer than one walk (on a
    # GPU the two launches' exact casts may visit a node more or fewer where a ray grazes
    # a box, the kernels' float rounding differing: there the totals agree to 0.1 %).
    # Points outside the cloud, where one walk accepts the root as one cap (clusters up
    # to 0.5 sr, whatever their light's spread) or culls it, walk every node in one lane:
    # the same light and steps. One point with many normals broadcasts as in one walk.
    host, p, n = cornell_cloud
    cloud = host.device()
    assert len(cloud.subtrees) == 6
    assert cloud.subtrees[0][0] == 1 and cloud.subtrees[-1][1] == cloud.node_count
    assert all(a[1] == b[0] for a, b in zip(cloud.subtrees, cloud.subtrees[1:]))
    surfels = dr.arange(mi.UInt32, 0, cloud.surfel_count, 7)
    far = mi.Point3f(0, 0, 8)
    cases = (
        (p, n, None, GatherSettings(), 1),
        (dr.gather(mi.Point3f, cloud.positions, surfels),
         dr.gather(mi.Vector3f, cloud.normals, surfels), index_rotation(surfels),
         GatherSettings(), 1),
        (far, mi.Vector3f([0, 0], [0, 0], [-1, 1]), None,
         GatherSettings(max_solid_angle=0.5, max_spread_solid_angle=12.0), 0),
        (mi.Point3f(0, 0.5, 0), dr.normalize(mi.Vector3f([0, 1, 0.3, -1], [1, 0, -1, 0.2],
                                                         [0, 0.1, 0.4, 0])),
         None, GatherSettings(), 1))
    seen = []
    for points, normals, rotation, settings, fewer in cases:
        one, split = (gather(cloud, points, normals, settings, rotation=rotation,
                             record=True, split=s) for s in (False, True))
        seen.append(one.elements.numpy())
        for name in ('radiance', 'occlusion', 'nearness', 'elements'):
            assert np.array_equal(getattr(one, name).numpy(), getattr(split, name).numpy()), name
        steps, split_steps = (np.asarray(r.cost.numpy(), np.int64) for r in (one, split))
        if mi.variant().startswith('llvm'):
            assert np.all(steps - split_steps == fewer)
        assert abs(steps.sum() - split_steps.sum() - fewer * len(steps)) <= 1e-3 * steps.sum()
    # The far points' gathers saw the root's cap (facing it) and nothing (facing away).
    facing, away = seen[2].reshape(2, -1)
    assert np.any(facing == NODE_FLAG) and np.all(away == 0xFFFFFFFF)
