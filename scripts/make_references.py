"""Renders the path-traced references under reference_renders/ (half-float EXR + JSON),
and writes the analytic ones (a constant float EXR + JSON) where a scene has a closed form.

    python scripts/make_references.py [NAME ... | --suite | --analytic]   (default: all)

Each EXR gets NAME.exr.json beside it with the scene, max_depth, spp, variant,
device and render time; an analytic one with integrator 'analytic', its radiance and
the reason instead (nothing is rendered).
"""

import os
import sys
import time

import mi_pcb  # noqa: F401
import drjit as dr
import mitsuba as mi
import numpy as np

from mi_pcb.device_info import device_label
from mi_pcb.images import write_exr

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

#: name -> (scene file, parameters, max_depth, spp)
REFERENCES = {
    'cornell_box_direct_128': ('scenes/cornell_box.xml', {'res': 128}, 2, 4096),
    'cornell_box_depth3_64': ('scenes/cornell_box.xml', {'res': 64}, 3, 16384),
    'cornell_box_full_64': ('scenes/cornell_box.xml', {'res': 64}, -1, 16384),
    'bleeding_room_depth3_64': ('scenes/bleeding_room.xml', {'res': 64}, 3, 16384),
    'bleeding_room_full_64': ('scenes/bleeding_room.xml', {'res': 64}, -1, 16384),
    'sunroom_full_64': ('scenes/sunroom.xml', {'res': 64}, -1, 16384),
    'canyon_full_64': ('scenes/canyon.xml', {'res': 64}, -1, 16384),
}
#: The scene suite at 256x256, max_depth 3 and -1, 32768 spp (mi-pcb compare's references).
SUITE = ('cornell_box', 'bleeding_room', 'glossy', 'mirror_glass', 'env_constant', 'env_map',
         'many_lights', 'large_scene', 'thin_blind')
for _name in SUITE:
    for _depth, _tag in ((3, 'depth3'), (-1, 'full')):
        REFERENCES[f'{_name}_{_tag}_256'] = (f'scenes/{_name}.xml', {'res': 256}, _depth, 32768)

#: name -> (scene file, parameters, max_depth, RGB radiance everywhere, reason): scenes
#: whose image is a closed form, under the names mi-pcb compare looks for (the cube
#: furnace has its own box filter and no $rfilter: no _box suffix). Mitsuba's max_depth d
#: sums 1 + a + ... + a^(d-1) (path measured 1.985 at d = 2, 2.964 at d = 3 on it).
ANALYTIC = {}
_FURNACE = 'closed cube furnace, albedo 0.99, emitting 1 inwards (scenes/cube_furnace.xml): '
for _res in (64, 256, 512):
    ANALYTIC[f'cube_furnace_depth3_{_res}'] = (
        'scenes/cube_furnace.xml', {'res': _res}, 3, (2.9701,) * 3,
        _FURNACE + 'radiance 1 + a + a^2 = 2.9701 everywhere at max_depth 3')
    ANALYTIC[f'cube_furnace_full_{_res}'] = (
        'scenes/cube_furnace.xml', {'res': _res}, -1, (100.0,) * 3,
        _FURNACE + 'radiance 1 / (1 - a) = 100 everywhere at max_depth -1')
ANALYTIC['glass_furnace_full_256'] = (
    'scenes/glass_furnace.xml', {'res': 256}, -1, (10.0,) * 3,
    'glass furnace, the closed cube furnace at albedo 0.9 with a glass sphere inside '
    '(scenes/glass_furnace.xml): glass neither absorbs nor emits, radiance 1 / (1 - a) = 10 '
    'everywhere at max_depth -1')
ANALYTIC['mirror_furnace_full_256'] = (
    'scenes/mirror_furnace.xml', {'res': 256}, -1, (10.0,) * 3,
    'mirror furnace, five walls of albedo 0.9 emitting 1 inwards and a perfect mirror '
    '(scenes/mirror_furnace.xml): unfolded about the mirror a closed box, radiance '
    '1 / (1 - a) = 10 on every wall at max_depth -1')


def render_reference(name, variant):
    scene_file, params, max_depth, spp = REFERENCES[name]
    scene = mi.load_file(os.path.join(ROOT, scene_file), **params)
    integrator = mi.load_dict({'type': 'path', 'max_depth': max_depth})
    # Rendered in passes of at most 1024 spp to bound memory; seeds differ per pass.
    passes = max(1, spp // 1024)
    start = time.perf_counter()
    image = None
    for k in range(passes):
        img = mi.render(scene, integrator=integrator, spp=spp // passes, seed=k)
        image = img if image is None else image + img
    image = image / passes
    dr.sync_thread()
    seconds = time.perf_counter() - start
    path = os.path.join(ROOT, 'reference_renders', name + '.exr')
    write_exr(path, image, half=True, metadata={
        'scene': scene_file, 'parameters': params, 'integrator': 'path',
        'max_depth': max_depth, 'spp': spp, 'variant': variant,
        'device': device_label(), 'seconds': round(seconds, 2),
        'date': time.strftime('%Y-%m-%d')})
    print(f'{name}: {spp} spp, {seconds:.1f} s -> {path}')


def write_analytic(name):
    scene_file, params, max_depth, rgb, reason = ANALYTIC[name]
    image = np.broadcast_to(np.asarray(rgb, np.float32), (params['res'], params['res'], 3))
    path = os.path.join(ROOT, 'reference_renders', name + '.exr')
    # Float, not half: 2.9701 has no half (2.9707); a constant EXR compresses to a few KB.
    write_exr(path, image, metadata={
        'scene': scene_file, 'parameters': params, 'integrator': 'analytic',
        'max_depth': max_depth, 'radiance': list(rgb), 'reason': reason,
        'date': time.strftime('%Y-%m-%d')})
    print(f'{name}: analytic {rgb[0]:g} -> {path} ({os.path.getsize(path)} bytes)')


def main(names):
    variant = 'cuda_ad_rgb' if dr.has_backend(dr.JitBackend.CUDA) else 'llvm_ad_rgb'
    mi.set_variant(variant)
    if names == ['--suite']:
        names = [n for n in REFERENCES if n.endswith('_256')]
    elif names == ['--analytic']:
        names = list(ANALYTIC)
    for name in names or list(REFERENCES) + list(ANALYTIC):
        if name in ANALYTIC:
            write_analytic(name)
        else:
            render_reference(name, variant)


if __name__ == '__main__':
    main(sys.argv[1:])
