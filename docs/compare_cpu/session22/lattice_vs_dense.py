"""gather_lattice against every pixel gathering (gather_spacing 1), on one cloud and one
set of samples (2-core CPU, llvm_ad_rgb, 20 000 surfels, seed 0).

    python docs/compare_cpu/session22/lattice_vs_dense.py suite RES SCENE...
        the indirect AOV's relMSE at gather_spacing 4 and 8, lattice off and on (4 spp)
    python docs/compare_cpu/session22/lattice_vs_dense.py cornell RES
        the Cornell box (mi_pcb.bench's, max_depth -1, 1 spp) at gather_spacing 8: the
        widths of a warm render's JIT launches (the grid's gathers, then the own and
        lattice gathers), its wall time and the relMSE against every pixel gathering
"""
import os
import sys
import time

import mi_pcb  # noqa: F401  (registers the plugins)
import drjit as dr
import mitsuba as mi
import numpy as np

mi.set_variant('llvm_ad_rgb')
from mi_pcb.bench import cornell_box  # noqa: E402

ROOT = os.path.join(os.path.dirname(__file__), '..', '..', '..')


def indirect(scene, spp, **params):
    pcb = mi.load_dict({'type': 'pcb', 'surfels': 20000, 'aovs': 'indirect', **params})
    return np.array(mi.render(scene, integrator=pcb, spp=spp, seed=0))[..., -3:]


def relmse(image, ref):
    return np.mean((image - ref) ** 2) / np.mean(ref ** 2)


mode, res = sys.argv[1], int(sys.argv[2])
if mode == 'suite':
    for name in sys.argv[3:]:
        scene = mi.load_file(os.path.join(ROOT, 'scenes', f'{name}.xml'), res=res)
        ref = indirect(scene, 4, gather_spacing=1)
        print(f'{name:14s}' + ''.join(
            f' | s{spacing}{"L" if lattice else " "} '
            f'{relmse(indirect(scene, 4, gather_spacing=spacing, gather_lattice=lattice), ref):.3e}'
            for spacing in (4, 8) for lattice in (False, True)), flush=True)
else:
    scene = cornell_box(res)
    ref = indirect(scene, 1, gather_spacing=1, max_depth=-1)
    for lattice in (False, True):
        pcb = mi.load_dict({'type': 'pcb', 'surfels': 20000, 'max_depth': -1, 'aovs': 'indirect',
                            'gather_spacing': 8, 'gather_lattice': lattice})
        mi.render(scene, integrator=pcb, spp=1)
        dr.sync_thread()
        dr.set_flag(dr.JitFlag.KernelHistory, True)
        dr.kernel_history_clear()
        start = time.perf_counter()
        image = mi.render(scene, integrator=pcb, spp=1, seed=0)
        dr.eval(image)
        dr.sync_thread()
        wall = time.perf_counter() - start
        widths = [k['size'] for k in dr.kernel_history() if k['type'] == dr.KernelType.JIT]
        dr.set_flag(dr.JitFlag.KernelHistory, False)
        print(f'lattice {lattice}: wall {wall:.1f} s, JIT launch widths {widths}, relMSE '
              f'against every pixel gathering {relmse(np.array(image)[..., -3:], ref):.3e}',
              flush=True)
