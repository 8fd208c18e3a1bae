"""The host octree build of 200 000 Cornell-box surfels timed by steps (best of 7 each,
2-core CPU), in the sampler's order or shuffled, beside one stable argsort of the sort
keys and the whole build.

    python docs/compare_cpu/session24/octree_steps.py [shuffled]
"""
import os
import sys
import time

import mitsuba as mi
import numpy as np

mi.set_variant('llvm_ad_rgb')
import mi_pcb  # noqa: E402,F401
import mi_pcb.octree as o  # noqa: E402
from mi_pcb.settings import BakeSettings  # noqa: E402

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', '..', '..')
sys.path.insert(0, os.path.join(ROOT, 'scripts'))
from measure_sampling import sample_surfels  # noqa: E402

scene = mi.load_file(os.path.join(ROOT, 'scenes', 'cornell_box.xml'), res=8)
s = sample_surfels(scene, BakeSettings(surfels=200_000))
p = np.ascontiguousarray(s.p.numpy().T, np.float32)
nrm = np.ascontiguousarray(s.n.numpy().T, np.float32)
r = np.sqrt(np.asarray(s.area.numpy(), np.float32) / np.pi)
order0 = np.random.default_rng(0).permutation(len(r)) if 'shuffled' in sys.argv \
    else np.arange(len(r))
positions, normals, radii = p[order0], nrm[order0], r[order0]
steps = {}


def step(name, run):
    best = np.inf
    for _ in range(7):
        start = time.perf_counter()
        out = run()
        best = min(best, time.perf_counter() - start)
    steps[name] = best * 1e3
    return out


surfels = o._Surfels(positions, normals, radii)
codes = step('Morton codes', surfels.morton_codes)
classes = step('normal classes', lambda: o.normal_classes(surfels.normals))
keys = step('sort keys', lambda: o.sort_keys(codes, classes, None))
order, sorted_keys = step('order (sort)', lambda: o._morton_order(keys))
boundary = step('boundary depths', lambda: o._boundary_depths(sorted_keys, o.MAX_DEPTH, 8))
tree = step('topology', lambda: o._Topology(boundary, 8, o.MAX_DEPTH))
position, normals_k, radius = step('columns in key order', lambda: surfels.columns(order))
sums = step('area sums', lambda: tree.reduce(
    tree.leaf_values(o._area_rows(normals_k, radius), np.add), np.add))
normal, _ = step('mean normals', lambda: o._mean_normals(sums))
leaf_normal = normal.take(tree.leaves, axis=0).T.take(tree.leaf_of_sorted, axis=1)
leaf_maxima = step('leaf maxima', lambda: tree.leaf_values(
    o._disc_maxima_rows(position, normals_k, radius, leaf_normal), np.maximum))
turn = step('turn angles', lambda: o._turn_angles(normal, tree.parent))
step('maxima up the tree', lambda: tree.reduce(leaf_maxima, np.maximum, turn))
parts = sum(steps.values())
step('stable argsort of the keys', lambda: np.argsort(keys, kind='stable'))
step('whole build', lambda: o.build_octree(positions, normals, radii, 8))
for name, ms in steps.items():
    print(f'{name:28s} {ms:7.2f} ms')
print(f'{"sum of the steps":28s} {parts:7.2f} ms')
