"""The disk cache of baked clouds: a second process renders the same image without
baking; a change to the scene file, a mesh or a texture is a miss, never a stale cloud."""

import os
import shutil
import subprocess
import sys

import mitsuba as mi
import numpy as np
import pytest

from mi_pcb.cloud_cache import cloud_key
from mi_pcb.images import read_exr, write_exr
from mi_pcb.metrics import relmse
from mi_pcb.settings import BakeSettings

from paths import SCENES

SCENE = '''<scene version="3.0.0">
    <integrator type="pcb"><integer name="surfels" value="3000"/>
        <integer name="max_depth" value="3"/><integer name="light_samples" value="4"/>
    </integrator>
    <sensor type="perspective">
        <transform name="to_world"><lookat origin="0, 1, 3" target="0, 0, 0" up="0, 1, 0"/></transform>
        <film type="hdrfilm"><integer name="width" value="16"/><integer name="height" value="16"/></film>
    </sensor>
    <shape type="ply"><string name="filename" value="block.ply"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="REFLECTANCE"/></bsdf></shape>
    <shape type="rectangle">
        <transform name="to_world"><rotate x="1" angle="-90"/><scale value="3"/></transform>
        <bsdf type="diffuse"><texture type="bitmap" name="reflectance">
            <string name="filename" value="floor.exr"/></texture></bsdf></shape>
    <emitter type="point"><point name="position" x="0" y="2" z="1"/>
        <rgb name="intensity" value="5"/></emitter>
</scene>
'''


@pytest.fixture
def scene_folder(variants_ad_rgb, tmp_path):
    """A scene of a PLY mesh and a textured floor, written into its own folder."""
    folder = tmp_path / 'scene'
    folder.mkdir()
    (folder / 'scene.xml').write_text(SCENE.replace('REFLECTANCE', '0.7, 0.2, 0.1'))
    cube = mi.load_dict({'type': 'cube', 'to_world': mi.ScalarTransform4f().translate(
        [0, 0.5, 0]).scale(0.4)})
    cube.write_ply(str(folder / 'block.ply'))
    write_exr(str(folder / 'floor.exr'), np.full((4, 4, 3), 0.5, np.float32))
    return folder


def _render(folder, cache, out, variant):
    env = dict(os.environ, MI_PCB_CACHE=str(cache))
    run = subprocess.run([sys.executable, '-m', 'mi_pcb.cli', 'render', str(folder / 'scene.xml'),
                          '-o', str(out), '-m', variant], capture_output=True, text=True,
                         timeout=300, env=env)
    assert run.returncode == 0, run.stderr
    return run.stdout, read_exr(str(out))


def test01_second_process_loads_the_cloud(variants_ad_rgb, scene_folder, tmp_path):
    cache = tmp_path / 'cache'
    first, image = _render(scene_folder, cache, tmp_path / 'a.exr', variants_ad_rgb)
    assert 'sampling' in first and 'cache load' not in first
    assert len(os.listdir(cache)) == 1 and not [f for f in os.listdir(cache) if 'partial' in f]
    second, again = _render(scene_folder, cache, tmp_path / 'b.exr', variants_ad_rgb)
    assert 'cache load' in second and 'sampling' not in second
    # The same cloud; the bounces and the film sum floats by parallel scatter-adds, whose
    # order varies between runs (measured relMSE 1e-9 to 5e-7 between two processes):
    # equal far below any error the renders are judged by (1e-3).
    assert relmse(again, image) < 1e-5


@pytest.mark.parametrize('edit', ['scene file', 'mesh', 'texture', 'settings', 'code'])
def test02_any_change_is_a_miss(variants_ad_rgb, scene_folder, edit, monkeypatch):
    xml = str(scene_folder / 'scene.xml')
    settings = BakeSettings(surfels=3000)
    key = cloud_key(mi.load_file(xml), settings)
    assert cloud_key(mi.load_file(xml), settings) == key   # a fresh load: the same key
    if edit == 'scene file':
        (scene_folder / 'scene.xml').write_text(SCENE.replace('REFLECTANCE', '0.7, 0.2, 0.2'))
    elif edit == 'mesh':
        cube = mi.load_dict({'type': 'cube', 'to_world': mi.ScalarTransform4f().translate(
            [0, 0.5001, 0]).scale(0.4)})
        cube.write_ply(str(scene_folder / 'block.ply'))
    elif edit == 'texture':
        image = np.full((4, 4, 3), 0.5, np.float32)
        image[0, 0] = 0.51
        write_exr(str(scene_folder / 'floor.exr'), image)
    elif edit == 'code':
        # A change to the package's sources (how a bake places or lights surfels).
        from mi_pcb import cloud_cache
        monkeypatch.setattr(cloud_cache, '_code_digest', lambda: 'another checkout')
    else:
        settings = BakeSettings(surfels=3001)
    assert cloud_key(mi.load_file(xml), settings) != key


def test03_suite_scene_keys_are_stable(variants_ad_rgb):
    # Unnamed objects get per-process names (object_<address>); the key must not see them.
    xml = os.path.join(SCENES, 'env_map.xml')
    settings = BakeSettings()
    assert cloud_key(mi.load_file(xml, res=8), settings) == cloud_key(mi.load_file(xml, res=8),
                                                                       settings)
