"""Benchmarks that print figures (never asserted in tests).

    python -m mi_pcb.bench bake    [-m VARIANT] [--sizes 10000,100000,1000000]
    python -m mi_pcb.bench surfels [-m VARIANT] [--res 2000] [--surfels 1000000] [--spp 1]

``bake``: stage timings of ``mi_pcb.bake`` on the Cornell box per surfel count: the
best of ``--repeats`` warm runs (kernels compiled), the first run's total beside it. ``surfels``: warm ``pcb_surfels`` render time of the Cornell box,
with Mitsuba's ``path`` at ``max_depth=2`` timed in the same process on the same device.
"""

import argparse
import time

import mi_pcb
import drjit as dr
import mitsuba as mi

from .cli import default_variant
from .device_info import device_label
from .scenes import cornell_box

BAKE_STAGES = ('sampling', 'direct light', 'octree', 'SH', 'upload')


def bench_bake(sizes, repeats):
    scene = cornell_box(64)
    print(f'bake of the Cornell box, {mi.variant()} on {device_label()} '
          f'(ms; best of {repeats} warm runs, first run apart)')
    print(f"{'surfels':>9} " + ' '.join(f'{s:>12}' for s in BAKE_STAGES)
          + f" {'octree+SH':>10} {'total':>9} {'cold total':>11}")
    for n in sizes:
        cold = mi_pcb.bake(scene, surfels=n)
        warm = min((mi_pcb.bake(scene, surfels=n) for _ in range(repeats)),
                   key=lambda cloud: sum(cloud.timings.values()))
        t = warm.timings
        print(f'{len(warm):>9} ' + ' '.join(f'{t[s] * 1e3:>12.1f}' for s in BAKE_STAGES)
              + f" {(t['octree'] + t['SH']) * 1e3:>10.1f} {sum(t.values()) * 1e3:>9.1f}"
              f" {sum(cold.timings.values()) * 1e3:>11.1f}")


def _timed_render(scene, integrator, spp, repeats):
    """(first render seconds, best warm render seconds)."""
    start = time.perf_counter()
    image = mi.render(scene, integrator=integrator, spp=spp)
    dr.eval(image)
    dr.sync_thread()
    first = time.perf_counter() - start
    best = float('inf')
    for k in range(repeats):
        start = time.perf_counter()
        image = mi.render(scene, integrator=integrator, spp=spp, seed=k + 1)
        dr.eval(image)
        dr.sync_thread()
        best = min(best, time.perf_counter() - start)
    return first, best


def bench_surfels(resolution, surfels, spp, repeats):
    scene = cornell_box(resolution)
    integrator = mi.load_dict({'type': 'pcb_surfels', 'surfels': surfels})
    first, warm = _timed_render(scene, integrator, spp, repeats)
    cloud = integrator.clouds.cloud
    bake = sum(cloud.timings.values())
    path = mi.load_dict({'type': 'path', 'max_depth': 2})
    path_first, path_warm = _timed_render(scene, path, spp, repeats)
    print(f'pcb_surfels, Cornell box {resolution}x{resolution}, {spp} spp, {len(cloud)} surfels, '
          f'{cloud.octree.node_count} nodes; {mi.variant()} on {device_label()}')
    print(f'  bake (first render)          {bake * 1e3:9.1f} ms  '
          + ', '.join(f'{k} {v * 1e3:.1f}' for k, v in cloud.timings.items()))
    print(f'  first render incl. bake+JIT  {first * 1e3:9.1f} ms')
    print(f'  warm render (cloud reused)   {warm * 1e3:9.1f} ms  (best of {repeats})')
    print(f'  path max_depth=2, same spp   {path_warm * 1e3:9.1f} ms warm, '
          f'{path_first * 1e3:.1f} ms first')


def main(argv=None):
    parser = argparse.ArgumentParser(prog='python -m mi_pcb.bench',
                                     description=__doc__.split('\n\n')[0])
    sub = parser.add_subparsers(dest='command', required=True)
    bake = sub.add_parser('bake')
    bake.add_argument('--sizes', default='10000,100000,1000000')
    bake.add_argument('--repeats', type=int, default=3)
    surf = sub.add_parser('surfels')
    surf.add_argument('--res', type=int, default=2000)
    surf.add_argument('--surfels', type=int, default=1_000_000)
    surf.add_argument('--spp', type=int, default=1)
    surf.add_argument('--repeats', type=int, default=3)
    for p in (bake, surf):
        p.add_argument('-m', '--variant', choices=mi_pcb.SUPPORTED_VARIANTS)
    args = parser.parse_args(argv)
    mi.set_variant(args.variant or default_variant())
    if args.command == 'bake':
        bench_bake([int(float(s)) for s in args.sizes.split(',')], args.repeats)
    else:
        bench_surfels(args.res, args.surfels, args.spp, args.repeats)


if __name__ == '__main__':
    main()
