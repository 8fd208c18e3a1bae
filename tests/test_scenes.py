"""The scene suite: every scene renders with pcb and path, and has its references."""

import json
import os
import re

import mitsuba as mi
import numpy as np
import pytest

from mi_pcb.images import read_exr

from conftest import REFERENCES, SCENES

SUITE = ('cornell_box', 'bleeding_room', 'glossy', 'mirror_glass', 'env_constant', 'env_map',
         'many_lights', 'large_scene', 'thin_blind')


@pytest.mark.slow
@pytest.mark.parametrize('name', SUITE)
def test01_scene_renders_with_pcb_and_path(variant_llvm_ad_rgb, name):
    scene = mi.load_file(os.path.join(SCENES, f'{name}.xml'), res=16, surfels=2000)
    ref_mean = read_exr(os.path.join(REFERENCES, f'{name}_full_256.exr')).mean()
    pcb = np.array(mi.render(scene, spp=4))          # the scene's own pcb integrator
    path = np.array(mi.render(scene, integrator=mi.load_dict({'type': 'path'}), spp=16))
    for image in (pcb, path):
        assert image.shape == (16, 16, 3)
        assert np.all(np.isfinite(image)) and image.min() >= 0
    # Coarse checks at 16x16: the same light as the 32768 spp reference, roughly.
    assert path.mean() == pytest.approx(ref_mean, rel=0.25)
    assert pcb.mean() == pytest.approx(ref_mean, rel=0.35)


@pytest.mark.parametrize('name', SUITE)
def test02_scene_has_references(name):
    for max_depth, tag in ((3, 'depth3'), (-1, 'full')):
        path = os.path.join(REFERENCES, f'{name}_{tag}_256.exr')
        image = read_exr(path)
        assert image.shape == (256, 256, 3) and np.all(np.isfinite(image))
        with open(path + '.json') as f:
            meta = json.load(f)
        assert meta['spp'] >= 32768 and meta['max_depth'] == max_depth
        assert meta['integrator'] == 'path' and meta['parameters'] == {'res': 256}
        assert meta['variant'] and meta['device'] and meta['seconds'] > 0


def test03_references_fit_in_4_mb():
    total = sum(os.path.getsize(os.path.join(REFERENCES, f)) for f in os.listdir(REFERENCES))
    assert total <= 4 * 1024 * 1024


def _ply_faces(path):
    with open(path, 'rb') as f:
        header = f.read(400).split(b'end_header')[0].decode('ascii')
    return int(re.search(r'element face (\d+)', header).group(1))


def test04_large_scene_has_a_million_triangles():
    with open(os.path.join(SCENES, 'large_scene.xml')) as f:
        text = f.read()
    instances = text.count('type="instance"')
    triangles = _ply_faces(os.path.join(SCENES, 'meshes', 'terrain.ply')) + \
        instances * _ply_faces(os.path.join(SCENES, 'meshes', 'rock.ply'))
    assert instances == 50 and triangles >= 1_000_000


def test05_many_lights_has_64_emitters(variant_llvm_ad_rgb):
    scene = mi.load_file(os.path.join(SCENES, 'many_lights.xml'), res=8)
    assert len(scene.emitters()) >= 64
