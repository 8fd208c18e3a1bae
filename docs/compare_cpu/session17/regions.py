import sys
import os, sys
ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..', '..'))
import numpy as np, mitsuba as mi
mi.set_variant('llvm_ad_rgb'); sys.path.insert(0, ROOT); import mi_pcb
scene = mi.load_file('canyon.xml')
n = np.asarray(mi.render(scene, integrator=mi.load_dict({'type': 'aov', 'aovs': 'n:geo_normal'}), spp=4))
ref = np.load('canyon_ref4096.npy'); pcb = np.asarray(mi.Bitmap('canyon_pcb.exr'), np.float64)
for name, m in (('ground', n[..., 1] > 0.9), ('left wall (+x)', n[..., 0] > 0.9), ('right wall (-x)', n[..., 0] < -0.9), ('sky', np.abs(n).sum(-1) < 0.1)):
    print(f'{name:16s} pixels {m.sum():5d} bias %', np.round(100 * (pcb[m].mean(0) / ref[m].mean(0) - 1), 2), 'ref', np.round(ref[m].mean(0), 4))
