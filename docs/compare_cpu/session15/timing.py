# Warm render time of pcb at its defaults (cloud in hand, cached in /tmp/probe/cache), min of 3, and relMSE against the stored reference; ROOT /work/main
import sys, time, os; sys.path.insert(0, '/work/main')
import mitsuba as mi, drjit as dr, numpy as np; mi.set_variant('llvm_ad_rgb'); import mi_pcb
from mi_pcb.images import read_exr
for name, spp in (('cornell_box', 16), ('env_map', 16), ('thin_blind', 16)):
    s = mi.load_file(f'/work/main/scenes/{name}.xml', res=256)
    ref = read_exr(f'/work/main/reference_renders/{name}_full_256.exr')
    integ = mi.load_dict({'type': 'pcb', 'cache': '/tmp/probe/cache'})
    dr.eval(mi.render(s, integrator=integ, spp=spp)); dr.sync_thread()
    ts = []
    for seed in range(3):
        t = time.perf_counter(); img = mi.render(s, integrator=integ, spp=spp, seed=seed + 1); dr.eval(img); dr.sync_thread(); ts.append(time.perf_counter() - t)
    img = np.array(img)
    print(name, spp, 'spp: warm', f'{min(ts):.2f} s', f'relMSE {np.mean((img - ref) ** 2 / (ref ** 2 + 0.01)):.3e}', flush=True)
