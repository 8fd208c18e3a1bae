"""Gather against the exact cast (reference_gather) for a floor under a panel `height`
above it (tests/test_leaks.py covered_floor; a box `thickness` thick where given), seen
from 64 points 2.5 m off. python panel_probe.py HEIGHT [SURFELS [THICKNESS [SIZE]]]
(SIZE: the panel's half-width)"""
import os, sys
import numpy as np
ROOT = os.environ.get('ROOT', '/work/main')
sys.path[:0] = [ROOT, ROOT + '/tests']
import mitsuba as mi, drjit as dr
mi.set_variant('llvm_ad_rgb')
import mi_pcb
from test_leaks import covered_floor
from mi_pcb.gather import GatherSettings, gather, reference_gather
height = float(sys.argv[1]) if len(sys.argv) > 1 else 0.1
surfels = int(sys.argv[2]) if len(sys.argv) > 2 else 6000
thickness = float(sys.argv[3]) if len(sys.argv) > 3 else 0.0
size = float(sys.argv[4]) if len(sys.argv) > 4 else 0.8
scene, placed, host = covered_floor(height, surfels, thickness, size)
cloud = host.device()
print('placed', len(placed), 'kept', dr.width(cloud.positions))
rng = np.random.default_rng(5)
up = rng.uniform(0.5, 1.0, 64)
phi = rng.uniform(0, 2 * np.pi, 64)
eye = 2.5 * np.column_stack([np.sqrt(1 - up * up) * np.cos(phi), up, np.sqrt(1 - up * up) * np.sin(phi)])
p = mi.Point3f(*eye.T.astype(np.float32))
n = dr.normalize(-mi.Vector3f(p))
ref = np.array(reference_gather(cloud, p, n, GatherSettings()).radiance).mean()
for msa in (0.03, 0.01, 0.003, 0.0):
    g = np.array(gather(cloud, p, n, GatherSettings(max_solid_angle=msa)).radiance).mean()
    print(f'max_solid_angle {msa}: gather {g:.5f} reference {ref:.5f} ({100 * (g / ref - 1):+.2f} %)')
