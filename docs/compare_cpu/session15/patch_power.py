"""sunroom's sun patch on the floor as the surfel lattice samples it: per surfel count, the
floor surfels whose centre the sun reaches through the window (analytic: the ray towards
the sun crosses the window's rectangle) and the area they stand for, against the patch's
exact 1.3720 m^2; and the lit area in the baked cloud (its direct light).
python patch_power.py ROOT"""
import os, sys
sys.path.insert(0, sys.argv[1])
import numpy as np, mitsuba as mi
mi.set_variant('llvm_ad_rgb')
import mi_pcb
from mi_pcb.surfels import sample_surfels
from mi_pcb.settings import BakeSettings
scene = mi.load_file(os.path.join(os.path.dirname(os.path.abspath(__file__)), 'sunroom.xml'), res=32)
d = np.array([-1, -0.7, 0.3]) / np.linalg.norm([-1, -0.7, 0.3])
for surfels in (20000, 21000, 40000, 80000):
    pl = sample_surfels(scene, BakeSettings(surfels=surfels))
    pos, nrm, area = np.array(pl.p).T, np.array(pl.n).T, np.array(pl.area)
    floor = (np.abs(nrm[:, 1] - 1) < 1e-3) & (pos[:, 1] < -0.99)
    p = pos[floor]
    t = (2 - p[:, 0]) / (-d[0])
    y, z = p[:, 1] - d[1] * t, p[:, 2] - d[2] * t
    lit = (y > -0.2) & (y < 0.6) & (np.abs(z) < 0.6)
    host = mi_pcb.bake(scene, surfels=surfels)
    hn, hp, ha = host.normals, host.positions, np.asarray(host.areas)
    hr = np.asarray(host.radiance).reshape(-1, 3)
    hf = (np.abs(hn[:, 1] - 1) < 1e-3) & (hp[:, 1] < -0.99)
    baked = hf & (hr[:, 0] > 0.3)
    print(f'{surfels}: floor surfels {floor.sum()}, lit centres {lit.sum()}, their area '
          f'{area[floor][lit].sum():.4f} ({100 * (area[floor][lit].sum() / 1.372 - 1):+.1f} %); '
          f'baked: lit area {ha[baked].sum():.4f}, floor power (R) {(hr[hf, 0] * ha[hf]).sum():.4f}', flush=True)
