import time, sys
import drjit as dr, mitsuba as mi
mi.set_variant(sys.argv[1] if len(sys.argv) > 1 else 'cuda_ad_rgb')
N = 19317 * 27
def t(name, fn, reps=10):
    fn(); dr.sync_thread()
    dr.kernel_history()
    with dr.scoped_set_flag(dr.JitFlag.KernelHistory, True):
        s = time.perf_counter()
        for _ in range(reps):
            r = fn(); dr.eval(r); dr.sync_thread()
        w = (time.perf_counter() - s) / reps
        h = dr.kernel_history()
    ex = sum(x.get('execution_time', 0) for x in h) / reps
    miss = sum(1 for x in h if x['type'] == dr.KernelType.JIT and not x.get('cache_hit', True))
    be = sum(x.get('backend_time', 0) + x.get('codegen_time', 0) for x in h) / reps
    kinds = {'misses': miss, 'codegen+backend ms': round(be, 3)}
    for x in h: kinds[str(x['type']).split('.')[-1]] = kinds.get(str(x['type']).split('.')[-1], 0) + 1
    print(f'{name:40s} {w*1e3:7.3f} ms wall {ex:7.3f} ms exec  {dict((k, v//reps) for k, v in kinds.items())}')
x32 = dr.arange(mi.Float, N) * 1e-6; dr.eval(x32)
t('empty kernel (first)', lambda: x32 + 1)
x64 = dr.arange(mi.Float64, N) * 1e-6; dr.eval(x64)
x32 = dr.arange(mi.Float, N) * 1e-6; dr.eval(x32)
t('prefix_sum f64 (evaluated input)', lambda: dr.prefix_sum(x64))
t('prefix_sum f32 (evaluated input)', lambda: dr.prefix_sum(x32))
t('cumsum f64', lambda: dr.cumsum(x64))
t('block_prefix_reduce f64 block 27', lambda: dr.block_prefix_reduce(dr.ReduceOp.Add, x64, 27))
t('concat f64', lambda: dr.concat([x64, mi.Float64(0.0)]))
t('prefix_sum(concat(lazy f64))', lambda: dr.prefix_sum(dr.concat([mi.Float64(x32 * 2), mi.Float64(0.0)])))
t('eval lazy f64', lambda: mi.Float64(x32 * 2))
t('empty kernel', lambda: x32 + 1)
t('sum f64 reduce', lambda: dr.sum(x64))
t('Float64->Float', lambda: mi.Float(x64))
