import sys, time, json, numpy as np
sys.path.insert(0, '/work/main')
import mi_pcb, mitsuba as mi, drjit as dr
mi.set_variant('llvm_ad_rgb')
from mi_pcb.images import read_exr
from mi_pcb.metrics import relmse
name = sys.argv[1]; res = 64
import os
depth = int(os.environ.get('DEPTH', '-1')); tag = 'full' if depth == -1 else 'depth3'
ref = np.asarray(read_exr(f'/work/main/reference_renders/{name}_{tag}_{res}.exr'), np.float64)
scene = mi.load_file(f'/work/main/scenes/{name}.xml', res=res)
for text in sys.argv[2:]:
    props = dict({'type': 'pcb', 'cache': '', 'max_depth': depth}, **json.loads(text))
    t = time.perf_counter()
    img = np.array(mi.render(scene, integrator=mi.load_dict(props), spp=256), np.float64)
    bias = (img.mean((0, 1)) - ref.mean((0, 1))) / ref.mean((0, 1))
    print(f'{text:60s} relMSE {relmse(img, ref):.3e}  bias ' + ' '.join(f'{100*b:+.2f}%' for b in bias) + f'  {time.perf_counter()-t:.0f} s', flush=True)
