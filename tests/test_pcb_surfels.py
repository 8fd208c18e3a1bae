"""The pcb_surfels integrator: against path (direct light), parameters, cloud files."""

import os

import mitsuba as mi
import numpy as np
import pytest

import mi_pcb
from mi_pcb.images import read_exr
from mi_pcb.metrics import relmse

from mi_pcb.scenes import cornell_box

from conftest import REFERENCES


def test01_cornell_box_matches_direct_light_reference(variant_llvm_ad_rgb):
    # Reference: path, max_depth=2 (direct light only), 4096 spp, 128x128
    # (scripts/make_references.py). Tolerance: relMSE <= 0.02 (issue 2).
    ref = read_exr(os.path.join(REFERENCES, 'cornell_box_direct_128.exr'))
    scene = cornell_box(128)
    integrator = mi.load_dict({'type': 'pcb_surfels', 'surfels': 200_000})
    image = np.array(mi.render(scene, integrator=integrator, spp=16))
    assert np.all(np.isfinite(image))
    error = relmse(image, ref)
    assert error <= 0.02
    assert image.mean(axis=(0, 1)) == pytest.approx(ref.mean(axis=(0, 1)), rel=0.05)


def test02_parameters_are_validated(variant_llvm_ad_rgb):
    for props, name in (({'surfel_mode': 'grid'}, 'surfel_mode'), ({'surfels': -3}, 'surfels'),
                        ({'radius_scale': 0.5}, 'radius_scale'),
                        ({'frustum_scale': 0.9}, 'frustum_scale')):
        with pytest.raises(RuntimeError, match=f"'{name}'"):
            mi.load_dict(dict({'type': 'pcb_surfels'}, **props))
    with pytest.raises(RuntimeError, match='unreferenced'):
        mi.load_dict({'type': 'pcb_surfels', 'surfel_count': 10})
    text = str(mi.load_dict({'type': 'pcb_surfels', 'surfels': 1234}))
    assert 'surfels = 1234' in text and 'radius_scale = 1.5' in text


def test03_saved_cloud_renders_the_same(variant_llvm_ad_rgb, tmp_path):
    scene = cornell_box(32)
    cloud = mi_pcb.bake(scene, surfels=20_000)
    path = str(tmp_path / 'cloud.npz')
    cloud.save(path)
    loaded = mi_pcb.PointCloud.load(path)
    for name in ('positions', 'normals', 'radii', 'albedo', 'emission', 'radiance'):
        assert np.array_equal(getattr(loaded, name), getattr(cloud, name))
    assert np.array_equal(loaded.octree.skip, cloud.octree.skip)
    assert np.array_equal(loaded.octree.sh_power, cloud.octree.sh_power)
    assert loaded.settings == cloud.settings
    baked = mi.render(scene, integrator=mi.load_dict({'type': 'pcb_surfels',
                                                      'surfels': 20_000}), spp=4)
    from_file = mi.render(scene, integrator=mi.load_dict({'type': 'pcb_surfels',
                                                          'point_cloud': path}), spp=4)
    # Same arrays; the two kernels may round differently (fused multiply-adds).
    assert np.allclose(np.array(baked), np.array(from_file), rtol=1e-5, atol=1e-6)


def test04_ply_export(variant_llvm_ad_rgb, tmp_path):
    cloud = mi_pcb.bake(cornell_box(16), surfels=3000, light_samples=2)
    path = tmp_path / 'cloud.ply'
    cloud.write_ply(str(path))
    data = path.read_bytes()
    header, body = data.split(b'end_header\n', 1)
    assert b'element vertex 3000' in header and b'property uchar red' in header
    vertex = np.frombuffer(body, dtype=[('p', '<f4', 3), ('n', '<f4', 3), ('rgb', 'u1', 3),
                                        ('r', '<f4')])
    assert len(vertex) == 3000
    assert np.array_equal(vertex['p'], cloud.positions)
    assert np.array_equal(vertex['r'], cloud.radii)
    # The light's surfels are the brightest.
    assert vertex['rgb'][cloud.emission[:, 0] > 0].min() >= 250


def test05_scene_without_shapes_shows_its_environment(variant_llvm_ad_rgb):
    # No shapes, no cloud: every pixel sees the constant environment of radiance 1.
    scene = mi.load_dict({'type': 'scene', 'sky': {'type': 'constant', 'radiance': 1.0},
                          'sensor': {'type': 'perspective',
                                     'film': {'type': 'hdrfilm', 'width': 8, 'height': 8}}})
    image = np.array(mi.render(scene, integrator=mi.load_dict({'type': 'pcb_surfels'}), spp=1))
    assert np.allclose(image, 1.0)
