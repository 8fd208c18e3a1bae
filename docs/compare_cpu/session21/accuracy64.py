"""pcb's bias on suite scenes at 64x64 (RES=n: n x n; 16 spp at seeds 0 and 1, the scene's
own settings) against a path reference of that size: reference_renders/<scene>_full_<n>.exr
where stored, else path at 4096 spp, rendered once and kept in $MI_PCB_REFS (default
/tmp/hl/refs). With GS=name=value,... the scene's gather settings are replaced
(max_solid_angle, max_spread_solid_angle, ...); with LATTICE=1 its integrator takes
gather_lattice. ROOT is the tree to import mi_pcb and tests/ from.

    [RES=256] [LATTICE=1] python docs/compare_cpu/session21/accuracy64.py ROOT SCENE...
"""
import os, sys, time
root = sys.argv[1]; sys.path.insert(0, root); sys.path.insert(0, os.path.join(root, 'tests'))
import mitsuba as mi, numpy as np
mi.set_variant('llvm_ad_rgb')
import mi_pcb
from mi_pcb.images import read_exr
from test_scenes import bias_and_noise, mean_bias_and_noise
res = int(os.environ.get('RES', '64'))
for name in sys.argv[2:]:
    stored = os.path.join(root, 'reference_renders', f'{name}_full_{res}.exr')
    xml = os.path.join(root, 'scenes', f'{name}.xml')
    if os.path.exists(stored):
        ref = np.asarray(read_exr(stored), np.float64); how = 'stored'
    else:
        folder = os.environ.get('MI_PCB_REFS', '/tmp/hl/refs')
        os.makedirs(folder, exist_ok=True)
        cache = os.path.join(folder, f'{name}_{res}_4096.npy')
        if not os.path.exists(cache):
            s = mi.load_file(xml, res=res)
            image = np.asarray(mi.render(s, integrator=mi.load_dict({'type': 'path', 'max_depth': -1}), spp=4096), np.float64)
            # Written whole or not at all: a half-written reference would be read next time.
            np.save(cache + '.part.npy', image)
            os.replace(cache + '.part.npy', cache)
        ref = np.load(cache); how = 'path 4096'
    scene = mi.load_file(xml, res=res)
    if os.environ.get('LATTICE'):
        scene.integrator().gather_lattice = True
    if os.environ.get('GS'):
        import dataclasses
        integ = scene.integrator()
        integ.gather_settings = dataclasses.replace(integ.gather_settings, **{k: float(v) for k, v in (a.split('=') for a in os.environ['GS'].split(','))})
        print(integ.gather_settings)
    t = time.time()
    a, b = (np.asarray(mi.render(scene, spp=16, seed=s), np.float64) for s in (0, 1))
    bias, noise = bias_and_noise(a, b, ref)
    ch, chn = mean_bias_and_noise(a, b, ref)
    print(f'{name} ({how}): squared bias {bias:.3e} +- {noise:.1e}; channel means {np.round(100*ch, 2)} % +- {np.round(100*chn, 2)}; {time.time()-t:.0f} s', flush=True)
