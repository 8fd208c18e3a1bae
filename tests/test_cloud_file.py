"""Point cloud files that say what is wrong: every malformed file gets an error naming the
file and the fault; a cloud baked for another scene is refused unless forced; relative
paths resolve against the scene file's folder."""

import os
import shutil

import mitsuba as mi
import numpy as np
import pytest

from mi_pcb.errors import error_line
from mi_pcb.point_cloud import PointCloud

from paths import SCENES


@pytest.fixture
def saved_cloud(variants_ad_rgb, tmp_path):
    """A cloud of the Cornell box baked by pcb (with its scene key), saved to a file."""
    scene = mi.load_file(os.path.join(SCENES, 'cornell_box.xml'), res=8)
    pcb = mi.load_dict({'type': 'pcb', 'surfels': 1000, 'light_samples': 2, 'max_depth': 3})
    mi.render(scene, integrator=pcb, spp=1)
    path = tmp_path / 'box.npz'
    pcb.cloud().save(str(path))
    return path


def _rewrite(path, out, **changes):
    with np.load(path) as data:
        arrays = {name: data[name] for name in data.files}
    arrays.update(changes)
    for name in [n for n, v in changes.items() if v is None]:
        del arrays[name]
    np.savez(out, **arrays)
    return out


def _arrays(path):
    with np.load(path) as data:
        return {name: data[name] for name in data.files}


def test01_each_fault_is_named(saved_cloud, tmp_path):
    a = _arrays(saved_cloud)
    radiance_nan = a['radiance'].copy()
    radiance_nan[3, 1] = np.nan
    skip = a['octree_skip'].copy()
    skip[2] = 1
    cases = {
        'truncated': None,
        'short radii': (dict(radii=a['radii'][:-5]), 'shape'),
        'NaN radiance': (dict(radiance=radiance_nan), 'non-finite'),
        'corrupted skip': (dict(octree_skip=skip), 'skip index'),
        'missing array': (dict(octree_count=None), "no array 'octree_count'"),
        'negative radius': (dict(radii=-a['radii']), 'negative'),
    }
    for name, case in cases.items():
        bad = tmp_path / f'{name.replace(" ", "_")}.npz'
        if case is None:
            bad.write_bytes(saved_cloud.read_bytes()[:2000])
            word = 'truncated'
        else:
            _rewrite(saved_cloud, bad, **case[0])
            word = case[1]
        with pytest.raises(ValueError) as error:
            PointCloud.load(str(bad))
        assert str(bad) in str(error.value) and word in str(error.value), (name, error.value)
    not_a_cloud = tmp_path / 'text.npz'
    not_a_cloud.write_text('hello')
    with pytest.raises(ValueError, match='not a point cloud file'):
        PointCloud.load(str(not_a_cloud))


def test02_cloud_of_another_scene_is_refused(saved_cloud):
    furnace = mi.load_dict({
        'type': 'scene', 'sensor': {'type': 'perspective',
                                    'film': {'type': 'hdrfilm', 'width': 8, 'height': 8}},
        'sphere': {'type': 'sphere', 'flip_normals': True,
                   'bsdf': {'type': 'diffuse', 'reflectance': 0.9},
                   'emitter': {'type': 'area', 'radiance': 1.0}}})
    pcb = mi.load_dict({'type': 'pcb', 'point_cloud': str(saved_cloud)})
    with pytest.raises(Exception) as error:
        mi.render(furnace, integrator=pcb, spp=1)
    # mi.render wraps it (Dr.Jit's custom op); the CLI prints the innermost message.
    assert 'baked for another scene' in error_line(error.value)
    forced = mi.load_dict({'type': 'pcb', 'point_cloud': str(saved_cloud),
                           'force_point_cloud': True})
    assert np.all(np.isfinite(np.array(mi.render(furnace, integrator=forced, spp=1))))
    # Its own scene takes it.
    box = mi.load_file(os.path.join(SCENES, 'cornell_box.xml'), res=8)
    image = np.array(mi.render(box, integrator=mi.load_dict(
        {'type': 'pcb', 'point_cloud': str(saved_cloud), 'max_depth': 3}), spp=1))
    assert image.mean() > 0


def test03_relative_path_resolves_against_the_scene_folder(saved_cloud, tmp_path, monkeypatch):
    folder = tmp_path / 'scene'
    shutil.copytree(SCENES, folder)
    shutil.copy(saved_cloud, folder / 'box.npz')
    xml = (folder / 'cornell_box.xml').read_text().replace(
        '<integer name="max_depth" value="$max_depth"/>',
        '<integer name="max_depth" value="$max_depth"/>'
        '<string name="point_cloud" value="box.npz"/>')
    (folder / 'cornell_box.xml').write_text(xml)
    monkeypatch.chdir(tmp_path)          # not the scene's folder
    scene = mi.load_file(str(folder / 'cornell_box.xml'), res=8, max_depth=3)
    assert np.array(mi.render(scene, spp=1)).mean() > 0
