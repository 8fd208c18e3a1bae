"""The canyon (docs/compare_cpu/session17/canyon.xml) at 64x64: pcb's channel mean bias
against a 4096-spp path reference (rendered once, kept in /tmp), the image and each of
its faces (by geometric normal: the street, the red house's wall, the white house's), at
max_depth 3 and -1; pcb the mean of 16-spp renders at seeds 0 and 1.

    python docs/compare_cpu/session19/canyon_bias.py [--surfels 20000] [--scene FILE.xml]
"""
import argparse
import os

import mi_pcb  # noqa: F401
import mitsuba as mi
import numpy as np

parser = argparse.ArgumentParser()
parser.add_argument('-m', '--variant', default='llvm_ad_rgb')
parser.add_argument('--surfels', type=int, default=20000)
parser.add_argument('--depths', default='3,-1')
parser.add_argument('--centre-bias', type=float, default=None,
                    help='mi_pcb.raycast.CENTRE_BIAS for this run (A/B; 0: the first disc met)')
parser.add_argument('--scene', default=os.path.join(os.path.dirname(os.path.abspath(__file__)),
                                                    '..', 'session17', 'canyon.xml'))
args = parser.parse_args()
mi.set_variant(args.variant)
if args.centre_bias is not None:
    import mi_pcb.gather
    import mi_pcb.raycast
    mi_pcb.raycast.CENTRE_BIAS = mi_pcb.gather.CENTRE_BIAS = args.centre_bias
name = os.path.splitext(os.path.basename(args.scene))[0]
normals = np.asarray(mi.render(mi.load_file(args.scene), spp=4, integrator=mi.load_dict(
    {'type': 'aov', 'aovs': 'n:geo_normal'})))
faces = {'image': np.ones(normals.shape[:2], bool), 'street': normals[..., 1] > 0.9,
         'red wall (+x)': normals[..., 0] > 0.9, 'white wall (-x)': normals[..., 0] < -0.9}
for depth in [int(d) for d in args.depths.split(',')]:
    scene = mi.load_file(args.scene, max_depth=depth)
    cached = f'/tmp/{name}_ref4096_depth{depth}.npy'
    if not os.path.exists(cached):
        np.save(cached, np.asarray(mi.render(scene, spp=4096, integrator=mi.load_dict(
            {'type': 'path', 'max_depth': depth})), np.float64))
    ref = np.load(cached)
    integrator = mi.load_dict({'type': 'pcb', 'max_depth': depth, 'surfels': args.surfels,
                               'cache': ''})
    image = np.mean([np.asarray(mi.render(scene, integrator=integrator, spp=16, seed=s),
                                np.float64) for s in (0, 1)], axis=0)
    for face, m in faces.items():
        bias = 100 * (image[m].mean(0) / ref[m].mean(0) - 1)
        print(f'max_depth {depth:2d}, {face:16s} ({m.sum():4d} pixels): bias % {np.round(bias, 2)}',
              flush=True)
