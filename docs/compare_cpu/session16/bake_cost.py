"""Warm cost of the bake's direct-light stage (the least of three bakes after one to
compile), per scene at its default settings, on this machine's device.
python bake_cost.py VARIANT SCENE..."""
import sys
import mitsuba as mi
mi.set_variant(sys.argv[1])
import mi_pcb

for path in sys.argv[2:]:
    scene = mi.load_file(path, res=64)
    mi_pcb.bake(scene)
    stages = [mi_pcb.bake(scene).timings for _ in range(3)]
    light = min(t['direct light'] for t in stages)
    total = min(sum(t.values()) for t in stages)
    print(f'{path}: direct light {1e3 * light:.1f} ms, bake {1e3 * total:.1f} ms', flush=True)
