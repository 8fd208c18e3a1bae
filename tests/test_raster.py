"""The gather raster's exact per-pixel weights."""

import numpy as np
import pytest

from mi_pcb.raster import make_raster


@pytest.mark.parametrize('res', [2, 3, 8, 16, 31])
def test01_weights_integrate_to_pi_and_two_pi(res):
    r = make_raster(res)
    assert r.cos_weight.sum() == pytest.approx(np.pi, abs=1e-5)
    assert r.solid_angle.sum() == pytest.approx(2 * np.pi, abs=1e-5)
    # A pixel's cosine weight never exceeds its solid angle, nor its area.
    assert np.all(r.cos_weight <= r.solid_angle + 1e-15)
    assert np.all(r.cos_weight <= (2.0 / res) ** 2 + 1e-15)


def test02_directions_lie_in_their_pixels():
    res = 8
    r = make_raster(res)
    d = r.direction[r.pixels]
    assert np.allclose(np.linalg.norm(d, axis=1), 1.0)
    assert np.all(d[:, 2] >= 0)
    i, j = np.divmod(r.pixels, res)
    edges = np.linspace(-1, 1, res + 1)
    assert np.all((d[:, 0] >= edges[i]) & (d[:, 0] <= edges[i + 1]))
    assert np.all((d[:, 1] >= edges[j]) & (d[:, 1] <= edges[j + 1]))


def test03_inner_pixel_matches_closed_form():
    # A pixel wholly inside the unit disc: its cosine weight is its area, and its solid
    # angle is the double integral of 1 / sqrt(1 - x^2 - y^2), here by brute force.
    res = 8
    r = make_raster(res)
    k = 4 * res + 5       # x in [0, 0.25], y in [0.25, 0.5]
    assert r.cos_weight[k] == pytest.approx(0.0625, rel=1e-12)
    x, y = np.meshgrid((np.arange(2000) + 0.5) / 8000, 0.25 + (np.arange(2000) + 0.5) / 8000)
    brute = np.sum(1 / np.sqrt(1 - x * x - y * y)) * (0.25 / 2000) ** 2
    assert r.solid_angle[k] == pytest.approx(brute, rel=1e-6)


def test04_bad_resolution():
    with pytest.raises(ValueError, match="'raster_res'"):
        make_raster(1)
