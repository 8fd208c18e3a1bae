import sys, numpy as np
sys.path.insert(0, '/work/main')
import mi_pcb, mitsuba as mi, drjit as dr
mi.set_variant('llvm_ad_rgb')
name, res = sys.argv[1], int(sys.argv[2])
scene = mi.load_file(f'/work/main/scenes/{name}.xml', res=res, rfilter='box')
import json; extra = json.loads(sys.argv[3]) if len(sys.argv) > 3 else {}
suffix = sys.argv[4] if len(sys.argv) > 4 else ''
integ = mi.load_dict(dict({'type': 'pcb', 'surfels': 20000, 'cache': '', 'aovs': 'cost'}, **extra))
img = np.array(mi.render(scene, integrator=integ, spp=1))
cost = img[..., 3]; grid = np.median(cost[::4, ::4]); alone = cost > 4 * grid
rgb = np.clip(img[..., :3], 0, 1) ** (1/2.2)
out = rgb * 0.6; out[alone] = [1, 0, 0]
from PIL import Image
Image.fromarray((np.clip(out, 0, 1) * 255).astype(np.uint8)).resize((512, 512), Image.NEAREST).save(f'/tmp/alone_{name}_{res}{suffix}.png')
print(alone.mean())
