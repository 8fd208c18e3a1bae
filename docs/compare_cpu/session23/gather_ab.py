"""Gathers of one tree's mi_pcb, to set against another's: at 4 096 camera hits and at
every 5th surfel (recorded) of each scene (res 32, 20 000 surfels, 4 light samples), the
light, loop steps and recorded elements saved to OUT.npz. Run it with each tree first on
PYTHONPATH, then compare the two files array by array.

    PYTHONPATH=TREE python docs/compare_cpu/session23/gather_ab.py OUT.npz SCENE...
"""
import importlib
import os
import sys

import mitsuba as mi
import numpy as np

mi.set_variant('llvm_ad_rgb')
import drjit as dr  # noqa: E402
import mi_pcb  # noqa: E402,F401
from mi_pcb.gather import GatherSettings, gather, index_rotation  # noqa: E402

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), '..', '..', '..')
sys.path.insert(0, os.path.join(ROOT, 'tests'))
from camera_hits import camera_hits  # noqa: E402

bake = importlib.import_module('mi_pcb.bake')
out = {}
for name in sys.argv[2:]:
    scene = mi.load_file(os.path.join(ROOT, 'scenes', f'{name}.xml'), res=32)
    cloud = bake.bake(scene, surfels=20000, light_samples=4).device()
    si = camera_hits(scene, 4096)
    surfels = dr.arange(mi.UInt32, 0, cloud.surfel_count, 5)
    cases = {'camera': (si.p, si.sh_frame.n, None, False),
             'surfels': (dr.gather(mi.Point3f, cloud.positions, surfels),
                         dr.gather(mi.Vector3f, cloud.normals, surfels),
                         index_rotation(surfels), True)}
    for case, (p, n, rotation, record) in cases.items():
        result = gather(cloud, p, n, GatherSettings(), rotation=rotation, record=record,
                        active=dr.isfinite(p.x))
        dr.eval(result.radiance, result.cost)
        out[f'{name}/{case}/radiance'] = result.radiance.numpy()
        out[f'{name}/{case}/cost'] = result.cost.numpy()
        if record:
            out[f'{name}/{case}/elements'] = result.elements.numpy()
np.savez(sys.argv[1], **out)
