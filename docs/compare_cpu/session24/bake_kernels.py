"""Kernel launches per bake stage (all launches, and the JIT kernels among them) of a warm
bake of the Cornell box (20 000 surfels, llvm_ad_rgb), and with `dump OUT.npz SCENE...`
the baked clouds' arrays (host surfel arrays, device node and disc records, spreads,
harmonics) at res 16 and 8 000 surfels, to compare two trees' to the bit. Run with the
tree on PYTHONPATH.

    python docs/compare_cpu/session24/bake_kernels.py
    python docs/compare_cpu/session24/bake_kernels.py dump OUT.npz SCENE...
"""
import contextlib
import importlib
import os
import sys

import drjit as dr
import mitsuba as mi
import numpy as np

mi.set_variant('llvm_ad_rgb')
import mi_pcb  # noqa: E402,F401
from mi_pcb.scenes import cornell_box  # noqa: E402
from mi_pcb.timing import Stopwatch  # noqa: E402

bake = importlib.import_module('mi_pcb.bake')
ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', '..', '..')

if sys.argv[1:2] == ['dump']:
    out = {}
    for name in sys.argv[3:]:
        cloud = bake.bake(mi.load_file(os.path.join(ROOT, 'scenes', f'{name}.xml'), res=16),
                          surfels=8000)
        device = cloud.device()
        for key in ('nodes', 'discs', 'spread', 'centroid', 'sh_area', 'sh_power'):
            out[f'{name}/{key}'] = np.asarray(getattr(device, key))
        for key in ('positions', 'normals', 'radii', 'albedo', 'radiance', 'clip0', 'clip1',
                    'clip2'):
            out[f'{name}/{key}'] = np.asarray(getattr(cloud, key))
        out[f'{name}/order'] = cloud.octree.order
    np.savez(sys.argv[2], **out)
    sys.exit()

scene = cornell_box(64, 'box')
for _ in range(3):
    bake.bake(scene, surfels=20000)
stage, counts = Stopwatch.stage, []


@contextlib.contextmanager
def counted(self, name, sync_device=False):
    dr.kernel_history()
    with stage(self, name, sync_device):
        yield
    history = dr.kernel_history()
    counts.append((name, len(history), sum(k['type'] == dr.KernelType.JIT for k in history)))


Stopwatch.stage = counted
with dr.scoped_set_flag(dr.JitFlag.KernelHistory, True):
    bake.bake(scene, surfels=20000)
for name, launches, jit in counts:
    print(f'{name:14s} {launches:4d} launches, {jit:3d} JIT kernels')
print(f'{"bake":14s} {sum(c[1] for c in counts):4d} launches, '
      f'{sum(c[2] for c in counts):3d} JIT kernels')
