import sys, os, numpy as np, time
import mi_pcb, mitsuba as mi
mi.set_variant('llvm_ad_rgb')
from mi_pcb.compare import reference_path
from mi_pcb.images import read_exr
from mi_pcb.metrics import relmse
N = int(sys.argv[1])
for name in sys.argv[2:]:
    for md in (3, -1):
        ref = read_exr(reference_path('/work/main/reference_renders', name, md, 256))
        scene = mi.load_file(f'/work/main/scenes/{name}.xml', res=256, max_depth=md, surfels=N)
        t = time.time(); img = np.array(mi.render(scene, spp=64)); t = time.time() - t
        bias = img.mean(axis=(0, 1)) / ref.mean(axis=(0, 1)) - 1
        print(f'{N} {name:<14} {md:>3} {relmse(img, ref):.2e} {100*bias[np.argmax(np.abs(bias))]:+.2f}% {t:.1f}s', flush=True)
