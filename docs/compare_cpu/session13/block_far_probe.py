# Probe: a 1.5-cm block on a floor of 0.1 m or 300 m, lit sides or top, clusters against discs
# (4 096 gather points 10 cm above). Usage: python block_far_probe.py REPO_ROOT SURFELS
import sys, numpy as np
root = sys.argv[1]; sys.path.insert(0, root)
import mi_pcb, mitsuba as mi, drjit as dr
mi.set_variant('llvm_ad_rgb')
from mi_pcb.gather import gather, GatherSettings, index_rotation
T = mi.ScalarTransform4f
s = 0.05
for floor in (2.0 * s, 300.0):
  for angle in (0, 45):
    scene = mi.load_dict({'type': 'scene', 'floor': {'type': 'rectangle', 'to_world': T().scale(floor / 2)},
        'block': {'type': 'cube', 'to_world': T().translate([0, 0, 0.3 * s]) @ T().rotate([0, 0, 1], angle) @ T().scale(0.3 * s)},
        'light': {'type': 'point', 'position': [0, 0, 3]}})
    host = mi_pcb.bake(scene, surfels=int(sys.argv[2]), light_samples=1)
    cloud = host.device()
    count = 4096
    rng = np.random.default_rng(1)
    pts = np.concatenate([rng.uniform(-1.5 * s, 1.5 * s, (count, 2)), np.full((count, 1), 2.0 * s)], 1)
    p = mi.Point3f(pts.T.astype(np.float32)); n = dr.zeros(mi.Vector3f, count) + mi.Vector3f(0, 0, -1)
    rot = index_rotation(dr.arange(mi.UInt32, count))
    block = (np.abs(host.positions[:, 0]) < 0.6 * s) & (np.abs(host.positions[:, 1]) < 0.6 * s) & (host.positions[:, 2] > 1e-4)
    sp = cloud.spread.numpy().reshape(-1, 6); rnd = int(np.all(sp == [1,1,1,0,0,0], 1).sum())
    out = []
    for face in (block & (host.normals[:, 2] > 0.99), block & (np.abs(host.normals[:, 2]) < 0.01)):
        rad = mi.Color3f(np.repeat(face[None].astype(np.float32), 3, axis=0))
        power = host.node_harmonics().power(rad)
        l = [gather(cloud, p, n, GatherSettings(max_solid_angle=m), radiance=rad, sh_power=power, rotation=rot).radiance.numpy()[0].sum() for m in (0.03, 0.0)]
        out.append(100 * (l[0] / l[1] - 1))
    print(f'floor {floor:g} m, angle {angle}: block surfels {int(block.sum())}, round spreads {rnd}: top {out[0]:+.2f} %, sides {out[1]:+.2f} %', flush=True)
