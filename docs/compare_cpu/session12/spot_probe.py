import sys, os, numpy as np
import mi_pcb, mitsuba as mi, drjit as dr
mi.set_variant('llvm_ad_rgb')
T = mi.ScalarTransform4f
def scene(turn):
    d = mi.cornell_box()
    R = T().rotate([0, 1, 0], turn)
    for k, v in d.items():
        if isinstance(v, dict) and 'to_world' in v:
            v['to_world'] = R @ v['to_world']
    d['sensor']['film']['width'] = d['sensor']['film']['height'] = 64
    d['sensor']['film']['rfilter'] = {'type': 'box'}
    del d['light']
    o = np.array([0, 0.95, 0.0]); t = o + np.array([-0.5, -1, 0.6])
    d['spot'] = {'type': 'spot', 'to_world': R @ T().look_at(origin=o.tolist(), target=t.tolist(), up=[0, 0, 1]),
                 'cutoff_angle': 35.0, 'beam_width': 25.0, 'intensity': {'type': 'rgb', 'value': [4.0, 3.2, 2.0]}}
    return mi.load_dict(d)
tag = sys.argv[1]
for turn in (0, 40):
    sc = scene(turn)
    ref_file = f'/tmp/spot/ref_{turn}.npy'
    if not os.path.exists(ref_file):
        path = mi.load_dict({'type': 'path', 'max_depth': 3})
        ref = np.mean([np.array(mi.render(sc, integrator=path, spp=1024, seed=s)) for s in range(4)], axis=0)
        np.save(ref_file, ref)
    ref = np.load(ref_file)
    pcb = mi.load_dict({'type': 'pcb', 'max_depth': 3, 'surfels': 30000, 'cache': ''})
    img = np.array(mi.render(sc, integrator=pcb, spp=64))
    rel = np.mean((img - ref) ** 2 / (ref ** 2 + 0.01))
    means = (img.mean(axis=(0, 1)) / ref.mean(axis=(0, 1)) - 1) * 100
    print(tag, f'turn {turn}: relMSE {rel:.3e}, means ' + ' / '.join(f'{m:+.2f}' for m in means) + ' %', flush=True)
