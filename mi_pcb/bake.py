"""``mi_pcb.bake``: scene -> lit surfels -> octree -> device arrays, with stage timings.

The surfels are placed and lit on the device; only their geometry goes down, for the
host's octree build, and only the octree's order and node arrays come up: every array
crosses between host and device once (:mod:`mi_pcb.transfers` counts them).
"""

import copy
import dataclasses
import warnings

import drjit as dr
import mitsuba as mi
import numpy as np

from .direct_light import surfel_lighting
from .edge_clips import CLIP_ARRAYS
from .node_harmonics import NodeHarmonics
from .octree import build_octree
from .point_cloud import PointCloud, device_arrays, device_cloud, node_ranges
from .registry import check_variant
from .settings import BakeSettings
from .solids import hidden_surfels
from .surfels import sample_surfels
from .timing import Stopwatch
from .transfers import to_device, to_host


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
        placement = sample_surfels(scene, settings)
        if placement is not None:
            # Surfels inside solids (where walls overlap) or under a near cover are
            # neither seen nor lit; those under farther covers of their own facing are
            # kept apart from them in the octree, by layer.
            placement, layers = _unhidden(scene, _finite(placement))
    if placement is None:   # no shape has any area: no cloud
        return None
    with watch.stage('direct light', sync_device=True):
        light = surfel_lighting(scene, placement, settings.light_samples, settings.seed)
        dr.eval(light.albedo, light.emission, light.radiance, light.mirror, light.caustic,
                light.ior)
        # The octree is built on the host from the surfels' geometry, the one copy down.
        radii = dr.sqrt(placement.area * (1.0 / dr.pi))
        host = dict(positions=to_host(placement.p, 'positions'),
                    normals=to_host(placement.n, 'normals'), radii=to_host(radii, 'radii'))
        layers = to_host(layers, 'layers')
    octree = build_octree(host['positions'], host['normals'], host['radii'],
                          settings.leaf_size, layers=layers, stopwatch=watch)
    # Its order and node arrays go up once; the surfels are sorted on the device.
    with watch.stage('upload', sync_device=True):
        order = to_device(mi.UInt32, octree.order.astype(np.uint32), 'order')
        surfels = dict(positions=dr.gather(mi.Point3f, placement.p, order),
                       normals=dr.gather(mi.Vector3f, mi.Vector3f(placement.n), order),
                       radii=dr.gather(mi.Float, radii, order),
                       **{name: dr.gather(mi.Vector3f, getattr(placement, name), order)
                          for name in CLIP_ARRAYS},
                       **_in_order(light, order))
        dr.eval(*surfels.values())
        host = {name: array[octree.order] for name, array in host.items()}
    # The node harmonics are summed on the device by the cloud's one NodeHarmonics (the
    # bounces reuse it); the host copy is made only to save the cloud.
    with watch.stage('SH', sync_device=True):
        ranges = node_ranges(octree)
        harmonics = NodeHarmonics(surfels['normals'], surfels['radii'], ranges)
        sh_area, sh_power = harmonics.area(), harmonics.power(surfels['radiance'])
    with watch.stage('upload', sync_device=True):
        device = device_cloud(surfels, octree, sh_area, sh_power, ranges)
        dr.eval(*device_arrays(device))
    cloud = PointCloud.on_device(device, octree, settings.to_dict(), host=host,
                                 harmonics=harmonics)
    cloud.timings = dict(watch.timings)
    # The placement stays with the cloud (on the device): an edit of materials or lights
    # only relights it (see relight).
    cloud.placement, cloud.placement_order = placement, order
    return cloud


def _finite(placement):
    """The placement without surfels whose position, normal or area is not finite
    (degenerate geometry), with one warning saying how many were left out."""
    ok = dr.isfinite(placement.area) & (placement.area > 0)
    for vector in (placement.p, placement.n):
        ok &= dr.isfinite(vector.x) & dr.isfinite(vector.y) & dr.isfinite(vector.z)
    if bool(dr.all(ok)):
        return placement
    kept = dr.compress(ok)
    warnings.warn(f'mi_pcb: {len(placement) - dr.width(kept)} surfels of degenerate geometry '
                  '(a position, normal or area that is not finite) were left out',
                  stacklevel=3)
    return _kept(placement, kept)


def _unhidden(scene, placement):
    """The placement without its surfels inside closed solids or under a near cover
    (:mod:`mi_pcb.solids`), or all of it where every surfel is hidden (nothing else to
    keep); and the layer of each surfel kept (mi.UInt32: the covers of its own facing
    over it)."""
    hidden, layers = hidden_surfels(scene, placement)
    dr.eval(hidden, layers)        # one kernel casts the rays of both
    if not bool(dr.any(hidden)) or bool(dr.all(hidden)):
        return placement, layers
    kept = dr.compress(~hidden)
    layers = dr.gather(mi.UInt32, layers, kept)
    return _kept(placement, kept, layers), layers


def _kept(placement, kept, *with_them):
    """The placement's surfels of indices `kept` (mi.UInt32), evaluated in one kernel
    with the arrays `with_them`, so that later gathers from them trace nothing again."""
    fields = {field.name: dr.gather(type(value), value, kept)
              for field, value in ((field, getattr(placement, field.name))
                                   for field in dataclasses.fields(placement))}
    dr.eval(*fields.values(), *with_them)
    return dataclasses.replace(placement, **fields)


def _in_order(light, order):
    """The surfels' light arrays (albedo, emission, radiance, mirror, caustic, ior), in
    octree order."""
    arrays = {name: dr.gather(mi.Color3f, getattr(light, name), order)
              for name in ('albedo', 'emission', 'radiance', 'mirror', 'caustic')}
    return dict(arrays, ior=dr.gather(mi.Float, light.ior, order))


def relight(cloud, scene, settings):
    """Recomputes a baked cloud's light, albedo, mirror reflectance and glass's index of
    refraction for `scene` (an edit of its BSDFs or emitters), keeping its surfels and
    octree: the stages of a bake that do not depend on materials and lights are not
    redone. Returns a new cloud, its ``timings`` those of the stages run."""
    watch = Stopwatch()
    with watch.stage('direct light', sync_device=True):
        light = surfel_lighting(scene, cloud.placement, settings.light_samples, settings.seed)
        lit_surfels = _in_order(light, cloud.placement_order)
        dr.eval(*lit_surfels.values())
    octree = copy.copy(cloud.octree)          # its power harmonics change
    octree.sh_power = None
    harmonics = cloud.node_harmonics()        # the geometry's: unchanged
    with watch.stage('SH', sync_device=True):
        sh_power = harmonics.power(lit_surfels['radiance'])
        dr.eval(sh_power)
    device = dataclasses.replace(cloud.device(), sh_power=sh_power, **lit_surfels)
    geometry = dict(positions=cloud.positions, normals=cloud.normals, radii=cloud.radii)
    lit = PointCloud.on_device(device, octree, settings.to_dict(), host=geometry,
                               harmonics=harmonics)
    lit.timings = dict(watch.timings)
    lit.placement, lit.placement_order = cloud.placement, cloud.placement_order
    return lit
