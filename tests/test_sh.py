"""Order-2 spherical harmonics: closed forms and brute-force projection."""

import math

import mitsuba as mi
import numpy as np
import pytest

from mi_pcb.node_harmonics import NodeHarmonics
from mi_pcb.point_cloud import node_ranges
from mi_pcb.octree import build_octree
from mi_pcb.sh import clamped_cosine_sh, sh_basis, sh_eval


def sphere_quadrature(n_theta=256, n_phi=512):
    """Directions and weights: Gauss-Legendre in cos(theta), midpoint in phi."""
    z, wz = np.polynomial.legendre.leggauss(n_theta)
    phi = (np.arange(n_phi) + 0.5) * (2 * np.pi / n_phi)
    z, phi = np.meshgrid(z, phi, indexing='ij')
    s = np.sqrt(1 - z * z)
    w = np.repeat(wz[:, None], n_phi, axis=1) * (2 * np.pi / n_phi)
    return (s * np.cos(phi)).ravel(), (s * np.sin(phi)).ravel(), z.ravel(), w.ravel()


def project(f, quad):
    x, y, z, w = quad
    values = f(x, y, z)
    return np.array([np.sum(values * b * w) for b in sh_basis(x, y, z)])


def test01_basis_is_orthonormal():
    x, y, z, w = quad = sphere_quadrature(32, 64)
    basis = np.array(sh_basis(x, y, z))
    gram = (basis * w) @ basis.T
    assert np.allclose(gram, np.eye(9), atol=1e-10)
    assert project(lambda x, y, z: sh_eval(np.arange(9.0), x, y, z), quad) == \
        pytest.approx(np.arange(9.0), abs=1e-10)


def test02_clamped_cosine_closed_form():
    # Normal +z: only the zonal terms, sqrt(pi)/2, sqrt(pi/3), sqrt(5 pi)/8.
    c = np.array(clamped_cosine_sh(0.0, 0.0, 1.0))
    expected = np.zeros(9)
    expected[[0, 2, 6]] = math.sqrt(math.pi) / 2, math.sqrt(math.pi / 3), \
        math.sqrt(5 * math.pi) / 8
    assert c == pytest.approx(expected, abs=1e-12)


def test03_clamped_cosine_matches_numeric_projection():
    quad = sphere_quadrature()
    rng = np.random.default_rng(3)
    for _ in range(4):
        n = rng.standard_normal(3)
        n /= np.linalg.norm(n)
        numeric = project(lambda x, y, z: np.maximum(0.0, n[0] * x + n[1] * y + n[2] * z),
                          quad)
        assert np.array(clamped_cosine_sh(*n)) == pytest.approx(numeric, abs=2e-4)


def test04_node_sh_matches_brute_force_integration(variants_ad_rgb):
    # The device's node sums of one inner node against a quadrature of its surfels'
    # clamped-cosine lobes (area, and area x radiance per channel) over the sphere.
    rng = np.random.default_rng(4)
    n = 400
    p = rng.random((n, 3))
    nrm = rng.standard_normal((n, 3))
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    radii = rng.uniform(0.01, 0.05, n)
    radiance = rng.random((n, 3))
    t = build_octree(p, nrm, radii, leaf_size=4)
    o = t.order
    harmonics = NodeHarmonics(mi.Vector3f(nrm[o].T.astype(np.float32)),
                              mi.Float(radii[o].astype(np.float32)), node_ranges(t))
    sh_area = harmonics.area().numpy().reshape(-1, 9)
    sh_power = harmonics.power(mi.Color3f(radiance[o].T.astype(np.float32))).numpy() \
        .reshape(-1, 3, 9)
    node = int(rng.choice(np.flatnonzero(~t.is_leaf & (t.count < n))))
    idx = t.order[t.start[node]:t.start[node] + t.count[node]]
    quad = sphere_quadrature(192, 384)
    area = np.pi * radii[idx] ** 2

    def power(channel):
        def f(x, y, z):
            cos = np.maximum(0.0, np.outer(nrm[idx, 0], x) + np.outer(nrm[idx, 1], y)
                             + np.outer(nrm[idx, 2], z))
            weight = area if channel is None else area * radiance[idx, channel]
            return weight @ cos
        return f

    scale = area.sum()
    assert sh_area[node] == pytest.approx(project(power(None), quad), abs=1e-3 * scale)
    for c in range(3):
        assert sh_power[node, c] == pytest.approx(project(power(c), quad), abs=1e-3 * scale)


