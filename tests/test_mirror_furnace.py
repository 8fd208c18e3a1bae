"""The mirror furnace (scenes/mirror_furnace.xml) against its analytic radiance and path."""

import os

import pytest

from furnace_renders import path_mean, pcb_mean
from paths import SCENES

TEXT = open(os.path.join(SCENES, 'mirror_furnace.xml')).read()


def test01_light_between_walls_passes_the_mirror(variants_ad_rgb):
    # Five diffuse walls (albedo 0.9, radiance 1) and a perfect mirror: unfolded about the
    # mirror a closed box, so 1 / (1 - 0.9) = 10 on every wall at max_depth -1. The
    # cube furnace's error sources and 2 % bound (test_cube_furnace test01). A surfel
    # gather that sees the mirror as a black disc (albedo 0) leaks a fifth of each
    # hemisphere: 4.8 here.
    assert pcb_mean(TEXT, -1) == pytest.approx(10.0, rel=0.02)


def test02_max_depth_3_follows_no_mirror_in_the_gather(variants_ad_rgb):
    # At max_depth 3 the gather carries the surfels' direct light (camera hit, surfel,
    # emitter): a mirror between them would make four vertices. Reference: path at
    # max_depth 3, 4096 spp (its mean's noise < 0.1 %). pcb's error sources: the
    # surfels' light from 16 light samples (~1 % of the gathered 40 % of the total) and
    # the camera's emitter sampling over 16 x 256 samples (~0.3 %): 1.5 %. Following the
    # mirror there put pcb 4.2 % above path.
    assert pcb_mean(TEXT, 3) == pytest.approx(path_mean(TEXT, 3), rel=0.015)


def test03_a_coat_that_sees_the_mirror_follows_it(variants_ad_rgb):
    # The walls a blend of a diffuse (0.8) and a mirror lobe: the camera's sample of the
    # delta lobes alone meets the cloud, here often its mirror. Against the closed cube
    # furnace of the same walls (scenes/cube_furnace.xml: no mirror), the mirror changes
    # path's mean by a factor 1.0055; pcb's factor must match it within the two renders'
    # error sources (test01's, about 1 % each: 2 %). The blend's own bias cancels in the
    # factor. A coat sample that took the mirror for a black disc gave 0.85.
    wall = '<bsdf type="diffuse"{}><float name="reflectance" value="$albedo"/></bsdf>'
    blend = ('<bsdf type="blendbsdf"{}><float name="weight" value="0.5"/>'
             '<bsdf type="diffuse"><float name="reflectance" value="0.8"/></bsdf>'
             '<bsdf type="conductor"><string name="material" value="none"/></bsdf></bsdf>')
    texts = {}
    for name, wall_id in (('mirror', ' id="wall"'), ('cube', '')):
        text = open(os.path.join(SCENES, f'{name}_furnace.xml')).read()
        assert wall.format(wall_id) in text
        texts[name] = text.replace(wall.format(wall_id), blend.format(wall_id))

    path = path_mean(texts['mirror'], spp=1024) / path_mean(texts['cube'], spp=1024)
    pcb = pcb_mean(texts['mirror']) / pcb_mean(texts['cube'])
    assert pcb == pytest.approx(path, rel=0.02)
