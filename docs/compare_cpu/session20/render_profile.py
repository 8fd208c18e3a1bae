"""Where a warm pcb render's time goes, kernel by kernel (Cornell box, box filter, max_depth
-1, its cloud in hand): each launch's type, width, execution time and the pcb loops its
code holds (their labels: mi_pcb.gather, mi_pcb.gatherers, ...), against the wall
clock. The widths of the two gather launches are the grid's gathers and those of the
samples that gather themselves. (The bounces' solve: docs/compare_cpu/session19/bounce_profile.py.)
With --fresh, each render is a fresh integrator's (bake and bounces included): its stage
timings, and its launches summed per type and per pcb loop against the wall clock (where
a fresh integrator's 45-72 ms of bounces go, against 38 ms for the same solve repeated).

    python docs/compare_cpu/session20/render_profile.py [-m cuda_ad_rgb] [--res 512] [--spp 4]
        [--surfels 20000] [--gather-spacing 4] [--fresh]
"""
import argparse
import re
import time

import mi_pcb  # noqa: F401  (registers the plugins)
import drjit as dr
import mitsuba as mi

parser = argparse.ArgumentParser()
parser.add_argument('-m', '--variant', default='llvm_ad_rgb')
parser.add_argument('--res', type=int, default=128)
parser.add_argument('--spp', type=int, default=4)
parser.add_argument('--surfels', type=int, default=20000)
parser.add_argument('--gather-spacing', type=int, default=4)
parser.add_argument('--repeats', type=int, default=3)
parser.add_argument('--fresh', action='store_true')
args = parser.parse_args()
mi.set_variant(args.variant)
from mi_pcb.bench import cornell_box  # noqa: E402

scene = cornell_box(args.res, 'box')
props = {'type': 'pcb', 'max_depth': -1, 'surfels': args.surfels,
         'gather_spacing': args.gather_spacing, 'cache': ''}
integrator = mi.load_dict(props)
dr.eval(mi.render(scene, integrator=integrator, spp=args.spp))     # bake, compile
dr.sync_thread()


def loops_of(h):
    ir = h['ir'].getvalue() if 'ir' in h and hasattr(h['ir'], 'getvalue') else ''
    return ' '.join(sorted(set(re.findall(r'mi_pcb\.[a-z_]+', ir))))


for repeat in range(args.repeats):
    if args.fresh:
        integrator = mi.load_dict(props)
    dr.kernel_history()     # clears it
    with dr.scoped_set_flag(dr.JitFlag.KernelHistory, True):
        start = time.perf_counter()
        image = mi.render(scene, integrator=integrator, spp=args.spp, seed=repeat + 1)
        dr.eval(image)
        dr.sync_thread()
        wall = time.perf_counter() - start
        history = dr.kernel_history()
    execution = sum(h.get('execution_time', 0.0) for h in history)
    compiled = [h for h in history if h['type'] == dr.KernelType.JIT and not h['cache_hit']]
    compile_ms = sum(h.get('codegen_time', 0.0) + h.get('backend_time', 0.0) for h in compiled)
    print(f'{mi.variant()} {args.res}x{args.res}, {args.spp} spp, gather_spacing '
          f'{args.gather_spacing}: wall {wall * 1e3:.1f} ms, {len(history)} launches, '
          f'execution {execution:.1f} ms, {len(compiled)} compiled ({compile_ms:.1f} ms)')
    for h in compiled:
        print(f'        compiled: {h.get("size", 0)} lanes, {loops_of(h) or "(no pcb loop)"}')
    if args.fresh:
        print('    ' + ', '.join(f'{k} {v * 1e3:.1f}' for k, v in integrator.timings.items()))
        groups = {}
        for h in history:
            key = (str(h['type']).split('.')[-1], loops_of(h))
            count, ms = groups.get(key, (0, 0.0))
            groups[key] = (count + 1, ms + h.get('execution_time', 0.0))
        if repeat == args.repeats - 1:
            for (kind, loops), (count, ms) in sorted(groups.items(), key=lambda g: -g[1][1]):
                print(f'    {kind:12s} {count:5d} launches {ms:8.2f} ms  {loops}')
    elif repeat == args.repeats - 1:
        for h in history:
            print(f"    {str(h['type']).split('.')[-1]:12s} {h.get('size', 0):9d} lanes "
                  f"{h.get('execution_time', 0.0):8.2f} ms  {loops_of(h)}")
