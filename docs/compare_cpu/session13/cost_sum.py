import sys, numpy as np
sys.path.insert(0, sys.argv[1])
import mi_pcb, mitsuba as mi, drjit as dr
mi.set_variant('llvm_ad_rgb')
res = int(sys.argv[2])
for name in sys.argv[3:]:
    scene = mi.load_file(f'/work/main/scenes/{name}.xml', res=res, rfilter='box')
    integ = mi.load_dict({'type': 'pcb', 'surfels': 20000, 'cache': '', 'aovs': 'cost'})
    img = np.array(mi.render(scene, integrator=integ, spp=1))
    cost = img[..., 3]; grid = np.median(cost[::4, ::4]); alone = cost > 4 * grid
    print(f'{name} {res}: gather loop steps {cost.sum():.4g} (per pixel {cost.mean():.0f}), pixels gathering alone {alone.mean():.3f}', flush=True)
