"""How many bands of raster rows a surfel's recorded gather should be split into on this
device (mi_pcb.banded_record): the record of the Cornell box's surfels (max_depth -1) in
1, 2, 3, 4, 6 and 12 bands, best of --repeats warm runs each, and the whole converged
bounce solve at each count.

    python docs/compare_cpu/session20/band_probe.py [-m cuda_ad_rgb] [--surfels 20000]
"""
import argparse
import time

import mi_pcb  # noqa: F401  (registers the plugins)
import drjit as dr
import mitsuba as mi

parser = argparse.ArgumentParser()
parser.add_argument('-m', '--variant', default='llvm_ad_rgb')
parser.add_argument('--surfels', type=int, default=20000)
parser.add_argument('--repeats', type=int, default=5)
args = parser.parse_args()
mi.set_variant(args.variant)
import mi_pcb.banded_record as banded_record  # noqa: E402
from mi_pcb.bench import cornell_box  # noqa: E402
from mi_pcb.bounces import solve_bounces  # noqa: E402
from mi_pcb.gather import index_rotation  # noqa: E402

scene = cornell_box(64, 'box')
integrator = mi.load_dict({'type': 'pcb', 'max_depth': -1, 'surfels': args.surfels,
                           'cache': ''})
cloud = integrator.clouds.get(scene)
settings = integrator.gather_settings
device = cloud.device()
index = dr.arange(mi.UInt32, device.surfel_count)
rotation = index_rotation(index)
dr.eval(rotation)


def best_of(run):
    run()
    dr.sync_thread()
    best = float('inf')
    for _ in range(args.repeats):
        start = time.perf_counter()
        run()
        dr.sync_thread()
        best = min(best, time.perf_counter() - start)
    return best * 1e3


for bands in (1, 2, 3, 4, 6, 12):
    def record():
        r = banded_record.record_gather(device, device.positions, device.normals, settings,
                                        rotation, bands=bands)
        dr.eval(r.elements)
    banded_record.GPU_LANES = bands * device.surfel_count
    assert banded_record.band_count(device.surfel_count, settings.raster_res) in (1, bands)

    def solve():
        s = solve_bounces(cloud, settings, -1, integrator.bounce_tolerance,
                          integrator.max_bounces, caustics=True, delta_surfels=True)
        dr.eval(s.radiance)
    print(f'{mi.variant()} {device.surfel_count} surfels, {bands:2d} bands: record '
          f'{best_of(record):7.1f} ms, converged solve {best_of(solve):7.1f} ms', flush=True)
