"""Coverage of a baked cloud: the share of the hemisphere no disc covers, seen from the
surfels themselves (cosine-weighted, area-weighted mean), and the cube furnace's mean.

    MI_PCB_CACHE= .venv/bin/python scripts/measure_coverage.py [surfels ...]
"""

import os
import sys
import time

import mi_pcb
import drjit as dr
import mitsuba as mi
import numpy as np

from mi_pcb.gather import GatherSettings, gather

mi.set_variant('llvm_ad_rgb')
SCENE = os.path.join(os.path.dirname(__file__), '..', 'scenes', 'cube_furnace.xml')


def uncovered_share(cloud):
    """1 - covered fraction, over the surfels that reflect (area-weighted)."""
    dev = cloud.device()
    g = gather(dev, dev.positions, dev.normals, GatherSettings())
    occ = g.occlusion.numpy()
    w = cloud.areas
    return float(np.sum(w * (1.0 - occ)) / np.sum(w)), float(np.max(1.0 - occ))


for surfels in [int(a) for a in sys.argv[1:]] or [20000]:
    scene = mi.load_file(SCENE, res=8, spp=4, surfels=surfels, albedo=0.99)
    t = time.perf_counter()
    cloud = mi_pcb.bake(scene, surfels=surfels, light_samples=1)
    mean, worst = uncovered_share(cloud)
    image = np.array(mi.render(scene))
    print(f'surfels {surfels}: {len(cloud)} placed, uncovered share {mean:.2e} '
          f'(worst surfel {worst:.2f}), furnace albedo 0.99 mean {image.mean():.2f} '
          f'(exact 100), {time.perf_counter() - t:.1f} s')
