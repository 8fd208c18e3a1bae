import sys; sys.path.insert(0, sys.argv[1])
import mitsuba as mi, numpy as np; mi.set_variant('llvm_ad_rgb'); import mi_pcb
res = 96
s = mi.load_file('/tmp/probe/sunroom.xml', res=res, spp=64, rfilter='box')
ref = np.array(mi.Bitmap('/tmp/probe/cmp96/images/sunroom_reference.exr'))[..., :3]
outs = []
for extra in ({}, {'gather_spacing': 1}, {'surfels': 80000}):
    integ = mi.load_dict({'type': 'pcb', 'cache': '/tmp/probe/cache', 'aovs': 'indirect', **extra})
    img = np.array(mi.render(s, integrator=integ, spp=64))
    rgb = img[..., :3]
    print(extra, 'relMSE', float(np.mean((rgb - ref) ** 2 / (ref ** 2 + 0.01))), 'mean ratio', rgb.mean((0, 1)) / ref.mean((0, 1)), flush=True)
    outs.append(rgb); outs.append(img[..., 3:6] * 3)
im = np.concatenate([np.concatenate(outs[i::2], 1) for i in (0, 1)], 0)
mi.util.write_bitmap(sys.argv[2], (np.repeat(np.repeat(im, 3, 0), 3, 1) * 2).astype(np.float32))
