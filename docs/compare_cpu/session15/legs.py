"""sunroom (this folder) at 96x96, 64 spp, box filter: pcb at its defaults, with a gather at
every pixel, and with 80 000 surfels, against a path reference; writes their images and
indirect light side by side (x3, x2 exposure).
python legs.py ROOT REFERENCE.exr OUT.png (the reference: `mi-pcb compare sunroom.xml
--res 96 --ref-spp 4096 --no-oidn -o DIR` writes DIR/images/sunroom_reference.exr)"""
import os, sys
sys.path.insert(0, sys.argv[1])
import mitsuba as mi, numpy as np
mi.set_variant('llvm_ad_rgb')
import mi_pcb  # noqa: F401
s = mi.load_file(os.path.join(os.path.dirname(os.path.abspath(__file__)), 'sunroom.xml'),
                 res=96, spp=64, rfilter='box')
ref = np.array(mi.Bitmap(sys.argv[2]))[..., :3]
outs = []
for extra in ({}, {'gather_spacing': 1}, {'surfels': 80000}):
    integ = mi.load_dict({'type': 'pcb', 'cache': '', 'aovs': 'indirect', **extra})
    img = np.array(mi.render(s, integrator=integ, spp=64))
    rgb = img[..., :3]
    print(extra, 'relMSE', float(np.mean((rgb - ref) ** 2 / (ref ** 2 + 0.01))), 'mean ratio',
          rgb.mean((0, 1)) / ref.mean((0, 1)), flush=True)
    outs.append(rgb)
    outs.append(img[..., 3:6] * 3)
im = np.concatenate([np.concatenate(outs[i::2], 1) for i in (0, 1)], 0)
mi.util.write_bitmap(sys.argv[3], (np.repeat(np.repeat(im, 3, 0), 3, 1) * 2).astype(np.float32))
