"""What one small Dr.Jit kernel costs on the host, by how it is made and read: the
evaluation call and the sync apart, with and without the kernel history, and the
pieces of NodeHarmonics.power (the bounces' power re-sum: 2.2 ms wall for 0.09 ms of
execution per call on an H100).

    python docs/compare_cpu/session21/launch_micro.py [variant]
"""
import sys
import time

import drjit as dr
import mitsuba as mi

mi.set_variant(sys.argv[1] if len(sys.argv) > 1 else 'llvm_ad_rgb')
N = 19317 * 27
x32 = dr.arange(mi.Float, N) * 1e-6
dr.eval(x32)


def t(name, fn, reps=20, history=False, sync=True):
    r = fn()
    dr.eval(r)
    dr.sync_thread()
    evals, syncs = 0.0, 0.0
    with dr.scoped_set_flag(dr.JitFlag.KernelHistory, history):
        start = time.perf_counter()
        for _ in range(reps):
            a = time.perf_counter()
            r = fn()
            dr.eval(r)
            b = time.perf_counter()
            if sync:
                dr.sync_thread()
            c = time.perf_counter()
            evals += b - a
            syncs += c - b
        dr.sync_thread()
        wall = time.perf_counter() - start
    print(f'{name:52s} {wall / reps * 1e3:7.3f} ms per rep (eval {evals / reps * 1e3:6.3f}, '
          f'sync {syncs / reps * 1e3:6.3f})')


t('x + 1, history on', lambda: x32 + 1, history=True)
t('x + 1, history off', lambda: x32 + 1)
t('x + 1, no sync between', lambda: x32 + 1, sync=False)
t('x + 1 kept in a list (no free of the last)', lambda: [x32 + 1])
y = dr.empty(mi.Float, N)
t('scatter into one buffer', lambda: dr.scatter(y, x32 + 1, dr.arange(mi.UInt32, N)) or y)
t('x * 2 + 1 (size 1000)', lambda: dr.arange(mi.Float, 1000) * 2 + 1)
t('dr.sum(x) read on the host', lambda: mi.Float(dr.sum(x32)[0]))
t('x + 1 then .numpy()', lambda: mi.Float((x32 + 1).numpy()[:1]))
