"""Where the converged bounces' time goes (Cornell box, 20 000 surfels, max_depth -1):
bounce count, kernel launches, their summed execution time against the wall clock (the
recorded gather in one lane a surfel: the bands of raster rows this probe also timed were
taken out on 2026-12-24, slower on an H200); then the gather alone at the surfels' points
repeated 1x, 4x, 16x (is its time the lanes' work or one lane's latency?).

    python docs/compare_cpu/session19/bounce_profile.py [-m cuda_ad_rgb] [--surfels 20000]
"""
import argparse
import time

import mi_pcb  # noqa: F401  (registers the plugins)
import drjit as dr
import mitsuba as mi

parser = argparse.ArgumentParser()
parser.add_argument('-m', '--variant', default='llvm_ad_rgb')
parser.add_argument('--surfels', type=int, default=20000)
parser.add_argument('--repeats', type=int, default=3)
args = parser.parse_args()
mi.set_variant(args.variant)
from mi_pcb.bench import cornell_box  # noqa: E402
from mi_pcb.bounces import solve_bounces  # noqa: E402
from mi_pcb.gather import gather, index_rotation  # noqa: E402

scene = cornell_box(64, 'box')
integrator = mi.load_dict({'type': 'pcb', 'max_depth': -1, 'surfels': args.surfels,
                           'cache': ''})
cloud = integrator.clouds.get(scene)
settings = integrator.gather_settings
device = cloud.device()


def solve():
    return solve_bounces(cloud, settings, -1, integrator.bounce_tolerance,
                         integrator.max_bounces, caustics=True, delta_surfels=True)


def profile_bounces():
    solve()                  # compiles
    dr.sync_thread()
    for _ in range(args.repeats):
        dr.kernel_history()  # clears it
        with dr.scoped_set_flag(dr.JitFlag.KernelHistory, True):
            start = time.perf_counter()
            solution = solve()
            dr.sync_thread()
            wall = time.perf_counter() - start
            history = dr.kernel_history()
        execution = sum(h.get('execution_time', 0.0) for h in history)
        jit = sum(h['type'] == dr.KernelType.JIT for h in history)
        print(f'{mi.variant()} {device.surfel_count} surfels: '
              f'{solution.bounces} bounces (tail {solution.tail}), wall {wall * 1e3:.1f} ms, '
              f'{len(history)} launches ({jit} JIT), execution {execution:.1f} ms')
        for h in sorted(history, key=lambda h: -h.get('execution_time', 0.0))[:3]:
            print(f"    {h.get('execution_time', 0.0):8.2f} ms  size {h.get('size', '')}")


def profile_gather():
    for copies in (1, 4, 16):
        index = dr.arange(mi.UInt32, device.surfel_count * copies)
        surfel = index % device.surfel_count
        p = dr.gather(mi.Point3f, device.positions, surfel)
        n = dr.gather(mi.Vector3f, device.normals, surfel)
        dr.eval(p, n)
        best = float('inf')
        for _ in range(args.repeats + 1):
            start = time.perf_counter()
            dr.eval(gather(device, p, n, settings, rotation=index_rotation(index)).radiance)
            dr.sync_thread()
            best = min(best, time.perf_counter() - start)
        print(f'  gather at {dr.width(index)} points: {best * 1e3:.1f} ms '
              f'({dr.width(index) / best / 1e6:.2f} M gathers/s)')


profile_bounces()
profile_gather()
