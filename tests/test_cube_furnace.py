"""The closed cube furnace (scenes/cube_furnace.xml) against its analytic radiance."""

import os

import mitsuba as mi
import mi_pcb
import numpy as np
import pytest

from paths import SCENES


def render_furnace(albedo, surfels):
    scene = mi.load_file(os.path.join(SCENES, 'cube_furnace.xml'), res=8, spp=4,
                         surfels=surfels, albedo=albedo)
    return np.array(mi.render(scene))


def test01_furnace_albedo_09_is_10(variants_ad_rgb):
    # Exact: 1 / (1 - 0.9) = 10 everywhere. Error sources, each bounding 1 %: the surfels'
    # direct light from 16 light samples (its mean over 20 000 surfels, ~1 %), and the
    # hemisphere the cloud leaves uncovered at the cube's edges (~1e-3, times the
    # 1 / (1 - a) = 10 gain: ~1 %); the camera's own NEE noise over 256 samples, < 0.3 %.
    image = render_furnace(0.9, 20000)
    assert image.mean() == pytest.approx(10.0, rel=0.02)


def test02_furnace_albedo_099_is_100(variants_ad_rgb):
    # Exact: 100. At albedo 0.99 an uncovered fraction e of the hemisphere costs
    # 99 e / (1 - 0.99 (1 - e)) of it: 2 % (the target) allows e <= 2e-4.
    image = render_furnace(0.99, 20000)
    assert image.mean() == pytest.approx(100.0, rel=0.02)


def test03_surfel_light_is_bounded_at_edges_and_corners(variants_ad_rgb):
    # Inside the emitting cube (radiance 1) every surfel's irradiance is pi exactly, so
    # its light over its albedo is 1. Emitter sampling alone has no bound near an edge
    # (cos cos' A / r^2: RMS 1.8 at 16 samples, up to 160 at a corner); weighted against
    # cosine rays (power heuristic) one sample's estimate lies in [0, 1.5] (the cosine
    # ray's weight <= 1; the emitter sample's p_e p_c / (p_e^2 + p_c^2) <= 1/2), so the
    # mean of 16 lies there too and its RMS error is at most 0.75 / sqrt(16) (a variable
    # in [0, 1.5] has variance <= 1.5^2 / 4).
    scene = mi.load_file(os.path.join(SCENES, 'cube_furnace.xml'), res=8, albedo=0.5)
    cloud = mi_pcb.bake(scene, surfels=6000, light_samples=16)
    ratio = cloud.radiance[:, 0] / cloud.albedo[:, 0]
    assert ratio.max() <= 1.5 + 1e-5 and ratio.min() >= 0.0
    assert np.sqrt(np.mean((ratio - 1) ** 2)) < 0.75 / np.sqrt(16)
    assert abs(ratio.mean() - 1) < 4 * ratio.std() / np.sqrt(ratio.size)
