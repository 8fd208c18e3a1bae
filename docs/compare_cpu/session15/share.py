"""pcb at its defaults against a stored reference: relMSE, channel means, warm render time.
python share.py ROOT SCENE.xml REFERENCE.exr RES SPP [RFILTER]"""
import os, sys, time
ROOT = sys.argv[1]
sys.path.insert(0, ROOT)
import mitsuba as mi, numpy as np
mi.set_variant('llvm_ad_rgb')
import mi_pcb  # noqa: F401
scene_file, ref_file, res, spp = sys.argv[2], sys.argv[3], int(sys.argv[4]), int(sys.argv[5])
kw = dict(res=res, spp=spp)
if len(sys.argv) > 6:
    kw['rfilter'] = sys.argv[6]
s = mi.load_file(scene_file, **kw)
ref = np.array(mi.Bitmap(ref_file))[..., :3]
integ = mi.load_dict({'type': 'pcb', 'cache': ''})
mi.render(s, integrator=integ, spp=spp)
t = time.time()
img = np.array(mi.render(s, integrator=integ, spp=spp, seed=3))[..., :3]
t = time.time() - t
print(ROOT, os.path.basename(scene_file), f'relMSE {np.mean((img - ref) ** 2 / (ref ** 2 + 0.01)):.4e}',
      'mean ratio', np.round(img.mean((0, 1)) / ref.mean((0, 1)), 4), f'{t:.1f} s')
