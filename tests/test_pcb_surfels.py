"""The pcb_surfels integrator: against path (direct light), parameters, cloud files."""

import os

import mitsuba as mi
import numpy as np
import pytest

import mi_pcb
from mi_pcb.images import read_exr
from mi_pcb.metrics import relmse

from mi_pcb.scenes import cornell_box

from paths import REFERENCES


def test01_cornell_box_matches_direct_light_reference(variants_ad_rgb):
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


def test02_parameters_are_validated(variants_ad_rgb):
    for props, name in (({'surfel_mode': 'grid'}, 'surfel_mode'), ({'surfels': -3}, 'surfels'),
                        ({'radius_scale': 0.5}, 'radius_scale'),
                        ({'frustum_scale': 0.9}, 'frustum_scale')):
        with pytest.raises(RuntimeError, match=f"'{name}'"):
            mi.load_dict(dict({'type': 'pcb_surfels'}, **props))
    with pytest.raises(RuntimeError, match='unreferenced'):
        mi.load_dict({'type': 'pcb_surfels', 'surfel_count': 10})
    text = str(mi.load_dict({'type': 'pcb_surfels', 'surfels': 1234}))
    assert 'surfels = 1234' in text and 'radius_scale = 1.5' in text


def test03_saved_cloud_renders_the_same(variants_ad_rgb, tmp_path):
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


def test04_ply_export(variants_ad_rgb, tmp_path):
    cloud = mi_pcb.bake(cornell_box(16), surfels=3000, light_samples=2)
    vertices = {}
    for exposure in (1.0, 1 / 32):
        path = tmp_path / f'cloud_{exposure}.ply'
        cloud.write_ply(str(path), exposure=exposure)
        header, body = path.read_bytes().split(b'end_header\n', 1)
        # Every surfel of the cloud (3000 placed, less those under the two boxes, which
        # lie inside them: mi_pcb.solids).
        assert f'element vertex {len(cloud)}'.encode() in header and len(cloud) > 2800
        assert b'property uchar red' in header
        vertices[exposure] = np.frombuffer(body, dtype=[('p', '<f4', 3), ('n', '<f4', 3),
                                                        ('rgb', 'u1', 3), ('r', '<f4')])
    vertex = vertices[1.0]
    assert len(vertex) == len(cloud)
    assert np.array_equal(vertex['p'], cloud.positions)
    assert np.array_equal(vertex['n'], cloud.normals)
    assert np.array_equal(vertex['r'], cloud.radii)
    # Colours: Mitsuba's own 8-bit sRGB encoding of emission + radiance clipped to [0, 1],
    # within one step (its conversion rounds some values down where the PLY rounds up).
    linear = np.clip(cloud.emission + cloud.radiance, 0.0, 1.0).astype(np.float32)
    srgb = mi.Bitmap(linear[None], mi.Bitmap.PixelFormat.RGB).convert(
        mi.Bitmap.PixelFormat.RGB, mi.Struct.Type.UInt8, True)
    assert np.abs(vertex['rgb'].astype(int) - np.array(srgb).reshape(-1, 3)).max() <= 1
    # The light's surfels carry its radiance (18.387, 13.9873, 6.75357) and receive no
    # light: clipped to white at exposure 1; at 1/32 (0.5746, 0.4371, 0.2110), the sRGB
    # curve 1.055 x^(1/2.4) - 0.055 gives 199.54, 176.54, 126.67 of 255.
    light = cloud.emission[:, 0] > 0
    assert light.sum() > 0 and np.all(cloud.radiance[light] == 0)
    assert np.all(vertex['rgb'][light] == 255)
    assert np.all(vertices[1 / 32]['rgb'][light] == [200, 177, 127])


def test05_scene_without_shapes_shows_its_environment(variants_ad_rgb):
    # No shapes, no cloud: every pixel sees the constant environment of radiance 1.
    scene = mi.load_dict({'type': 'scene', 'sky': {'type': 'constant', 'radiance': 1.0},
                          'sensor': {'type': 'perspective',
                                     'film': {'type': 'hdrfilm', 'width': 8, 'height': 8}}})
    image = np.array(mi.render(scene, integrator=mi.load_dict({'type': 'pcb_surfels'}), spp=1))
    assert np.allclose(image, 1.0)
