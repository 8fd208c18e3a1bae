"""The surfels' recorded gather split into bands of raster rows (mi_pcb.banded_record)
against the same gather in one lane a point: the bands must record what it records."""

import os

import drjit as dr
import mitsuba as mi
import numpy as np
import pytest

import mi_pcb
from mi_pcb.banded_record import GPU_LANES, band_count, record_gather
from mi_pcb.gather import GatherSettings, index_rotation
from mi_pcb.scenes import cornell_box
from paths import SCENES


def surfel_points(host, count):
    """`count` of the cloud's surfels spread over it (every k-th in octree order): their
    positions, normals and gather rotations, as the bounces take them."""
    cloud = host.device()
    index = mi.UInt32(np.linspace(0, len(host.radii) - 1, count).astype(np.uint32))
    return (cloud, dr.gather(mi.Point3f, cloud.positions, index),
            dr.gather(mi.Vector3f, cloud.normals, index), index_rotation(index))


def recorded(cloud, p, n, rotation, bands, settings=GatherSettings(), **delta):
    record = record_gather(cloud, p, n, settings, rotation, bands=bands, **delta)
    return [None if a is None else np.asarray(a.numpy()) for a in
            (record.elements, record.tints, record.arrivals)]


@pytest.mark.parametrize('bands, settings', [
    (2, GatherSettings()), (5, GatherSettings()), (12, GatherSettings()),
    (7, GatherSettings(raster_res=20)), (5, GatherSettings(radius_scale=3.0))])
def test01_bands_record_what_one_lane_records(variants_ad_rgb, bands, settings):
    # The Cornell box's surfels gathering (its walls, the boxes, their contacts; clusters
    # and exact casts): every pixel's element is the same whether one lane fills the whole
    # raster or `bands` lanes (5, 7: bands of unequal rows) fill a band each, at the
    # default raster and discs, a finer raster, and rims out to 3 radii. A node the band
    # test skipped, or a box row clipped wrongly, would leave a pixel NO_ELEMENT or let a
    # farther element win it. Exact: the same element tests in the same order. (No case
    # here needs the skip's margin for the rims: its row of margin covers them.)
    host = mi_pcb.bake(cornell_box(16), surfels=4000, light_samples=1)
    cloud, p, n, rotation = surfel_points(host, 400)
    whole, _, _ = recorded(cloud, p, n, rotation, 1, settings)
    split, _, _ = recorded(cloud, p, n, rotation, bands, settings)
    assert split.shape == whole.shape
    # The box is open at the front: most pixels, not all, see an element.
    assert np.mean(whole != 0xFFFFFFFF) > 0.5
    assert np.array_equal(split, whole)


def test02_bands_keep_mirror_and_glass_paths(variants_ad_rgb):
    # mirror_glass (a mirror, a glass sphere): the elements, tints and arrival directions
    # that the pixels' mirror and glass paths record, the same in bands as in one lane
    # (exactly: the same arithmetic in the same order).
    scene = mi.load_file(os.path.join(SCENES, 'mirror_glass.xml'), res=16, spp=1,
                         surfels=4000, max_depth=-1)
    host = mi_pcb.bake(scene, surfels=4000, light_samples=1)
    assert host.has_mirrors and host.has_glass
    cloud, p, n, rotation = surfel_points(host, 400)
    delta = dict(mirror_tint=cloud.mirror, glass_ior=cloud.ior)
    whole = recorded(cloud, p, n, rotation, 1, **delta)
    split = recorded(cloud, p, n, rotation, 3, **delta)
    # Some pixels do follow the mirror or the glass: they record what lies beyond it.
    plain, _, _ = recorded(cloud, p, n, rotation, 1)
    assert np.mean(whole[0] != plain) > 0.01
    for a, b in zip(whole, split):
        assert np.array_equal(a, b)


def test03_band_count_fills_a_gpu_and_leaves_a_cpu_alone(variants_ad_rgb):
    # One band on a CPU (a CPU's lanes are full already); on a GPU enough bands for
    # GPU_LANES lanes, at most one row each.
    counts = [band_count(points, 12) for points in (1000, 20000, 200000, GPU_LANES)]
    if variants_ad_rgb.startswith('cuda'):
        assert counts == [12, 12, 2, 1]
    else:
        assert counts == [1, 1, 1, 1]
