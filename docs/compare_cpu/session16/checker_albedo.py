"""A checkerboard floor (0.1 / 0.9, mean 0.5) of k x k checks over 2 m: the surfels' mean
albedo against 0.5, per check count and surfel count. python checker_albedo.py"""
import sys, numpy as np, mitsuba as mi
mi.set_variant('llvm_ad_rgb')
import mi_pcb
from mi_pcb.surfels import sample_surfels
from mi_pcb.settings import BakeSettings
from mi_pcb.direct_light import surfel_lighting
for checks in (4, 10, 20, 31, 40, 50, 64):
    scene = mi.load_dict({'type': 'scene',
        'floor': {'type': 'rectangle', 'bsdf': {'type': 'diffuse', 'reflectance': {
            'type': 'checkerboard', 'color0': 0.1, 'color1': 0.9,
            'to_uv': mi.ScalarTransform4f().scale([checks, checks, 1])}}},
        'sun': {'type': 'directional', 'direction': [0, 0, -1], 'irradiance': 1.0}})
    row = []
    for count in (1000, 2000, 4000):
        pl = sample_surfels(scene, BakeSettings(surfels=count))
        L = surfel_lighting(scene, pl, 16)
        a = np.array(L.albedo)[0]
        row.append(f'{count}: {100 * (a.mean() / 0.5 - 1):+.1f} %')
    print(f'checks {checks}x{checks} ({2 / checks * 100:.1f} cm):', ', '.join(row), flush=True)
