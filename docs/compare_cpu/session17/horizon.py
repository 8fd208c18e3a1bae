import sys
import os, sys
ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..', '..'))
sys.path.insert(0, ROOT); sys.path.insert(0, os.path.join(ROOT, 'tests'))
import numpy as np, mitsuba as mi, drjit as dr
mi.set_variant('llvm_ad_rgb')
import mi_pcb
from mi_pcb.gather import GatherSettings, gather, index_rotation, reference_gather
from test_gather import rectangle_irradiance
T = mi.ScalarTransform4f
R, H = 1.0, float(sys.argv[1]) if len(sys.argv) > 1 else 0.15
walls = {f'wall{k}': {'type': 'rectangle', 'to_world': T().rotate([0, 0, 1], 90 * k) @ T().translate([0, R, H / 2])
                      @ T().rotate([1, 0, 0], 90) @ T().scale([R, H / 2, 1])} for k in range(4)}
scene = mi.load_dict(dict(type='scene', light={'type': 'point', 'position': [0, 0, 3]}, **walls))
host = mi_pcb.bake(scene, surfels=20000, light_samples=1)
print('normals y of wall0-ish', np.unique(np.round(host.normals, 2), axis=0)[:6])
ones = dr.full(mi.Color3f, 1.0, len(host)); power = host.node_harmonics().power(ones)
corners0 = np.array([[-R, R, 0], [R, R, 0], [R, R, H], [-R, R, H]])
exact = 0
for k in range(4):
    c, s = np.cos(np.pi / 2 * k), np.sin(np.pi / 2 * k)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    exact += rectangle_irradiance(corners0 @ rot.T, np.zeros(3))
N = 2048
p = dr.zeros(mi.Point3f, N); n = dr.zeros(mi.Vector3f, N) + mi.Vector3f(0, 0, 1)
rot = index_rotation(dr.arange(mi.UInt32, N))
for msa in (0.03, 0.0):
    g = gather(host.device(), p, n, GatherSettings(max_solid_angle=msa), radiance=ones, sh_power=power, rotation=rot).radiance.numpy()[0]
    print(f'H {H} max_solid_angle {msa}: mean {g.mean():.5f} se {g.std()/np.sqrt(N):.5f} exact {exact:.5f} ratio {g.mean()/exact:.4f}; fixed raster', 
          gather(host.device(), p[:1] if False else p, n, GatherSettings(max_solid_angle=msa), radiance=ones, sh_power=power).radiance.numpy()[0].mean() / exact)
