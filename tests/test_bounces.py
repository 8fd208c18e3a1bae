"""The surfel bounces' converged solution (max_depth -1) against many plain bounces."""

import os

import mitsuba as mi
import numpy as np

import mi_pcb
from mi_pcb.bounces import solve_bounces
from mi_pcb.gather import GatherSettings
from paths import SCENES

#: Plain bounces of the reference solution: the canyon's largest albedo is 0.75, so the
#: updates shrink at least that much a bounce and 0.75^60 leaves 3e-8 of them.
PLAIN_BOUNCES = 60


def test01_converged_bounces_wait_for_the_shaded_street(variants_ad_rgb):
    # scenes/canyon.xml: a sunlit field of 80 m square around a street in shade whose
    # walls trade light over many bounces. Measured over the whole cloud, the updates fell
    # below the tolerance after 7 bounces while the walls still gained light: their red
    # was 1.35-1.43 % short of 40 plain bounces. Now the bounces stop only when every
    # surfel's update is within the tolerance t of its own light; the updates left then
    # sum to at most t lambda / (1 - lambda) of it, lambda <= 0.75 (the largest albedo):
    # 3 t (or the tail adds them once the decay ratio is stable, to within its own
    # error). Bound: 3 t on each face's area-weighted mean (measured: within 2e-4, the
    # tail added at bounce 11). An area-weighted RMS of the relative updates, tried
    # first, would let the street, 2 % of the cloud's area, stop with updates of
    # t / sqrt(0.02) = 7 t.
    scene = mi.load_file(os.path.join(SCENES, 'canyon.xml'), res=8, spp=1)
    host = mi_pcb.bake(scene, surfels=5000, light_samples=4)
    tolerance = 1e-3
    converged = solve_bounces(host, GatherSettings(), -1, tolerance=tolerance)
    plain = solve_bounces(host, GatherSettings(), PLAIN_BOUNCES)
    assert converged.bounces < PLAIN_BOUNCES
    a = np.asarray(converged.radiance.numpy()).T
    b = np.asarray(plain.radiance.numpy()).T
    P, N, area = host.positions, host.normals, host.radii ** 2
    faces = {'street': (np.abs(P[:, 1]) < 1e-3) & (N[:, 1] > 0.9) & (np.abs(P[:, 0]) < 2),
             'red wall': (np.abs(P[:, 0] + 2) < 1e-3) & (N[:, 0] > 0.9),
             'white wall': (np.abs(P[:, 0] - 2) < 1e-3) & (N[:, 0] < -0.9)}
    for name, m in faces.items():
        assert m.sum() > 50, name
        w = area[m][:, None]
        error = (w * a[m]).sum(0) / (w * b[m]).sum(0) - 1
        assert np.all(np.abs(error) <= 3 * tolerance), (name, error)


def test02_a_new_decay_ratio_compiles_no_kernel(variants_ad_rgb):
    # A furnace of albedo 0.9, then one of 0.8: each converged solve ends with the
    # closed-form tail, at its own decay ratio. The ratio reaches the tail's kernels as
    # an input, never as a literal, so the second solve runs only kernels the first ran:
    # no kernel code of the second is new. (As literals the tail compiled three power
    # kernels on every solve on a GPU, whose float64 atomics make each ratio differ in its
    # last bits: 28 ms of a 64-ms solve on an H100; here the new albedo changes the ratio.
    # Their code, not cache misses: Dr.Jit's disk cache would hit a kernel of an earlier
    # run.)
    import drjit as dr
    import enclosure
    from kernels import kernel_code
    clouds = [mi_pcb.bake(enclosure.furnace({'type': 'diffuse', 'reflectance': rho}),
                          surfels=2000, light_samples=1) for rho in (0.9, 0.8)]
    hashes, solutions = [], []
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    try:
        for cloud in clouds:
            dr.kernel_history()
            solutions.append(solve_bounces(cloud, GatherSettings(), -1))
            dr.sync_thread()
            hashes.append({kernel_code(k) for k in dr.kernel_history()
                           if k['type'] == dr.KernelType.JIT})
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    first, second = solutions
    assert first.tail and second.tail
    assert abs(first.ratio[0] - second.ratio[0]) > 0.01
    assert len(hashes[1]) > 0 and hashes[1] <= hashes[0]
