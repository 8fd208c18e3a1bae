import sys, numpy as np
sys.path.insert(0, '/work/main')
import mi_pcb, mitsuba as mi, drjit as dr
mi.set_variant('llvm_ad_rgb')
from mi_pcb.gather import gather, regather, index_rotation, GatherSettings
scene = mi.load_file('/work/main/scenes/bleeding_room.xml', res=16)
for n in map(int, sys.argv[1:]):
    host = mi_pcb.bake(scene, surfels=n)
    cloud = host.device()
    N = cloud.surfel_count
    lane = dr.arange(mi.UInt32, N)
    p, nn = cloud.positions, cloud.normals
    settings = GatherSettings()
    rot = index_rotation(lane)
    one = dr.full(mi.Color3f, 1.0, N)
    power = host.node_harmonics().power(one)
    g = gather(cloud, p, nn, settings, radiance=one, sh_power=power, record=True, rotation=rot)
    dr.eval(g.radiance, g.elements)
    rg = regather(cloud, nn, settings, g.elements, one, power, rotation=rot)
    a = g.radiance.numpy()[0] / np.pi; b = rg.numpy()[0] / np.pi; occ = g.occlusion.numpy()
    print(n, 'uniform-1 gather mean', a.mean(), 'min', a.min(), 'regather mean', b.mean(), 'min', b.min(), 'occlusion mean', occ.mean(), 'min', occ.min(), 'frac<0.99', (occ < 0.99).mean(), flush=True)
    el = g.elements.numpy().reshape(N, -1)
    back = el == 0xFFFFFFFE
    y = p.numpy()[1]
    print('   back-face pixels: share', back.mean(), 'receivers with any', back.any(1).mean(), 'floor receivers share', back[y < -0.99].mean(), flush=True)
    # by raster pixel: which pixels (distance from centre of the Nusselt disc ~ elevation)
    from mi_pcb.raster import make_raster
    cols = back.mean(0)
    top = np.argsort(cols)[-5:]
    print('   pixels most often back faces:', top, cols[top], flush=True)
