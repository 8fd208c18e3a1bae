import sys, time; sys.path.insert(0, __import__('os').path.join(__import__('os').path.dirname(__file__), '..', '..', '..', 'tests'))
import numpy as np, mitsuba as mi, drjit as dr
mi.set_variant('llvm_ad_rgb')
import mi_pcb
from mi_pcb.gather import GatherSettings, gather, point_rotation
from mi_pcb.scenes import cornell_box
scene = cornell_box(16)
cloud = mi_pcb.bake(scene, surfels=20000, light_samples=4)
from camera_hits import camera_hits  # noqa: E402  (tests/)
si = camera_hits(scene, 4096)
c = cloud.device()
for rep in range(3):
    t = time.perf_counter()
    g = gather(c, si.p, si.sh_frame.n, GatherSettings(), rotation=point_rotation(si.p))
    dr.eval(g.radiance, g.cost); dr.sync_thread()
    print(f'{time.perf_counter() - t:.3f} s, mean cost {g.cost.numpy().mean():.1f}, radiance mean', g.radiance.numpy().mean(axis=1))
