"""sunroom's floor: the power of its surfels' direct light (red; sum of radiance x area) per
surfel count, the sun patch's share of it aliasing against the lattice or not.
python patch_power.py ROOT"""
import os, sys
sys.path.insert(0, sys.argv[1])
import numpy as np, mitsuba as mi
mi.set_variant('llvm_ad_rgb')
import mi_pcb, mi_pcb.direct_light as dl
from mi_pcb.surfels import sample_surfels
from mi_pcb.settings import BakeSettings
scene = mi.load_file(sys.argv[1] + '/scenes/sunroom.xml', res=32)
for surfels in (20000, 21000, 40000, 80000):
    pl = sample_surfels(scene, BakeSettings(surfels=surfels))
    L = dl.surfel_lighting(scene, pl, 16)
    pos, nrm, area = np.array(pl.p).T, np.array(pl.n).T, np.array(pl.area)
    hr = np.array(L.radiance).T
    hf = (np.abs(nrm[:, 1] - 1) < 1e-3) & (pos[:, 1] < -0.99)
    print(surfels, 'floor power R', (hr[hf, 0] * area[hf]).sum(), flush=True)
