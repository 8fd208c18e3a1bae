"""The octree gather against the brute-force reference gather, and its helpers."""

import drjit as dr
import mitsuba as mi
import numpy as np
import pytest

import mi_pcb
from mi_pcb.node_harmonics import NodeHarmonics
from mi_pcb.octree import build_octree
from mi_pcb.gather import GatherSettings, gather, reference_gather
from mi_pcb.scenes import cornell_box


@pytest.fixture(scope='module')
def cornell_cloud():
    mi.set_variant('llvm_ad_rgb')
    scene = cornell_box(16)
    cloud = mi_pcb.bake(scene, surfels=20000, light_samples=4)
    # Gather points: where random camera rays first hit the scene.
    rng = np.random.default_rng(0)
    u = mi.Point2f(*rng.random((2, 512)).astype(np.float32))
    ray, _ = scene.sensors()[0].sample_ray(0.0, 0.5, u, mi.Point2f(0.5))
    si = scene.ray_intersect(ray)
    hits = np.flatnonzero(si.is_valid().numpy()).astype(np.uint32)
    si = dr.gather(mi.SurfaceInteraction3f, si, mi.UInt32(hits))
    dr.eval(si.p, si.sh_frame.n)
    return cloud, si.p, si.sh_frame.n


def relative_l1(a, b):
    return float(np.abs(a - b).sum() / np.abs(b).sum())


def test01_octree_gather_converges_to_brute_force(variant_llvm_ad_rgb, cornell_cloud):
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
    # Stated tolerances (relative L1 over the hits of 512 camera rays), tightening towards 0;
    # at 0 only the tie swaps above remain (a fifth of the pixels, ~10 % apart: ~2 %).
    assert errors[0.1] < 0.12 and errors[0.03] < 0.09 and errors[0.0] < 0.03
    assert errors[0.0] < errors[0.03] < errors[0.1]


def test02_without_clusters_gather_equals_reference_for_uniform_light(variant_llvm_ad_rgb,
                                                                     cornell_cloud):
    # Every disc sends 1 (0 from behind): without clusters the gather sees the nearest
    # disc the reference's exact ray cast sees, so both sum the same pixel weights. Only a
    # tie of a front and a back disc at one distance (a solid's edge) may differ: at most
    # one pixel (weight <= 4 / res^2 = 0.0625) in a few lanes.
    host, p, n = cornell_cloud
    cloud = host.device()
    ones = dr.full(mi.Color3f, 1.0, len(host))
    power = NodeHarmonics(host.octree, host.normals, host.radii).power(ones)
    settings = GatherSettings(max_solid_angle=0.0)
    g = gather(cloud, p, n, settings, radiance=ones, sh_power=power).radiance.numpy()[0]
    ref = reference_gather(cloud, p, n, settings, radiance=ones).radiance.numpy()[0]
    diff = np.abs(g - ref)
    assert np.mean(diff <= 1e-5) >= 0.99
    assert diff.max() <= 0.0625 + 1e-5
    assert g.mean() == pytest.approx(ref.mean(), rel=1e-4)


@pytest.mark.parametrize('radius_scale', [1.0, 1.5])
def test03_cosine_lobe_of_uniform_closed_scene_is_pi(variant_llvm_ad_rgb, radius_scale):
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
    power = NodeHarmonics(host.octree, host.normals, host.radii).power(ones)
    g = gather(cloud, p, n, GatherSettings(radius_scale=radius_scale), radiance=ones,
               sh_power=power)
    # Energy lost between discs: at most 2e-4 on average (what albedo 0.99 tolerates)
    # and 1 % anywhere.
    assert g.radiance.numpy().mean() == pytest.approx(np.pi, rel=2e-4)
    assert g.radiance.numpy().min() >= 0.99 * np.pi
    assert g.occlusion.numpy().mean() == pytest.approx(1.0, abs=2e-4)


def test04_node_harmonics_on_device_match_host_build(variant_llvm_ad_rgb, cornell_cloud):
    host, _, _ = cornell_cloud
    # The host build of the same (already Morton-ordered) surfels gives the same nodes.
    tree = build_octree(host.positions, host.normals, host.radii, host.radiance)
    assert np.array_equal(tree.order, np.arange(len(host)))
    assert np.array_equal(tree.start, host.octree.start)
    harmonics = NodeHarmonics(host.octree, host.normals, host.radii)
    area = harmonics.area().numpy().reshape(-1, 9)
    power = harmonics.power(host.device().radiance).numpy().reshape(-1, 3, 9)
    assert np.allclose(area, tree.sh_area, atol=1e-5 * np.abs(tree.sh_area).max())
    assert np.allclose(power, tree.sh_power, atol=1e-5 * np.abs(tree.sh_power).max())
    # The bake's harmonics are the device's.
    assert np.allclose(host.octree.sh_power, power, atol=1e-6 * np.abs(power).max())


def test05_settings_are_validated():
    for kwargs, name in (({'max_solid_angle': -1.0}, 'max_solid_angle'),
                         ({'raster_res': 1}, 'raster_res'),
                         ({'radius_scale': 0.5}, 'radius_scale')):
        with pytest.raises(ValueError, match=f"'{name}'"):
            GatherSettings(**kwargs)
