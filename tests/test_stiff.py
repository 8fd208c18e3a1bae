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
