import sys, numpy as np
sys.path.insert(0, '/work/main')
import mi_pcb, mitsuba as mi, drjit as dr
mi.set_variant('llvm_ad_rgb')
from mi_pcb.gather import gather, index_rotation, GatherSettings, raster_frame, device_raster
from mi_pcb.raycast import raycast_octree, NO_HIT
scene = mi.load_file('/work/main/scenes/bleeding_room.xml', res=16)
n = int(sys.argv[1])
host = mi_pcb.bake(scene, surfels=n)
cloud = host.device()
N = cloud.surfel_count
lane = dr.arange(mi.UInt32, N)
settings = GatherSettings()
rot = index_rotation(lane)
one = dr.full(mi.Color3f, 1.0, N)
power = host.node_harmonics().power(one)
g = gather(cloud, cloud.positions, cloud.normals, settings, radiance=one, sh_power=power, record=True, rotation=rot)
dr.eval(g.elements)
raster = device_raster(settings.raster_res); count = raster.count
el = g.elements.numpy().reshape(N, count)
rec, q = np.nonzero(el == 0xFFFFFFFF)
P = cloud.positions.numpy().T; Nn = cloud.normals.numpy().T
frame = raster_frame(dr.gather(mi.Vector3f, cloud.normals, mi.UInt32(rec)), dr.gather(mi.Float, rot, mi.UInt32(rec)))
k = dr.gather(mi.UInt32, raster.pixels, mi.UInt32(q))
d = frame.to_world(dr.gather(mi.Vector3f, raster.direction, k))
o = dr.gather(mi.Point3f, cloud.positions, mi.UInt32(rec))
t, hit, _ = raycast_octree(cloud, o, d, cloud.ray_tmin, dr.inf, settings.disc_scale, True, plane=frame.n)
hit = hit.numpy(); ok = hit != NO_HIT
print(n, 'NO_ELEMENT pixels', len(rec), 'of which the cast hits a disc', ok.sum())
h = hit[ok]; r = rec[ok]
dn = (d.numpy().T[ok] * Nn[h]).sum(1)
print('  back-face (d.n > 0):', (dn > 0).sum())
def where(i):
    x, y, z = P[i].T
    return np.select([y < -0.99, y > 0.985, x < -1.99, x > 1.99, z < -1.99, z > 1.99], ['floor', 'ceiling', 'left', 'right', 'back', 'front'], 'block/light')
import collections
print('  receivers:', collections.Counter(where(r)).most_common(6))
print('  hit discs:', collections.Counter(where(h)).most_common(6))
print('  hit disc normals (rounded):', collections.Counter(map(tuple, np.round(Nn[h], 2))).most_common(5))
print('  receiver normals:', collections.Counter(map(tuple, np.round(Nn[r], 2))).most_common(5))
print('  t of hits: median', np.median(t.numpy()[ok]), 'receiver radius median', np.median(cloud.radii.numpy()[r]))
