"""Raster aliasing and accuracy at 64x64.

1. relMSE and channel means against the stored path references
   (reference_renders/*_64.exr, where a scene has them), default settings, 64 spp,
   max_depth 3 and -1.
2. The raster's pattern: the indirect light (aov) of the default gather against a fine
   one (raster_res 32, 4 gathers per pixel), max_depth 3, box filter, 4 spp. Its error
   e = mean over RGB of (default - fine) / (fine + 0.05) is the default raster's error
   alone (the direct light is not in it); rho(lag) = sum e(x) e(x + lag) / sum e^2 over
   the overlapping pixels (mean removed), along x and y. Noise that is independent per
   pixel gives rho ~ 0 (+-1/64); a pattern shared by neighbouring shading points, large rho.

    MI_PCB_CACHE= .venv/bin/python scripts/measure_raster.py [--gather-spacing N] [scene ...]

With --gather-spacing (default: the parameter's own), both gathers of step 2 take that
spacing: 1 gives every pixel its own gather, so that rho is the raster's alone (at the
default spacing, neighbouring pixels share interpolated gathers, which rho shows too).
"""

import os
import sys
import time

import mi_pcb  # noqa: F401
import mitsuba as mi
import numpy as np

from mi_pcb.images import read_exr
from mi_pcb.metrics import relmse

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def autocorrelation(e, lags=(1, 2, 3, 4)):
    e = e - e.mean()
    out = {}
    for axis, name in ((1, 'x'), (0, 'y')):
        for lag in lags:
            a = e[:, :-lag] if axis == 1 else e[:-lag, :]
            b = e[:, lag:] if axis == 1 else e[lag:, :]
            out[f'{name}{lag}'] = float((a * b).sum() / np.sqrt((a * a).sum() * (b * b).sum()))
    return out


def indirect(name, **props):
    scene = mi.load_file(os.path.join(ROOT, 'scenes', f'{name}.xml'), res=64, rfilter='box')
    integrator = mi.load_dict(dict({'type': 'pcb', 'max_depth': 3, 'aovs': 'indirect'},
                                   **props))
    return np.array(mi.render(scene, integrator=integrator, spp=4))[..., 3:6]


def main(scenes, spacing=None):
    mi.set_variant('llvm_ad_rgb')
    shared = {} if spacing is None else {'gather_spacing': spacing}
    for name in scenes:
        for max_depth, tag in ((3, 'depth3'), (-1, 'full')):
            ref_file = os.path.join(ROOT, 'reference_renders', f'{name}_{tag}_64.exr')
            if not os.path.exists(ref_file):
                print(f'{name} {tag}: no {os.path.basename(ref_file)}')
                continue
            ref = read_exr(ref_file)
            scene = mi.load_file(os.path.join(ROOT, 'scenes', f'{name}.xml'), res=64)
            integrator = mi.load_dict({'type': 'pcb', 'max_depth': max_depth})
            start = time.perf_counter()
            image = np.array(mi.render(scene, integrator=integrator, spp=64))
            seconds = time.perf_counter() - start
            means = image.mean(axis=(0, 1)) / ref.mean(axis=(0, 1)) - 1
            print(f'{name} {tag}: relMSE {relmse(image, ref):.5f} means '
                  + ' '.join(f'{100 * m:+.2f}%' for m in means) + f' ({seconds:.1f} s)')
        fine = indirect(name, raster_res=32, gather_samples=4, **shared)
        coarse = indirect(name, **shared)
        err = ((coarse - fine) / (fine + 0.05)).mean(axis=2)
        rho = autocorrelation(err, lags=(1, 2, 3, 4, 8))
        print(f'{name} raster error: rms {np.sqrt(np.mean(err ** 2)):.4f} mean '
              f'{err.mean():+.4f}; rho ' + ' '.join(f'{k} {v:+.3f}' for k, v in rho.items()))


if __name__ == '__main__':
    args = sys.argv[1:]
    spacing = None
    if args[:1] == ['--gather-spacing']:
        spacing, args = int(args[1]), args[2:]
    main(args or ['cornell_box', 'bleeding_room'], spacing)
