"""Warm bake stage times (best of 3 after one cold bake) of suite scenes at their own
surfel counts: python bake_time.py SCENE... (ROOT selects the code's checkout)."""
import os, sys
sys.path.insert(0, os.environ.get('ROOT', '/work/main'))
import mitsuba as mi
mi.set_variant('llvm_ad_rgb')
import mi_pcb
for name in sys.argv[1:]:
    scene = mi.load_file(f'/work/main/scenes/{name}.xml', res=16)
    settings = scene.integrator().bake_settings
    mi_pcb.bake(scene, settings)
    runs = [mi_pcb.bake(scene, settings).timings for _ in range(3)]
    best = {stage: min(r[stage] for r in runs) for stage in runs[0]}
    print(f'{name:14s} ' + ', '.join(f'{k} {1e3 * v:.0f} ms' for k, v in best.items()), flush=True)
