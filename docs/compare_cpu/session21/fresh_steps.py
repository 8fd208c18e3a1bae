"""Where a fresh integrator's bake and bounce solve spend their wall time (a bake and a
solve per render), against the same solve repeated on one cloud: each step of
:func:`mi_pcb.bake.bake` (placement, hidden surfels, surfel light, octree build, device
cloud) and of :func:`mi_pcb.bounces.solve_bounces` (the device cloud, the harmonics, the
first recorded walk, each regather, each power re-sum, each convergence read) timed with
a device sync before and after: its launches, their execution time, the kernels it
compiled (Dr.Jit's cache missed) and their compile time.

    python docs/compare_cpu/session21/fresh_steps.py [-m cuda_ad_rgb] [--res 512] [--surfels 20000]
"""
import argparse
import time
from collections import defaultdict

import mi_pcb  # noqa: F401  (registers the plugins)
import drjit as dr
import mitsuba as mi

parser = argparse.ArgumentParser()
parser.add_argument('-m', '--variant', default='llvm_ad_rgb')
parser.add_argument('--res', type=int, default=128)
parser.add_argument('--surfels', type=int, default=20000)
parser.add_argument('--repeats', type=int, default=3)
args = parser.parse_args()
mi.set_variant(args.variant)
import importlib  # noqa: E402
from mi_pcb import bounces, node_harmonics, point_cloud  # noqa: E402
bake = importlib.import_module('mi_pcb.bake')     # the module (mi_pcb.bake is its function)
from mi_pcb.bench import cornell_box  # noqa: E402

steps = defaultdict(lambda: [0, 0.0, 0, 0.0, 0, 0.0])
# name -> calls, wall, launches, execution, kernels compiled (cache misses), compile time


def timed(name, fn):
    def wrapper(*a, **k):
        dr.sync_thread()
        dr.kernel_history()
        start = time.perf_counter()
        with dr.scoped_set_flag(dr.JitFlag.KernelHistory, True):
            result = fn(*a, **k)
            values = result if isinstance(result, tuple) else (result,)
            if hasattr(result, '__dataclass_fields__'):     # a GatherResult
                values = [getattr(result, f) for f in result.__dataclass_fields__]
            dr.eval(*[v for v in values if dr.is_array_v(v)])
            dr.sync_thread()
            history = dr.kernel_history()
        entry = steps[name]
        entry[0] += 1
        entry[1] += time.perf_counter() - start
        entry[2] += len(history)
        entry[3] += sum(h.get('execution_time', 0.0) for h in history) * 1e-3
        missed = [h for h in history if h['type'] == dr.KernelType.JIT and not h['cache_hit']]
        entry[4] += len(missed)
        entry[5] += sum(h.get('codegen_time', 0.0) + h.get('backend_time', 0.0)
                        for h in missed) * 1e-3
        return result
    return wrapper


bounces.gather = timed('first walk (gather, record)', bounces.gather)
bounces.regather = timed('regather', bounces.regather)
bounces._relative_updates = timed('convergence read', bounces._relative_updates)
_power = node_harmonics.NodeHarmonics.power
node_harmonics.NodeHarmonics.power = timed('power re-sum', node_harmonics.NodeHarmonics.power)
node_harmonics.NodeHarmonics.__init__ = timed('harmonics lobes', node_harmonics.NodeHarmonics.__init__)
point_cloud.PointCloud.device = timed('device cloud', point_cloud.PointCloud.device)
for name in ('sample_surfels', 'hidden_surfels', 'surfel_lighting', 'build_octree',
             'device_cloud'):
    setattr(bake, name, timed('bake: ' + name, getattr(bake, name)))

scene = cornell_box(args.res, 'box')
props = {'type': 'pcb', 'max_depth': -1, 'surfels': args.surfels, 'gather_spacing': 4,
         'cache': ''}
integrator = mi.load_dict(props)
dr.eval(mi.render(scene, integrator=integrator, spp=4))     # compile
dr.sync_thread()


def report(title, wall):
    print(f'{title}: {wall * 1e3:.1f} ms wall')
    total = 0.0
    for name, (calls, seconds, launches, execution, missed, compile_s) in steps.items():
        total += seconds
        print(f'    {name:30s} {calls:3d} calls {seconds * 1e3:8.2f} ms wall, {launches:4d} '
              f'launches, {execution * 1e3:7.2f} ms execution, {missed} compiled '
              f'({compile_s * 1e3:.2f} ms)')
    print(f'    {"the rest":30s}           {(wall - total) * 1e3:8.2f} ms')
    steps.clear()


for repeat in range(args.repeats):
    steps.clear()
    integrator = mi.load_dict(props)
    start = time.perf_counter()
    dr.eval(mi.render(scene, integrator=integrator, spp=4, seed=repeat + 1))
    dr.sync_thread()
    wall = time.perf_counter() - start
    print(', '.join(f'{k} {v * 1e3:.1f}' for k, v in integrator.timings.items()))
    report(f'fresh integrator, render {repeat}', wall)
    cloud = integrator.clouds.get(scene)
    steps.clear()
    start = time.perf_counter()
    solution = bounces.solve_bounces(cloud, integrator.gather_settings, -1)
    dr.sync_thread()
    report(f'the same solve repeated ({solution.bounces} bounces)', time.perf_counter() - start)

# The power re-sum's pieces, on the last render's cloud, each evaluated and synced apart.
harmonics = cloud.node_harmonics()
light = cloud.device().radiance
n_surfels = harmonics.surfel_count


def pieces():
    n = dr.opaque(mi.UInt32, n_surfels)
    yield 'opaque count', n
    lane = dr.arange(mi.UInt32, n_surfels * 27)
    slot, surfel = lane // n, lane % n
    channel, coefficient = slot // 9, slot % 9
    value = dr.gather(mi.Color3f, light, surfel)
    value = dr.select(channel == 0, value.x, dr.select(channel == 1, value.y, value.z))
    values = dr.gather(mi.Float, harmonics.lobe, coefficient * n + surfel) * value
    yield 'lobe x light (27 N)', values
    yield 'node_sums', node_harmonics.node_sums(values, 27, harmonics.start, harmonics.count)


for repeat in range(3):
    totals = defaultdict(float)
    start = time.perf_counter()
    for _ in range(10):
        dr.sync_thread()
        a = time.perf_counter()
        for name, value in pieces():
            dr.eval(value)
            dr.sync_thread()
            b = time.perf_counter()
            totals[name] += b - a
            a = b
    whole = 0.0
    for _ in range(10):
        dr.sync_thread()
        a = time.perf_counter()
        dr.eval(_power(harmonics, light))
        dr.sync_thread()
        whole += time.perf_counter() - a
    print('power re-sum per call: ' + ', '.join(f'{k} {v * 1e2:.3f} ms' for k, v in totals.items())
          + f'; whole power() {whole * 1e2:.3f} ms')
