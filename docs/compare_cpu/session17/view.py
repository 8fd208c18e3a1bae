import sys, numpy as np, mitsuba as mi
import os, sys
ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), '..', '..', '..'))
mi.set_variant('scalar_rgb')
name = sys.argv[1]
a = np.asarray(mi.Bitmap(name + '_pcb.exr')); b = np.asarray(mi.Bitmap(name + '_ref.exr'))
err = (a.mean(-1) - b.mean(-1)) / (b.mean(-1) + 0.02)
e = np.zeros(a.shape); e[..., 0] = np.clip(err * 5, 0, 1); e[..., 2] = np.clip(-err * 5, 0, 1)
tm = lambda x: np.clip(x / (1 + x), 0, 1) ** (1/2.2)
img = np.concatenate([tm(a), tm(b), e], 1)
img = np.kron(img, np.ones((4, 4, 1)))
mi.util.write_bitmap(name + '_cmp.png', img.astype(np.float32), write_async=False)