@pytest.mark.parametrize('scale', [1e-9, 1e-3, 1.0, 1e6])
def test05_node_light_spread_against_numpy_at_any_scale(variants_ad_rgb, scale):
    # Each node's relative spread of its surfels' light (area-weighted standard deviation
    # of RGB over the norm of its mean) against numpy in float64 over the node's own
    # surfels, for light of any scale: a ratio, the same at 1e-9 as at 1e6. Resolved
    # where the node's variance, in units of the cloud's mean square light, is above
    # LIGHT_PRECISION times the cloud's area over the node's (a margin of 100 over the
    # prefix sums' worst rounding); equal there to the float32 of the result (1e-4
    # relative allowed), 0 where the variance is below half of that; and uniform light
    # has no spread anywhere. (In the light's own units the prefix sums' rounding gave
    # uniform light spreads below 1e-3 of it and lost the real ones below 1e-6.)
    from mi_pcb.node_harmonics import LIGHT_PRECISION, node_light_spread
    rng = np.random.default_rng(5)
    n = 2000
    p, nrm = rng.random((n, 3)), np.tile([0.0, 0.0, 1.0], (n, 1))
    radii = rng.uniform(0.01, 0.05, n)
    t = build_octree(p, nrm, radii, leaf_size=4)
    o = t.order
    start, count = node_ranges(t)
    # Light lit on one side of a line (spreads up to several) with a little texture.
    radiance = (np.where(p[:, :1] < 0.37, 1.0, 0.05) * rng.uniform(0.8, 1.0, (n, 3))) * scale
    spread = node_light_spread(mi.Color3f(radiance[o].T.astype(np.float32)),
                               mi.Float(radii[o].astype(np.float32)), start, count).numpy()
    light = radiance[o].astype(np.float32).astype(np.float64)
    area = radii[o].astype(np.float32).astype(np.float64) ** 2
    mean_square = (area * (light ** 2).sum(1)).sum() / area.sum()
    resolved = 0
    for node in range(t.node_count):
        a = area[t.start[node]:t.start[node] + t.count[node]]
        L = light[t.start[node]:t.start[node] + t.count[node]]
        mean = (a[:, None] * L).sum(0) / a.sum()
        variance = (a * ((L - mean) ** 2).sum(1)).sum() / a.sum()
        threshold = LIGHT_PRECISION * area.sum() / a.sum()
        if variance / mean_square > 2 * threshold:
            resolved += 1
            assert spread[node] == pytest.approx(np.sqrt(variance / (mean ** 2).sum()),
                                                 rel=1e-4)
        elif variance / mean_square < 0.5 * threshold:
            assert spread[node] == 0
    assert resolved > t.node_count // 3
    uniform = node_light_spread(mi.Color3f(np.full((3, n), 0.5 * scale, np.float32)),
                                mi.Float(radii[o].astype(np.float32)), start, count).numpy()
    assert np.all(uniform == 0)


def test06_node_sums_compile_once_for_any_cloud_size(variants_ad_rgb):
    # The power harmonics and the light's spread of a cloud of 3 100 surfels run only
    # kernels that those of a cloud of 2 000 ran: the surfel count reaches them as an
    # input, never as a literal (the sums' trailing slot and the spread's five columns,
    # each a dr.concat, compiled it in: 3 kernels for every new cloud size).
    import drjit as dr
    from kernels import kernel_code
    from mi_pcb.node_harmonics import node_light_spread
    rng = np.random.default_rng(6)
    hashes = []
    for n in (2000, 3100):
        p, nrm = rng.random((n, 3)), np.tile([0.0, 0.0, 1.0], (n, 1))
        radii = rng.uniform(0.01, 0.05, n)
        t = build_octree(p, nrm, radii, leaf_size=4)
        ranges = node_ranges(t)
        r = mi.Float(radii[t.order].astype(np.float32))
        harmonics = NodeHarmonics(mi.Vector3f(nrm[t.order].T.astype(np.float32)), r, ranges)
        light = mi.Color3f(rng.random((3, n)).astype(np.float32))
        dr.eval(light)
        dr.set_flag(dr.JitFlag.KernelHistory, True)
        try:
            dr.kernel_history()
            dr.eval(harmonics.power(light), node_light_spread(light, r, *ranges))
            dr.sync_thread()
            hashes.append({kernel_code(k) for k in dr.kernel_history()
                           if k['type'] == dr.KernelType.JIT})
        finally:
            dr.set_flag(dr.JitFlag.KernelHistory, False)
    assert len(hashes[1]) > 0 and hashes[1] <= hashes[0]

