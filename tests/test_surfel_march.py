"""Camera mode's surfel march (one symbolic loop) against its layer-by-layer twin."""

import drjit as dr
import mitsuba as mi
import numpy as np
import pytest

from mi_pcb import surfels
from mi_pcb.scenes import cornell_box

from crossings_reference import crossings_by_layer

SLOTS = surfels.CROSSING_SLOTS


def layered_scene():
    """The Cornell box with a thin glass pane and a null pane in front of the camera:
    rays cross several surfaces (a box's front and back faces, then the floor or a
    wall), two of them see-through (not kept)."""
    d = mi.cornell_box()
    d['sensor']['film'].update(width=16, height=16)
    T = mi.ScalarTransform4f
    d['glass'] = {'type': 'rectangle', 'bsdf': {'type': 'thindielectric'},
                  'to_world': T().translate([0, 0, 2.0]).scale(0.6)}
    d['veil'] = {'type': 'rectangle', 'bsdf': {'type': 'null'},
                 'to_world': T().translate([0, 0, 1.5]).scale(0.8)}
    return mi.load_dict(d)


def rows(fields):
    """The crossings as rows sorted by all their values (an order-free comparison)."""
    columns = [np.atleast_2d(np.array(v, np.float64).reshape(-1, dr.width(v)))
               for v in fields]
    table = np.concatenate(columns, axis=0).T
    return table[np.lexsort(table.T[::-1])]


@pytest.mark.parametrize('slots', [SLOTS, 64])
def test01_march_equals_the_layer_by_layer_twin(variants_ad_rgb, slots, monkeypatch):
    # Every ray keeps the crossings of even bundles, areas from the hit (a function of
    # p and n): the same rows within float round-off. slots=64: fewer slots than
    # crossings, so the exact second march runs.
    monkeypatch.setattr(surfels, 'CROSSING_SLOTS', slots)
    marches = []
    march_into = surfels._march_into
    monkeypatch.setattr(surfels, '_march_into', lambda *a: marches.append(1) or march_into(*a))
    scene = layered_scene()
    sensor = scene.sensors()[0]
    ray = surfels._camera_rays(sensor, (24, 24), 1.6)
    bundle = dr.arange(mi.UInt32, 24 * 24) % 3

    def keep(p, n, bundle):
        return bundle != 1, 1.0 + dr.abs(p.x) + 0.5 * dr.abs(n.y)
    fast = surfels._crossings(scene, ray, bundle, keep)
    slow = crossings_by_layer(scene, ray, bundle, keep)
    assert dr.width(fast[0]) == dr.width(slow[0]) > 150
    assert np.allclose(rows(fast), rows(slow), rtol=1e-6, atol=1e-6)
    assert len(marches) == (1 if slots == SLOTS else 2)


def test02_camera_mode_surfels_do_not_depend_on_the_slots(variants_ad_rgb, monkeypatch):
    # The one-march and two-march paths place the same surfels in the same order.
    scene = cornell_box(16)
    first = surfels.sample_camera(scene, 3000, 1.6)
    monkeypatch.setattr(surfels, 'CROSSING_SLOTS', 256)
    second = surfels.sample_camera(scene, 3000, 1.6)
    for a, b in zip((first.p, first.n, first.area), (second.p, second.n, second.area)):
        assert np.array_equal(np.array(a), np.array(b))
