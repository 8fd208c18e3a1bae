"""pcb on suite scenes at 64x64 against reference_renders/*_64 (relMSE, channel means).

    MI_PCB_CACHE= .venv/bin/python scripts/measure_suite.py [surfels] [spp]
"""

import os
import sys
import time

import mi_pcb
import mitsuba as mi
import numpy as np

from mi_pcb.images import read_exr
from mi_pcb.metrics import relmse

mi.set_variant('llvm_ad_rgb')
ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..')
surfels = int(sys.argv[1]) if len(sys.argv) > 1 else 20000
spp = int(sys.argv[2]) if len(sys.argv) > 2 else 16
for name in ('cornell_box', 'bleeding_room'):
    for max_depth, tag in ((3, 'depth3'), (-1, 'full')):
        ref = read_exr(os.path.join(ROOT, 'reference_renders', f'{name}_{tag}_64.exr'))
        scene = mi.load_file(os.path.join(ROOT, 'scenes', f'{name}.xml'), res=64,
                             surfels=surfels, max_depth=max_depth)
        start = time.perf_counter()
        image = np.array(mi.render(scene, spp=spp))
        ratio = image.mean(axis=(0, 1)) / ref.mean(axis=(0, 1))
        print(f'{name} {tag} surfels {surfels} spp {spp}: relMSE {relmse(image, ref):.5f}, '
              f'channel means / reference {np.round(ratio, 4).tolist()}, '
              f'{time.perf_counter() - start:.1f} s', flush=True)
