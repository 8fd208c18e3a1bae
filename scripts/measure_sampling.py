"""Timings of surfel placement and of the host octree build (2-core CPU, llvm_ad_rgb).

    MI_PCB_CACHE= .venv/bin/python scripts/measure_sampling.py [area|camera|octree]...

area:   area-mode sampling of a scene of 71 shapes (rectangles, cubes, spheres), cold,
        then warm: the same scene again and a fresh load of it; kernel launches and
        kernels not in Dr.Jit's memory of a warm run, and of a new scene of 50 shapes.
camera: camera-mode sampling of scenes/large_scene.xml at 200 000 surfels, warm.
octree: build_octree (as the bake calls it) against one stable np.argsort of its Morton
        keys, at 2e5 and 1e6 surfels of the Cornell box, in the sampler's order and
        shuffled.
"""

import os
import sys
import time

import mi_pcb
import drjit as dr
import mitsuba as mi
import numpy as np

from mi_pcb.settings import BakeSettings
from mi_pcb.surfels import sample_surfels

mi.set_variant('llvm_ad_rgb')
ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..')


def many_shapes(count=71):
    T = mi.ScalarTransform4f
    d = {'type': 'scene'}
    for i in range(count):
        at = [i % 9 * 1.5, i // 9 * 1.5, 0.0]
        kind = ('rectangle', 'cube', 'sphere')[i % 3]
        d[f's{i}'] = {'type': kind, 'to_world': T().translate(at).scale(0.4 + 0.01 * i),
                      'bsdf': {'type': 'diffuse', 'reflectance': 0.1 + 0.01 * i}}
    return d


def timed(f, repeat=3):
    best = np.inf
    for _ in range(repeat):
        start = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - start)
    return best


def area():
    def kernels(f):
        """Kernel launches of f() and how many of its kernels missed Dr.Jit's in-memory
        cache (compiled, or loaded from its disk cache)."""
        dr.set_flag(dr.JitFlag.KernelHistory, True)
        dr.kernel_history()
        f()
        history = dr.kernel_history()
        dr.set_flag(dr.JitFlag.KernelHistory, False)
        return len(history), sum(1 for k in history
                                 if k['type'] == dr.KernelType.JIT and not k['cache_hit'])

    settings = BakeSettings(surfels=200_000)
    scene = mi.load_dict(many_shapes())
    start = time.perf_counter()
    sample_surfels(scene, settings)
    print(f'area, 71 shapes, 200k surfels: cold {time.perf_counter() - start:.3f} s, '
          f'same scene {timed(lambda: sample_surfels(scene, settings)):.3f} s, '
          f'fresh load {timed(lambda: sample_surfels(mi.load_dict(many_shapes()), settings)) :.3f} s '
          f'(load included; load alone {timed(lambda: mi.load_dict(many_shapes())):.3f} s)')
    # Warm: the same scene again, then a scene of another number of shapes, never sampled.
    for label, load in (('same scene', lambda: scene),
                        ('50 shapes, new', lambda: mi.load_dict(many_shapes(50)))):
        sampled = load()
        start = time.perf_counter()
        launches, new = kernels(lambda: sample_surfels(sampled, settings))
        print(f'  warm, {label}: {time.perf_counter() - start:.3f} s, {launches} kernel launches, '
              f'{new} kernels not in memory')


def camera():
    settings = BakeSettings(surfels=200_000, surfel_mode='camera')
    scene = mi.load_file(os.path.join(ROOT, 'scenes', 'large_scene.xml'), res=64)
    start = time.perf_counter()
    s = sample_surfels(scene, settings)
    cold = time.perf_counter() - start
    print(f'camera, large_scene, 200k surfels: {len(s)} placed, cold {cold:.2f} s, '
          f'warm {timed(lambda: sample_surfels(scene, settings), 2):.2f} s')


def octree():
    from mi_pcb.octree import build_octree, morton_codes
    scene = mi.load_file(os.path.join(ROOT, 'scenes', 'cornell_box.xml'), res=8)
    rng = np.random.default_rng(0)
    for n in (200_000, 1_000_000):
        s = sample_surfels(scene, BakeSettings(surfels=n))
        p = np.ascontiguousarray(s.p.numpy().T, np.float32)
        nrm = np.ascontiguousarray(s.n.numpy().T, np.float32)
        r = np.sqrt(np.asarray(s.area.numpy(), np.float32) / np.pi)
        # The sampler's order (what the bake passes; its lattice gives the keys long
        # sorted runs) and the same surfels shuffled (scattered keys).
        for label, order in (('sampler order', np.arange(len(r))),
                             ('shuffled', rng.permutation(len(r)))):
            cloud = p[order], nrm[order], r[order]
            lo = cloud[0].min(axis=0).astype(np.float64)
            extent = float((cloud[0].max(axis=0) - lo).max()) * (1 + 1e-6)
            codes = morton_codes(cloud[0], lo, extent)
            # Alternately, so that a slow spell of the shared host slows both.
            sort, build = np.inf, np.inf
            for _ in range(9):
                sort = min(sort, timed(lambda: np.argsort(codes, kind='stable'), 1))
                build = min(build, timed(lambda: build_octree(*cloud, 8), 1))
            print(f'octree {len(r)} surfels, {label}: build {build * 1e3:.1f} ms, stable '
                  f'argsort of the keys {sort * 1e3:.1f} ms, ratio {build / sort:.2f}')


if __name__ == '__main__':
    for what in sys.argv[1:] or ['area', 'camera', 'octree']:
        globals()[what]()
