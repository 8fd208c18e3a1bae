"""pcb's error under environment light against the stored path references, per spp and
max_depth: relMSE, the channel means' deviations and the warm render time.

    python scripts/measure_env_light.py [SCENE.xml ...] [-m VARIANT] [--res 256]
        [--spp 4,16,64] [--max-depth 3,-1] [--env-light auto] [--repeats 3] [-o DIR]

Per scene and max_depth one integrator bakes once (the scene's own pcb settings, with
``env_light`` set where given; its time with the first render's compilation is the
"first s" column); per spp a first render compiles the kernels, then `repeats` timed
ones (seeds 0, 1, ...) give the best time, the first of them the image measured.
``--env-light`` is left out for a checkout that predates the parameter.
"""

import argparse
import os
import sys

import mi_pcb
import mitsuba as mi
import numpy as np

from mi_pcb.cli import REFERENCE_DIR, SCENE_DIR, select_variant
from mi_pcb.compare import reference_path
from mi_pcb.images import read_exr, write_exr
from mi_pcb.metrics import relmse
from mi_pcb.timing import timed


def measure(scene_file, res, spp_list, depths, env_light, repeats, out_dir):
    name = os.path.splitext(os.path.basename(scene_file))[0]
    for max_depth in depths:
        ref = read_exr(reference_path(REFERENCE_DIR, name, max_depth, res))
        scene = mi.load_file(scene_file, res=res, max_depth=max_depth)
        props = {'type': 'pcb', **{k: v for k, v in scene.integrator().parameters.items()
                                   if k != 'cache'}}
        if env_light:
            props['env_light'] = env_light
        integrator = mi.load_dict(props)
        bake, _ = timed(lambda: mi.render(scene, integrator=integrator, spp=1, seed=98))
        for spp in spp_list:
            timed(lambda: mi.render(scene, integrator=integrator, spp=spp, seed=99))
            seconds, image = timed(lambda: mi.render(scene, integrator=integrator, spp=spp))
            for seed in range(1, repeats):
                seconds = min(seconds, timed(lambda: mi.render(
                    scene, integrator=integrator, spp=spp, seed=seed))[0])
            image = np.array(image)
            if out_dir:
                write_exr(os.path.join(out_dir, f'{name}_{max_depth}_{spp}.exr'), image)
            means = image.mean(axis=(0, 1)) / ref.mean(axis=(0, 1)) - 1
            print(f'{name:<13} {max_depth:>3} {spp:>4} {relmse(image, ref):>10.3e} '
                  + ' '.join(f'{100 * m:+6.2f}%' for m in means)
                  + f' {seconds:>8.2f} {bake:>8.2f}', flush=True)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('scenes', nargs='*')
    parser.add_argument('-m', '--variant', choices=mi_pcb.SUPPORTED_VARIANTS)
    parser.add_argument('--res', type=int, default=256)
    parser.add_argument('--spp', default='4,16,64')
    parser.add_argument('--max-depth', default='3,-1')
    parser.add_argument('--env-light', default='')
    parser.add_argument('--repeats', type=int, default=3)
    parser.add_argument('-o', '--out', default='')
    args = parser.parse_args(argv)
    select_variant(args.variant)
    if args.out:
        os.makedirs(args.out, exist_ok=True)
    scenes = args.scenes or [os.path.join(SCENE_DIR, f'{n}.xml')
                             for n in ('env_map', 'env_constant')]
    print(f"{'scene':<13} {'max_depth':>3} {'spp':>4} {'relMSE':>10} "
          f"{'mean R':>7} {'mean G':>7} {'mean B':>7} {'render s':>8} {'first s':>8}")
    for scene_file in scenes:
        measure(scene_file, args.res, [int(s) for s in args.spp.split(',')],
                [int(d) for d in args.max_depth.split(',')], args.env_light, args.repeats,
                args.out)


if __name__ == '__main__':
    sys.exit(main())
