"""thin_blind's gathers at 1 000 of its surfels against the exact cast per pixel (the same
rays as reference_gather; their sums agree), with the bounce solution's light and the
walk the bounces make (the cut reading the direct light's spread), by region; and the
light the gather's pixels show beyond the exact cast's, split by what the gather showed:
a node's cap, a core seen from behind (recorded as nothing), another surfel.

    python docs/compare_cpu/session21/thin_blind_gather.py [POINTS]
"""
import os, sys
import numpy as np, mitsuba as mi, drjit as dr
mi.set_variant('llvm_ad_rgb')
import mi_pcb  # noqa: F401
from mi_pcb.gather import (NO_ELEMENT, device_raster, element_radiance, gather, is_cap,
                           pixel_sample, point_rotation, raster_frame, raster_jitter,
                           reference_gather)
from mi_pcb.raycast import NO_HIT, raycast_octree

root = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..', '..'))
scene = mi.load_file(os.path.join(root, 'scenes', 'thin_blind.xml'), res=16)
integ = scene.integrator()
mi.render(scene, spp=1)
dev, sol, st = integ.cloud().device(), integ.bounce_solution(), integ.gather_settings
count = int(sys.argv[1]) if len(sys.argv) > 1 else 1000
pick = np.random.default_rng(0).choice(dev.positions.numpy().shape[1], count, replace=False)
P, N = dev.positions.numpy()[:, pick], dev.normals.numpy()[:, pick]
p, n = mi.Point3f(P + 1e-4 * N), mi.Vector3f(N)
rotation = point_rotation(p)
frame, jitter = raster_frame(n, rotation), raster_jitter(rotation)
raster = device_raster(st.raster_res)
spread = integ.cloud().node_harmonics().light_spread(dev.radiance)
g = gather(dev, p, n, st, radiance=sol.radiance, sh_power=sol.sh_power, rotation=rotation,
           light_spread=spread, record=True)
seen = g.elements.numpy().reshape(count, -1)
shown, exact, exact_el, weights = [], [], [], []
for q in range(raster.count):
    k = dr.gather(mi.UInt32, raster.pixels, mi.UInt32(q))
    local, w = pixel_sample(raster, k, jitter)
    d = frame.to_world(local)
    _, hit, _ = raycast_octree(dev, p, d, dev.ray_tmin, dr.inf, st.disc_scale, True,
                               plane=frame.n)
    some = hit != NO_HIT
    hit = dr.select(some & (dr.dot(dr.gather(mi.Vector3f, dev.normals, hit, some), d) < 0),
                    hit, NO_ELEMENT)
    for el, out in ((hit, exact), (mi.UInt32(seen[:, q].astype(np.uint32)), shown)):
        L = element_radiance(dev, sol.radiance, sol.sh_power, el, -d, el != NO_ELEMENT)
        out.append((dr.select(el != NO_ELEMENT, L, 0.0) * w).numpy())
    exact_el.append(hit.numpy()); weights.append(w.numpy())
scale = np.pi / np.array(weights).sum(0)          # as the gather's jittered pixels
shown, exact = (np.stack(a, -1) * scale[None, :, None] for a in (shown, exact))
exact_el = np.array(exact_el).T
ref = reference_gather(dev, p, n, st, radiance=sol.radiance, rotation=rotation).radiance.numpy()
gat = g.radiance.numpy()
print('mean gather', np.round(gat.mean(1), 4), 'exact cast', np.round(exact.sum(-1).mean(1), 4),
      'reference_gather', np.round(ref.mean(1), 4), 'cost', round(float(g.cost.numpy().mean())))
z, x, y = P[2], P[0], P[1]
region = np.where((z > -0.999) & (z < -0.9) & (np.abs(x) < 0.51) & (np.abs(y) < 0.65), 'slats',
                  np.where(z < -0.99, 'window wall', np.where(y < -0.99, 'floor',
                           np.where(y > 0.99, 'ceiling', 'walls'))))
cap = is_cap(seen)
differs = ~cap & (seen != exact_el)
kinds = [('caps', cap), ('back cores', differs & (seen == NO_ELEMENT)),
         ('other surfels', differs & (seen != NO_ELEMENT))]
for name in np.unique(region):
    m = region == name
    base = ref[:, m].sum(1)
    parts = '; '.join(f'{k} {np.round(100 * ((shown - exact) * s[None])[:, m].sum((1, 2)) / base, 2)}'
                      for k, s in kinds)
    print(f'{name:12s} {m.sum():4d}: gather / reference_gather - 1 '
          f'{np.round(100 * (gat[:, m].sum(1) / base - 1), 2)} %; of which {parts} %')
