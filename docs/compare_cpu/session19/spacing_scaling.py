"""Does the sparse gather's interpolation error depend on the grid's spacing in pixels,
or on the spacing as a fraction of the image? The Cornell box's indirect light (pcb's
``indirect`` output, max_depth -1, 1 spp, 20 000 surfels, one cloud) at gather_spacing s
against gather_spacing 1 (every pixel gathers) at the same resolution and seed: relMSE
and mean relative error, per (resolution, spacing).

    python docs/compare_cpu/session19/spacing_scaling.py [-m VARIANT] [--pairs 256:2,256:4,...]
"""
import argparse
import time

import mi_pcb  # noqa: F401
import drjit as dr
import mitsuba as mi
import numpy as np

parser = argparse.ArgumentParser()
parser.add_argument('-m', '--variant', default='llvm_ad_rgb')
parser.add_argument('--resolutions', default='256,512,1024')
parser.add_argument('--spacings', default='2,4,8,16')
args = parser.parse_args()
mi.set_variant(args.variant)
from mi_pcb.bench import cornell_box  # noqa: E402
from mi_pcb.metrics import relmse  # noqa: E402

cloud = None
for res in [int(r) for r in args.resolutions.split(',')]:
    scene = cornell_box(res, 'box')
    images = {}
    for spacing in [1] + [int(s) for s in args.spacings.split(',')]:
        integrator = mi.load_dict({'type': 'pcb', 'max_depth': -1, 'surfels': 20000,
                                   'cache': '', 'gather_spacing': spacing,
                                   'aovs': 'indirect'})
        if cloud is None:
            cloud = integrator.clouds.get(scene)
        integrator.pin_cloud(scene, cloud)
        start = time.perf_counter()
        image = mi.render(scene, integrator=integrator, spp=1, seed=3)
        dr.sync_thread()
        seconds = time.perf_counter() - start
        images[spacing] = np.asarray(image.numpy())[..., -3:]
        if spacing == 1:
            print(f'{res}x{res}, spacing 1: {seconds:.1f} s', flush=True)
            continue
        a, b = images[spacing], images[1]
        rel = relmse(mi.TensorXf(a), mi.TensorXf(b))
        bias = float(a.mean() / b.mean() - 1.0)
        print(f'{res}x{res}, spacing {spacing:2d} ({res / spacing:6.1f} gathers across): '
              f'relMSE {rel:.3e} against spacing 1, mean {100 * bias:+.2f} %, {seconds:.1f} s',
              flush=True)
