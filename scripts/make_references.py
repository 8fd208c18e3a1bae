"""Renders the path-traced references under reference_renders/ (half-float EXR + JSON).

    python scripts/make_references.py [NAME ... | --suite]      (default: all)

Each EXR gets NAME.exr.json beside it with the scene, max_depth, spp, variant,
device and render time.
"""

import os
import sys
import time

import mi_pcb  # noqa: F401
import drjit as dr
import mitsuba as mi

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
}
#: The scene suite at 256x256, max_depth 3 and -1, 32768 spp (mi-pcb compare's references).
SUITE = ('cornell_box', 'bleeding_room', 'glossy', 'mirror_glass', 'env_constant', 'env_map',
         'many_lights', 'large_scene', 'thin_blind')
for _name in SUITE:
    for _depth, _tag in ((3, 'depth3'), (-1, 'full')):
        REFERENCES[f'{_name}_{_tag}_256'] = (f'scenes/{_name}.xml', {'res': 256}, _depth, 32768)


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


def main(names):
    variant = 'cuda_ad_rgb' if dr.has_backend(dr.JitBackend.CUDA) else 'llvm_ad_rgb'
    mi.set_variant(variant)
    if names == ['--suite']:
        names = [n for n in REFERENCES if n.endswith('_256')]
    for name in names or REFERENCES:
        render_reference(name, variant)


if __name__ == '__main__':
    main(sys.argv[1:])
