"""Per suite scene at its own surfel count: surfels placed, hidden (left out), and how
many of those kept are in each layer (covers of their own facing over them)."""
import glob, os, sys
sys.path.insert(0, os.environ.get('ROOT', '/work/main'))
import mitsuba as mi, drjit as dr, numpy as np
mi.set_variant('llvm_ad_rgb')
import mi_pcb
from mi_pcb.settings import BakeSettings
from mi_pcb.solids import hidden_surfels
from mi_pcb.surfels import sample_surfels
for path in sorted(glob.glob('/work/main/scenes/*.xml')):
    scene = mi.load_file(path, res=16)
    count = scene.integrator().bake_settings.surfels
    for n in ([count] if len(sys.argv) < 2 else map(int, sys.argv[1:])):
        placement = sample_surfels(scene, BakeSettings(surfels=n))
        hidden, layers = hidden_surfels(scene, placement)
        kept = layers.numpy()[~hidden.numpy()]
        counts = ', '.join(f'{k}: {c}' for k, c in enumerate(np.bincount(kept)) if c)
        print(f'{os.path.basename(path):20s} {n:7d} surfels: hidden {dr.count(hidden)[0]:6d}, '
              f'kept by layer {counts}', flush=True)
