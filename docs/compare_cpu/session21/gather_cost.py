"""The gather's cost at cut settings: 4 096 gathers at camera hits of the Cornell box's
20 000-surfel cloud (2-core CPU: llvm_ad_rgb), best of the last two of three warm runs,
and the mean loop steps a gather takes. Each argument is one setting,
max_solid_angle[,max_spread_solid_angle]. From the repository root:

    python docs/compare_cpu/session21/gather_cost.py 0.03,0.0005 0.03,12 0.003
"""
import sys, time, os; sys.path.insert(0, 'tests')
import numpy as np, mitsuba as mi, drjit as dr
mi.set_variant('llvm_ad_rgb')
import mi_pcb, inspect
from mi_pcb.gather import GatherSettings, gather, point_rotation
from mi_pcb.scenes import cornell_box
scene = cornell_box(16)
cloud = mi_pcb.bake(scene, surfels=20000, light_samples=4)
from camera_hits import camera_hits  # noqa: E402  (tests/)
si = camera_hits(scene, 4096)
c = cloud.device()
new = 'light_spread' in inspect.signature(gather).parameters
spread = None
if new:
    from mi_pcb.node_harmonics import node_light_spread
    spread = node_light_spread(c.radiance, c.radii, c.start, c.count)
for arg in sys.argv[1:]:
    msa, _, mss = arg.partition(',')
    kw = dict(max_solid_angle=float(msa))
    if mss: kw['max_spread_solid_angle'] = float(mss)
    extra = dict(light_spread=spread) if new else {}
    ts = []
    for rep in range(3):
        t = time.perf_counter()
        g = gather(c, si.p, si.sh_frame.n, GatherSettings(**kw), rotation=point_rotation(si.p), **extra)
        dr.eval(g.radiance, g.cost); dr.sync_thread()
        ts.append(time.perf_counter() - t)
    print(f'{arg}: best {1000*min(ts[1:]):.0f} ms (runs {[round(1000*x) for x in ts]}), mean cost {g.cost.numpy().mean():.1f}, radiance mean', np.round(g.radiance.numpy().mean(axis=1), 5))
