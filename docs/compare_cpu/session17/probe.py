"""probe.py SCENE [SPP] [REFSPP]: pcb at 64x64 against a path reference (cached beside the
scene): squared bias, channel mean bias, quadrant means (two seeds)."""
import os, sys, time
ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..', '..'))
sys.path.insert(0, ROOT); sys.path.insert(0, os.path.join(ROOT, 'tests'))
import mitsuba as mi, numpy as np, drjit as dr
mi.set_variant('llvm_ad_rgb')
import mi_pcb  # noqa
from test_scenes import bias_and_noise, mean_bias_and_noise
path = sys.argv[1]; spp = int(sys.argv[2]) if len(sys.argv) > 2 else 16
refspp = int(sys.argv[3]) if len(sys.argv) > 3 else 4096
extra = dict(a.split('=') for a in sys.argv[4:])
refpath = path[:-4] + f'_ref{refspp}.npy'
if os.path.exists(refpath):
    ref = np.load(refpath)
else:
    t = time.time()
    s = mi.load_file(path, integrator='path', **extra) if False else None
    scene = mi.load_file(path, **extra)
    ref = np.asarray(mi.render(scene, integrator=mi.load_dict({'type': 'path', 'max_depth': -1}), spp=refspp), np.float64)
    np.save(refpath, ref); print(f'reference {time.time()-t:.0f} s')
scene = mi.load_file(path, **extra)
t = time.time()
first, second = (np.asarray(mi.render(scene, spp=spp, seed=s), np.float64) for s in (0, 1))
print(f'pcb 2 renders {time.time()-t:.0f} s')
bias, noise = bias_and_noise(first, second, ref)
ch, chn = mean_bias_and_noise(first, second, ref)
print(f'{os.path.basename(path)}: squared bias {bias:.3e} +- {noise:.1e}; channel mean bias', np.round(100*ch, 2), '% +-', np.round(100*chn, 2))
h = ref.shape[0] // 2
for name, sl in [('top-left', np.s_[:h, :h]), ('top-right', np.s_[:h, h:]), ('bottom-left', np.s_[h:, :h]), ('bottom-right', np.s_[h:, h:])]:
    q = (first + second)[sl].mean(axis=(0, 1)) / (2 * ref[sl].mean(axis=(0, 1))) - 1
    print(f'  {name:12s}', np.round(100 * q, 2), '%  ref mean', np.round(ref[sl].mean(axis=(0,1)), 4))
mi.util.write_bitmap(path[:-4] + '_pcb.exr', ((first + second) / 2).astype(np.float32), write_async=False)
mi.util.write_bitmap(path[:-4] + '_ref.exr', ref.astype(np.float32), write_async=False)
