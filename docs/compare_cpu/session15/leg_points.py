"""Gather against the exact cast (reference_gather) at 22 points up the front face of
sunroom's front-right table leg (x = -0.028 and -0.05, z = -0.12), with the baked cloud's
direct light. ROOT=... python leg_points.py [SURFELS] (0: the scene's default)"""
import os, sys
ROOT = os.environ.get('ROOT', '/work/main'); sys.path.insert(0, ROOT)
import numpy as np, mitsuba as mi, drjit as dr
mi.set_variant('llvm_ad_rgb')
import mi_pcb
from mi_pcb.gather import GatherSettings, gather, reference_gather
scene = mi.load_file(os.path.join(os.path.dirname(os.path.abspath(__file__)), 'sunroom.xml'), res=32)
host = mi_pcb.bake(scene, surfels=int(sys.argv[1]) if len(sys.argv) > 1 else 0)
cloud = host.device()
print('surfels', dr.width(cloud.positions))
# points up the front face (normal +z) of the front-right leg, x = -0.03, -0.05, -0.07
ys = np.linspace(-0.95, -0.32, 22)
for x in (-0.028, -0.05):
    pts = np.column_stack([np.full_like(ys, x), ys, np.full_like(ys, -0.12 + 1e-4)])
    p = mi.Point3f(*pts.T.astype(np.float32)); n = dr.zeros(mi.Vector3f, len(ys)) + mi.Vector3f(0, 0, 1)
    ref = np.array(reference_gather(cloud, p, n, GatherSettings()).radiance)[0]
    g = np.array(gather(cloud, p, n, GatherSettings()).radiance)[0]
    g0 = np.array(gather(cloud, p, n, GatherSettings(max_solid_angle=0.0)).radiance)[0]
    print(f'x {x}')
    for y, a, b, c in zip(ys, ref, g, g0):
        print(f'  y {y:+.3f}: exact {a:.4f} gather {b:.4f} ({b / max(a, 1e-9):.2f}) discs only {c:.4f} ({c / max(a, 1e-9):.2f})')
