# The floor's (and ceiling's, panel's) area-weighted outgoing radiance in bleeding_room after the
# bounces: python bounce_probe2.py SURFELS... (ROOT: the checkout, default /work/main)
import sys, numpy as np
import os; sys.path.insert(0, os.environ.get('ROOT', '/work/main'))
import mi_pcb, mitsuba as mi, drjit as dr
mi.set_variant('llvm_ad_rgb')
scene = mi.load_file('/work/main/scenes/bleeding_room.xml', res=16)
for n in map(int, sys.argv[1:]):
    integ = mi.load_dict({'type': 'pcb', 'cache': '', 'max_depth': -1, 'surfels': n, **({} if len(sys.argv) < 0 else {})})
    mi.render(scene, integrator=integ, spp=1)
    cloud, sol = integ.solution
    host = cloud if hasattr(cloud, 'positions') else None
    L = np.array(sol.radiance).T if not hasattr(sol.radiance, 'numpy') else sol.radiance.numpy().T
    # host arrays: positions, radii in octree order?
    pc = integ.clouds.get(scene) if hasattr(integ, 'clouds') else None
    dev = cloud.device() if hasattr(cloud, 'device') else cloud
    pos = dev.positions.numpy().T; r = dev.radii.numpy()
    a = r * r
    y = pos[:, 1]
    off = (pos[:, 0] - 0.6) ** 2 + (pos[:, 2] + 0.8) ** 2 > 0.36
    above = (np.abs(pos[:, 0] + 0.5) < 0.38) & (np.abs(pos[:, 2] + 0.5) < 0.38)
    for label, m in (('floor off the block', (y < -0.99) & off), ('ceiling above the panel', (y > 0.995) & above), ('panel', (y > 0.985) & (y < 0.995) & above), ('ceiling elsewhere', (y > 0.995) & ~above)):
        print(n, label, 'area-weighted mean radiance', np.round((L[m] * a[m, None]).sum(0) / a[m].sum(), 5), 'bounces', sol.bounces, 'tail', sol.tail, flush=True)
