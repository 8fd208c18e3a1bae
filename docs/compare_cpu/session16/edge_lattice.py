"""Floor quad 2x2 (mesh), sun straight down, an occluder whose edge crosses the floor at
angle `ang`: captured lit area of the floor surfels' direct light against the exact one.
Run from the repository root: python edge_lattice.py [LIGHT_SAMPLES] (default 16)."""
import sys, numpy as np, mitsuba as mi, drjit as dr
mi.set_variant('llvm_ad_rgb')
sys.path.insert(0, 'tests')  # run from the repository root
from meshes import triangle_mesh
from mi_pcb.surfels import sample_surfels
from mi_pcb.settings import BakeSettings
from mi_pcb.direct_light import surfel_lighting

def scene(ang, x0):
    floor = triangle_mesh([[-1, 0, -1], [1, 0, -1], [1, 0, 1], [-1, 0, 1]], [[0, 2, 1], [0, 3, 2]])
    c, s = np.cos(ang), np.sin(ang)
    # occluder: half-plane x' < x0 in a frame rotated by ang about y, at height 1
    pts = np.array([[-4, -4], [x0, -4], [x0, 4], [-4, 4]], float)
    rot = np.array([[c, -s], [s, c]])
    q = pts @ rot.T
    occ = triangle_mesh([[q[i, 0], 1, q[i, 1]] for i in range(4)], [[0, 1, 2], [0, 2, 3]])
    return mi.load_dict({'type': 'scene',
        'floor': floor, 'occ': occ,
        'sun': {'type': 'directional', 'direction': [0, -1, 0], 'irradiance': 1.0}}), c, s

def exact(ang, x0, n=4000):
    # lit: rotated x' = c x + s z >= x0 over the floor square (Monte Carlo-free: grid)
    g = (np.arange(n) + 0.5) / n * 2 - 1
    X, Z = np.meshgrid(g, g)
    c, s = np.cos(ang), np.sin(ang)
    return ((c * X + s * Z) >= x0).mean() * 4

for ang, x0 in [(0.0, 0.1), (0.3, 0.05)]:
    sc, c, s = scene(ang, x0)
    # Make sure occluder's own orientation doesn't matter: floor surfels only
    ex = exact(ang, x0)
    errs = []
    for count in range(600, 1500, 50):
        pl = sample_surfels(sc, BakeSettings(surfels=count))
        light = surfel_lighting(sc, pl, int(sys.argv[1]) if len(sys.argv) > 1 else 16)
        p = np.array(pl.p).T; n = np.array(pl.n).T; a = np.array(pl.area)
        E = np.array(light.radiance).T[:, 0] * np.pi / np.maximum(np.array(light.albedo).T[:, 0], 1e-9)
        fl = (np.abs(p[:, 1]) < 1e-4) & (n[:, 1] > 0.5)
        area = (E[fl] * a[fl]).sum()
        errs.append(area / ex - 1)
        print(f'ang {ang} count {count}: floor {fl.sum()} lit area {area:.4f} exact {ex:.4f} err {100*(area/ex-1):+.2f} %', flush=True)
    print('max |err|', 100 * np.max(np.abs(errs)), 'rms', 100 * np.sqrt(np.mean(np.square(errs))))
