import sys
import os, sys
ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..', '..'))
sys.path.insert(0, ROOT)
import numpy as np, mitsuba as mi
mi.set_variant('llvm_ad_rgb')
import mi_pcb
ref = np.load('canyon_ref4096.npy')
scene = mi.load_file('canyon.xml')
for kw in [dict(), dict(env_light='sample'), dict(surfels=80000), dict(max_solid_angle=0.0), dict(radius_scale=1.0)]:
    integ = mi.load_dict(dict(type='pcb', cache='', **kw))
    img = np.mean([np.asarray(mi.render(scene, integrator=integ, spp=16, seed=s), np.float64) for s in (0, 1)], axis=0)
    print(kw, 'channel bias %', np.round(100 * (img.mean((0, 1)) / ref.mean((0, 1)) - 1), 2), flush=True)
