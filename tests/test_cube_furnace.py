"""The closed cube furnace (scenes/cube_furnace.xml) against its analytic radiance."""

import os

import mitsuba as mi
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
