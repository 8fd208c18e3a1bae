"""``mi_pcb.bake``: scene -> lit surfels -> octree -> device arrays, with stage timings."""

import copy

import mitsuba as mi
import numpy as np

from .direct_light import surfel_lighting
from .octree import build_octree
from .point_cloud import PointCloud
from .registry import check_variant
from .settings import BakeSettings
from .sh import SH_COEFFS
from .surfels import sample_surfels
from .timing import Stopwatch


def _host(x):
    """(N, k) float32 numpy array of a Dr.Jit vector array (or (N,) for a scalar array)."""
    a = np.asarray(x.numpy(), np.float32)
    return np.ascontiguousarray(a.T) if a.ndim == 2 else a


def bake(scene, settings=None, **params):
    """Bakes the surfel point cloud of `scene` (an ``mi.Scene``).

    `settings` is a :class:`~mi_pcb.BakeSettings`, or pass its fields as keywords
    (``surfels=``, ``surfel_mode=``, ``leaf_size=``, ``light_samples=``, ...). Returns a
    :class:`~mi_pcb.PointCloud` already uploaded to the device; its ``timings`` hold
    seconds per stage (sampling, direct light, octree, SH, upload). None where no shape
    of the scene has any area (shapes of zero area are skipped with a warning).
    """
    check_variant()
    if settings is None:
        settings = BakeSettings(**params)
    elif params:
        raise TypeError('mi_pcb.bake: pass either settings or keyword parameters, not both')
    watch = Stopwatch()

    with watch.stage('sampling', sync_device=True):
        s = sample_surfels(scene, settings)
    if s is None:   # no shape has any area: no cloud
        return None
    with watch.stage('direct light', sync_device=True):
        light = surfel_lighting(scene, s, settings.light_samples, settings.seed)
        positions, normals = _host(s.p), _host(s.n)
        radii = np.sqrt(_host(s.area) / np.pi)
        albedo, emission, radiance = _host(light.albedo), _host(light.emission), \
            _host(light.radiance)
        mirror = _host(light.mirror)
    del light
    octree = build_octree(positions, normals, radii, radiance, settings.leaf_size,
                          stopwatch=watch, harmonics=False)
    o = octree.order
    cloud = PointCloud(positions[o], normals[o], radii[o], albedo[o], emission[o],
                       radiance[o], octree, settings=settings.to_dict(), mirror=mirror[o])
    # The node harmonics are summed on the device (much faster than numpy on the host),
    # by the cloud's one NodeHarmonics (the bounces reuse it); the host keeps a copy (for
    # saving the cloud).
    with watch.stage('SH', sync_device=True):
        harmonics = cloud.node_harmonics()
        sh_area = harmonics.area()
        sh_power = harmonics.power(mi.Color3f(radiance[o].T))
        octree.sh_area = sh_area.numpy().reshape(-1, SH_COEFFS)
        octree.sh_power = sh_power.numpy().reshape(-1, 3, SH_COEFFS)
    with watch.stage('upload', sync_device=True):
        cloud.device(harmonics=(sh_area, sh_power))
    cloud.timings = dict(watch.timings)
    # The placement stays with the cloud (on the device): an edit of materials or lights
    # only relights it (see relight).
    cloud.placement, cloud.placement_order = s, o
    return cloud


def relight(cloud, scene, settings):
    """Recomputes a baked cloud's light, albedo and mirror reflectance for `scene` (an
    edit of its BSDFs or emitters), keeping its surfels and octree: the stages of a bake
    that do not depend on materials and lights are not redone. Returns a new cloud, its
    ``timings`` those of the stages run."""
    watch = Stopwatch()
    with watch.stage('direct light', sync_device=True):
        light = surfel_lighting(scene, cloud.placement, settings.light_samples, settings.seed)
        o = cloud.placement_order
        albedo, emission, radiance, mirror = (_host(x)[o] for x in (
            light.albedo, light.emission, light.radiance, light.mirror))
    octree = copy.copy(cloud.octree)          # its power harmonics change
    lit = PointCloud(cloud.positions, cloud.normals, cloud.radii, albedo, emission, radiance,
                     octree, settings=settings.to_dict(), mirror=mirror)
    lit._harmonics = cloud.node_harmonics()     # the geometry's: unchanged
    with watch.stage('SH', sync_device=True):
        sh_area = mi.Float(octree.sh_area.ravel())
        sh_power = lit.node_harmonics().power(mi.Color3f(radiance.T))
        octree.sh_power = sh_power.numpy().reshape(-1, 3, SH_COEFFS)
    with watch.stage('upload', sync_device=True):
        lit.device(harmonics=(sh_area, sh_power))
    lit.timings = dict(watch.timings)
    lit.placement, lit.placement_order = cloud.placement, o
    return lit
