import sys
import os, sys
ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..', '..'))
sys.path.insert(0, ROOT)
import numpy as np, mitsuba as mi
mi.set_variant('llvm_ad_rgb')
import mi_pcb
for md in (3, 4):
    scene = mi.load_file('canyon.xml', max_depth=md)
    ref = np.asarray(mi.render(scene, integrator=mi.load_dict({'type': 'path', 'max_depth': md}), spp=2048), np.float64)
    img = np.mean([np.asarray(mi.render(scene, spp=16, seed=s), np.float64) for s in (0, 1)], axis=0)
    print('max_depth', md, 'channel bias %', np.round(100 * (img.mean((0, 1)) / ref.mean((0, 1)) - 1), 2), flush=True)
