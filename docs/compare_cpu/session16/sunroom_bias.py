"""scenes/sunroom.xml at its defaults (64x64, pcb at 20 000 surfels) against its stored
16384-spp path reference: the squared-bias part of relMSE and each channel's mean bias
from two renders of independent camera samples (seeds 0 and 1), as test_scenes does, and
the mean over the image's top quarter (ceiling and wall: lit by the sun patch's bounce).
python sunroom_bias.py ROOT SPP"""
import os, sys
ROOT = sys.argv[1]
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, 'tests'))
import mitsuba as mi, numpy as np
mi.set_variant('llvm_ad_rgb')
import mi_pcb  # noqa: F401
from mi_pcb.images import read_exr
from test_scenes import bias_and_noise, mean_bias_and_noise

spp = int(sys.argv[2])
ref = np.asarray(read_exr(os.path.join(ROOT, 'reference_renders', 'sunroom_full_64.exr')),
                 np.float64)
scene = mi.load_file(os.path.join(ROOT, 'scenes', 'sunroom.xml'))
first, second = (np.asarray(mi.render(scene, spp=spp, seed=seed), np.float64)
                 for seed in (0, 1))
bias, noise = bias_and_noise(first, second, ref)
channel, channel_noise = mean_bias_and_noise(first, second, ref)
top = (first + second)[:16].mean(axis=(0, 1)) / (2 * ref[:16].mean(axis=(0, 1))) - 1
print(f'{ROOT}: squared bias {bias:.3e} +- {noise:.1e}; channel mean bias',
      np.round(100 * channel, 2), '% +-', np.round(100 * channel_noise, 2),
      '%; top quarter', np.round(100 * top, 2), '%')
