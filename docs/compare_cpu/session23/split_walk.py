"""The gather's walk split per normal class (gather's `split`) against one walk a lane:
warm gathers at the Cornell box's surfels (20 000 surfels baked), at as many points as
the bounce solve's first walk has (every reflecting surfel, recorded) and at more
(each surfel's point repeated, its raster turned by the point's index). Per row: the
best of `--repeats` of launches, wall and execution time, and whether the two give
the same light bit for bit.

    python docs/compare_cpu/session23/split_walk.py [-m cuda_ad_rgb] [--points 63001,104937]
"""
import argparse
import importlib
import time

import mi_pcb  # noqa: F401  (registers the plugins)
import drjit as dr
import mitsuba as mi
import numpy as np

parser = argparse.ArgumentParser()
parser.add_argument('-m', '--variant', default='llvm_ad_rgb')
parser.add_argument('--surfels', type=int, default=20000)
parser.add_argument('--points', default='63001,104937')
parser.add_argument('--repeats', type=int, default=5)
args = parser.parse_args()
mi.set_variant(args.variant)
from mi_pcb.bench import cornell_box  # noqa: E402
from mi_pcb.gather import GatherSettings, gather, index_rotation  # noqa: E402
from mi_pcb.node_harmonics import node_light_spread  # noqa: E402
bake = importlib.import_module('mi_pcb.bake')

cloud = bake.bake(cornell_box(64, 'box'), surfels=args.surfels).device()
spread = node_light_spread(cloud.radiance, cloud.radii, cloud.start, cloud.count)
print(f'{mi.variant()}, {cloud.surfel_count} surfels, {cloud.node_count} nodes, '
      f'root subtrees {[end - first for first, end in cloud.subtrees]}')


def timed(run):
    """(wall s, execution s, launches, result) of the best of args.repeats warm runs."""
    best = None
    for repeat in range(args.repeats + 1):      # the first compiles
        dr.sync_thread()
        with dr.scoped_set_flag(dr.JitFlag.KernelHistory, True):
            dr.kernel_history()
            start = time.perf_counter()
            result = run()
            dr.eval(result.radiance, result.cost)
            dr.sync_thread()
            wall = time.perf_counter() - start
            history = dr.kernel_history()
        execution = sum(h.get('execution_time', 0.0) for h in history) * 1e-3
        if repeat and (best is None or wall < best[0]):
            best = (wall, execution, len(history), result)
    return best


def compare(label, p, n, rotation, record):
    rows = {}
    for split in (False, True):
        rows[split] = timed(lambda: gather(cloud, p, n, GatherSettings(), rotation=rotation,
                                           light_spread=spread, record=record, split=split))
    same = np.array_equal(rows[False][3].radiance.numpy(), rows[True][3].radiance.numpy())
    (w0, e0, l0, _), (w1, e1, l1, _) = rows[False], rows[True]
    print(f'{label:38s} one walk {w0 * 1e3:7.2f} ms wall ({e0 * 1e3:7.2f} execution, {l0} '
          f'launches); split {w1 * 1e3:7.2f} ({e1 * 1e3:7.2f}, {l1}); '
          f'{w0 / w1:.2f}x; same light: {same}')


reflecting = dr.compress(dr.max(cloud.albedo) > 0)
p = dr.gather(mi.Point3f, cloud.positions, reflecting)
n = dr.gather(mi.Vector3f, cloud.normals, reflecting)
dr.eval(p, n)
compare(f'first walk, {dr.width(p)} surfels (record)', p, n, index_rotation(reflecting), True)
for points in (int(x) for x in args.points.split(',')):
    index = dr.arange(mi.UInt32, points)
    surfel = index % cloud.surfel_count
    p = dr.gather(mi.Point3f, cloud.positions, surfel)
    n = dr.gather(mi.Vector3f, cloud.normals, surfel)
    dr.eval(p, n)
    compare(f'{points} points', p, n, index_rotation(index), False)
