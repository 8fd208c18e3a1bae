"""The hidden-light room's gather at points of its right half (floor, right wall, ceiling)
against reference_gather (every pixel cast against every disc: no clusters), at
max_solid_angle 0.03 (the default) and 0.003, with the same surfel light.
Run make_hidden_light.py first.

    python docs/compare_cpu/session20/hidden_light_gather.py
"""
import os
import numpy as np, mitsuba as mi, drjit as dr, dataclasses
mi.set_variant('llvm_ad_rgb')
import mi_pcb
from mi_pcb.gather import gather, reference_gather
scene = mi.load_file(os.path.join(os.path.dirname(os.path.abspath(__file__)), 'hidden_light.xml'), res=32, surf=5000)
integ = scene.integrator()
mi.render(scene, spp=1)
dev = integ.cloud().device(); sol = integ.bounce_solution()
pts = [(1.0, -0.999, z) for z in (-1.5, -0.5, 0.5, 1.5)] + [(0.2, -0.999, 0.0), (1.999, 0.0, 0.0), (0.5, 0.999, 0.0)]
nrm = [(0, 1, 0)] * 5 + [(-1, 0, 0), (0, -1, 0)]
p = mi.Point3f(np.array(pts).T); n = mi.Vector3f(np.array(nrm, float).T)
for msa in (0.03, 0.003):
    st = dataclasses.replace(integ.gather_settings, max_solid_angle=msa)
    g = np.array(gather(dev, p, n, st, radiance=sol.radiance, sh_power=sol.sh_power).radiance).T
    print('msa', msa, 'gather', np.round(g[:, 0], 4))
r = np.array(reference_gather(dev, p, n, integ.gather_settings, radiance=sol.radiance).radiance).T
print('reference      ', np.round(r[:, 0], 4))
