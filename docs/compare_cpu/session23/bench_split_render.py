"""``mi_pcb.bench`` with the render's gathers split per normal class too (gather's
`split`, which the bounce solve alone uses): the same arguments as ``python -m
mi_pcb.bench``.

    python docs/compare_cpu/session23/bench_split_render.py pcb -m cuda_ad_rgb --res 2000 ...
"""
import functools
import sys

import mi_pcb.gather
from mi_pcb import bench

# Before the variant is set, so before the plugin imports gather.
mi_pcb.gather.gather = functools.partial(mi_pcb.gather.gather, split=True)
bench.main(sys.argv[1:])
