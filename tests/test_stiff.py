"""Stiff cases: a closed scene of albedo 1 has no finite solution; pcb says so and stays
finite."""

import mitsuba as mi
import numpy as np
import pytest


def test01_albedo_one_is_reported_and_finite(variants_ad_rgb):
    scene = mi.load_dict({
        'type': 'scene',
        'sensor': {'type': 'perspective', 'fov': 90,
                   'film': {'type': 'hdrfilm', 'width': 8, 'height': 8}},
        'sphere': {'type': 'sphere', 'radius': 2.0, 'flip_normals': True,
                   'bsdf': {'type': 'diffuse', 'reflectance': 1.0},
                   'emitter': {'type': 'area', 'radiance': 1.0}}})
    pcb = mi.load_dict({'type': 'pcb', 'surfels': 2000, 'light_samples': 2})
    with pytest.warns(UserWarning, match=r'did not converge .*largest albedo 1\.0000'):
        image = np.array(mi.render(scene, integrator=pcb, spp=1))
    assert np.all(np.isfinite(image)) and image.min() > 0


def test02_instances_in_area_mode_are_skipped_with_one_warning(variants_ad_rgb):
    # Mitsuba gives instances no area sampling: area mode skips them (one warning) and
    # bakes the rest; a floor of area 4 takes every surfel.
    scene = mi.load_dict({
        'type': 'scene',
        'floor': {'type': 'rectangle', 'bsdf': {'type': 'diffuse'}},   # area 4, one-sided
        'group': {'type': 'shapegroup', 'ball': {'type': 'sphere', 'radius': 0.2}},
        'copy': {'type': 'instance', 'shapegroup': {'type': 'ref', 'id': 'group'},
                 'to_world': mi.ScalarTransform4f().translate([0, 0, 0.5])},
        'light': {'type': 'point', 'position': [0, 0, 2], 'intensity': 1.0}})
    import mi_pcb
    with pytest.warns(UserWarning, match='cannot sample instances: 1 get no surfels') as record:
        cloud = mi_pcb.bake(scene, surfels=500, light_samples=1)
    assert len(record) == 1
    assert cloud.areas.sum() == pytest.approx(4.0, rel=1e-5)


@pytest.mark.parametrize('scale', [1e-4, 100.0])
def test03_surfel_light_in_a_tiny_or_huge_furnace(variants_ad_rgb, scale):
    # Inside a closed shell of triangles emitting 1 (mi_pcb.stress.furnace, half-size 2 x
    # scale) every surfel's light over its albedo is 1. At scale 1e-4 Mitsuba's ray offset
    # (an absolute floor, 3 % of the shell's radius there) put the cosine rays' start
    # away from the point emitter sampling weighs them from: 0.880 instead of 1. Unbiased:
    # the mean within 4 standard errors (of the surfels' spread) of 1.
    import mi_pcb
    from mi_pcb import stress
    cloud = mi_pcb.bake(stress.furnace(0.9, shape='icosphere', scale=scale), surfels=5000,
                        light_samples=16)
    ratio = cloud.radiance[:, 0] / cloud.albedo[:, 0]
    assert abs(ratio.mean() - 1) < 4 * ratio.std() / np.sqrt(ratio.size) + 1e-4, ratio.mean()
