"""The baked point cloud: surfels in octree (Morton) order plus their octree.

Host arrays (numpy) are the source of truth; :meth:`PointCloud.device` uploads them
once per variant as flat Dr.Jit arrays for the kernels. Saved as ``.npz``; exported
as PLY with colours for point-cloud viewers.
"""

import json
import zipfile
from dataclasses import dataclass

import numpy as np

from .cloud_check import check_cloud_arrays
from .edge_clips import CLIP_ARRAYS
from .octree import Octree
from .sh import SH_COEFFS
from .transfers import to_device, to_host

#: Surfel arrays, each (N, 3) float32 except radii and ior (N,).
SURFEL_ARRAYS = ('positions', 'normals', 'radii', 'albedo', 'emission', 'radiance', 'mirror',
                 'caustic', 'ior') + CLIP_ARRAYS

#: Their Mitsuba array types on the device.
SURFEL_TYPES = dict(positions='Point3f', normals='Vector3f', radii='Float', albedo='Color3f',
                    emission='Color3f', radiance='Color3f', mirror='Color3f', caustic='Color3f',
                    ior='Float', **{name: 'Vector3f' for name in CLIP_ARRAYS})

#: 2: surfels hold their mirror reflectance. 3: and the caustic part of their light.
#: 4: glass surfaces get surfels, which hold their index of refraction.
#: 5: the octree's first level splits the surfels by normal class; none inside solids.
#: 6: surfels hold the mesh edges their discs stop at (mi_pcb.edge_clips).
FILE_VERSION = 6


@dataclass
class DeviceCloud:
    """Flat device arrays of a point cloud (struct of arrays), for one variant."""
    variant: str
    surfel_count: int
    node_count: int
    extent: tuple        # size of the root's bounding box (x, y, z)
    positions: object    # mi.Point3f
    normals: object      # mi.Vector3f
    radii: object        # mi.Float
    albedo: object       # mi.Color3f
    emission: object     # mi.Color3f
    radiance: object     # mi.Color3f
    mirror: object       # mi.Color3f: reflectance of mirror surfels (0 elsewhere)
    caustic: object      # mi.Color3f: the part of `radiance` that came by mirrors, glass
    ior: object          # mi.Float: inside over outside index of refraction of glass surfels
                         # (0 elsewhere)
    clip0: object        # mi.Vector3f: an edge its disc stops at (mi_pcb.edge_clips; 0: none)
    clip1: object        # mi.Vector3f: a second one
    clip2: object        # mi.Vector3f: a third
    bbox_min: object     # mi.Point3f
    bbox_max: object     # mi.Point3f
    centroid: object     # mi.Point3f: area-weighted mean position of the subtree's surfels
    spread: object       # mi.Float, 6 per node: their covariance (node_moments)
    start: object        # mi.UInt32: first surfel of the node's subtree
    count: object        # mi.UInt32: its surfels
    sh_area: object      # mi.Float, 9 per node
    sh_power: object     # mi.Float, 27 per node (channel-major: c * 9 + k)
    nodes: object        # mi.Float, NODE_RECORD per node: its test's fields side by side
                         # (skip, area, largest radius, mean normal, normal cone)
    discs: object        # mi.Float, DISC_RECORD per surfel: its disc's fields side by side
                         # (made of positions, radii and normals: rebuild on a change)
    subtrees: tuple = ()  # (first node, node past it) of each child of the root, in order

    @property
    def ray_tmin(self):
        """Where rays cast through the cloud start: 1e-5 of the root box's diagonal (past
        the disc the ray leaves from, well inside the cloud's float32 precision)."""
        return 1e-5 * float(np.linalg.norm(self.extent))


def device_arrays(device):
    """The Dr.Jit arrays of a DeviceCloud (every field but its sizes and variant)."""
    return [getattr(device, name) for name in device.__dataclass_fields__
            if name not in ('variant', 'surfel_count', 'node_count', 'extent')]


def node_ranges(octree):
    """The nodes' surfel ranges on the device, (start, count) as mi.UInt32: uploaded once
    per cloud, for its traversals and its NodeHarmonics alike."""
    import mitsuba as mi
    return (to_device(mi.UInt32, octree.start.astype(np.uint32), 'start'),
            to_device(mi.UInt32, octree.count.astype(np.uint32), 'count'))


#: Floats per node in DeviceCloud.nodes, the fields a walk's node test reads side by side
#: (one packet load, where an array each took a load each): the box's corners, the largest
#: disc radius and skip (the first half: what a ray cast reads), then the mean normal,
#: the normal cone's sine and cosine, the area, the first surfel and the surfel count
#: (the integers as their bits). A node is a leaf where skip is the next node.
NODE_RECORD = 16


def node_records(bbox_min, bbox_max, radius_max, skip, normal, cone_sin, cone_cos, area,
                 start, count):
    """The nodes' records (DeviceCloud.nodes) of their device arrays."""
    import drjit as dr
    import mitsuba as mi
    bits = [dr.reinterpret_array(mi.Float, mi.UInt32(a)) for a in (skip, start, count)]
    fields = (*bbox_min, *bbox_max, radius_max, bits[0], *normal, cone_sin, cone_cos, area,
              bits[1], bits[2])
    assert len(fields) == NODE_RECORD
    return records(*fields)


#: Floats per surfel in DeviceCloud.discs, what a disc's test reads (one packet load):
#: position, radius, normal and a zero.
DISC_RECORD = 8


def records(*fields):
    """The per-element fields (mi.Float arrays of one width) side by side, one element's
    after another's (element i's field k at i * len(fields) + k; a packet load reads a
    record of a power of two of them), in one kernel (a scatter per field ran one each)."""
    import drjit as dr
    import mitsuba as mi
    return dr.ravel(mi.ArrayXf(fields), order='F')


#: The second moments a node's cap ellipse is drawn from: xx, yy, zz, xy, xz, yz.
SPREAD_TERMS = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))

#: A node's spread is E[x x^T] - mean mean^T of float64 prefix sums over all surfels:
#: its error is about 5e-13 times the whole cloud's sum of r^2 |x|^2 over the node's sum
#: of r^2 (some 4 500 float64 roundings). A spread whose trace is not above this times
#: that ratio (error above about 5e-4 of it) is summed again over the node's own
#: surfels about its mean (a 2.5-cm sphere beside a 300-m ground plane: the prefix sums
#: gave its leaves negative variances).
SPREAD_PRECISION = 1e-9


def _direct_spread(nodes, mean, x, n, r2, start, count):
    """The spread terms (SPREAD_TERMS, mi.Float64 each) of `nodes` (mi.UInt32), summed
    over each node's own surfels about its `mean` (per node, mi.Float64 x 3, relative to
    the same origin as `x`): no cancellation, one loop step per surfel of a node."""
    import drjit as dr
    import mitsuba as mi
    m = [dr.gather(mi.Float64, c, nodes) for c in mean]
    first = dr.gather(mi.UInt32, start, nodes)
    end = first + dr.gather(mi.UInt32, count, nodes)
    zero = dr.zeros(mi.Float64, dr.width(nodes))

    def body(j, total, *terms):
        w = dr.gather(mi.Float64, r2, j)
        d = [dr.gather(mi.Float64, x[a], j) - m[a] for a in range(3)]
        e = [dr.gather(mi.Float64, n[a], j) for a in range(3)]
        return (j + 1, total + w) + tuple(
            t + w * (d[a] * d[b] + 0.25 * w * ((1.0 if a == b else 0.0) - e[a] * e[b]))
            for t, (a, b) in zip(terms, SPREAD_TERMS))

    _, total, *terms = dr.while_loop(
        state=(first, zero) + tuple(zero for _ in SPREAD_TERMS),
        cond=lambda j, *rest: j < end, body=body, label='mi_pcb.direct_spread')
    total = dr.maximum(total, 1e-300)
    return [t / total for t in terms]


def node_moments(positions, normals, radii, start, count, origin):
    """Per node, from one float64 prefix sum over its surfels [start, start + count) on
    the device, area-weighted: the mean position (mi.Point3f, its cap's centre) and the
    spread about it (mi.Float, 6 per node, SPREAD_TERMS: the covariance of its discs'
    points, each disc of radius r adding r^2 / 4 (I - n n^T) about its centre; the cap's
    ellipse). Positions are taken relative to `origin` (the root box's centre); a
    spread that SPREAD_PRECISION says the prefix sums do not resolve is summed again
    over the node's own surfels (:func:`_direct_spread`); one of no extent is round (the
    identity)."""
    import drjit as dr
    import mitsuba as mi
    from .node_harmonics import node_sums
    r2 = mi.Float64(radii) * mi.Float64(radii)
    x = [mi.Float64(c) - o for c, o in zip((positions.x, positions.y, positions.z), origin)]
    n = [mi.Float64(c) for c in (normals.x, normals.y, normals.z)]
    dr.eval(r2, *x, *n)
    spread = [r2 * (x[a] * x[b] + 0.25 * r2 * ((1.0 if a == b else 0.0) - n[a] * n[b]))
              for a, b in SPREAD_TERMS]
    width = 4 + len(SPREAD_TERMS)
    sums = node_sums(dr.concat([r2 * c for c in x] + [r2] + spread), width, start, count)
    node = dr.arange(mi.UInt32, dr.width(start))
    total = dr.maximum(dr.gather(mi.Float64, sums, node * width + 3), 1e-300)
    mean = [dr.gather(mi.Float64, sums, node * width + j) / total for j in range(3)]
    # Covariance = E[x x^T] - mean mean^T per term, where the sums resolve it.
    terms = [dr.gather(mi.Float64, sums, node * width + 4 + k) / total - mean[a] * mean[b]
             for k, (a, b) in enumerate(SPREAD_TERMS)]
    whole = dr.sum(r2 * (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]))
    resolved = terms[0] + terms[1] + terms[2] > SPREAD_PRECISION * whole / total
    dr.eval(mean, terms, resolved)
    # The others, summed again about their means.
    lost = dr.compress(~resolved)
    if dr.width(lost) > 0:
        again = _direct_spread(lost, mean, x, n, r2, start, count)
        for t, value in zip(terms, again):
            dr.scatter(t, value, lost)
    # Node-major like the harmonics: node * 6 + term.
    extent = terms[0] + terms[1] + terms[2] > 0.0
    covariance = records(*(mi.Float(dr.select(extent, terms[k], 1.0 if a == b else 0.0))
                           for k, (a, b) in enumerate(SPREAD_TERMS)))
    centroid = mi.Point3f(*(mi.Float(m + o) for m, o in zip(mean, origin)))
    dr.eval(centroid, covariance)
    return centroid, covariance


def device_cloud(surfels, octree, sh_area, sh_power, ranges=None):
    """A DeviceCloud of surfel arrays already on the device (name -> array, in octree
    order), the octree's node arrays (uploaded here, once; `ranges` from
    :func:`node_ranges` where already uploaded) and its node harmonics."""
    import drjit as dr
    import mitsuba as mi
    start, count = node_ranges(octree) if ranges is None else ranges
    cone_angle = to_device(mi.Float, octree.cone_angle, 'cone_angle')
    origin = [float(c) for c in 0.5 * (octree.bbox_min[0].astype(np.float64)
                                       + octree.bbox_max[0].astype(np.float64))]
    centroid, spread = node_moments(surfels['positions'], surfels['normals'],
                                    surfels['radii'], start, count, origin)
    boxes = dict(bbox_min=to_device(mi.Point3f, octree.bbox_min, 'bbox_min'),
                 bbox_max=to_device(mi.Point3f, octree.bbox_max, 'bbox_max'))
    nodes = node_records(**boxes, start=start, count=count,
                         radius_max=to_device(mi.Float, octree.radius_max, 'radius_max'),
                         skip=to_device(mi.UInt32, octree.skip.astype(np.uint32), 'skip'),
                         normal=to_device(mi.Vector3f, octree.normal, 'normal'),
                         cone_sin=dr.sin(cone_angle), cone_cos=dr.cos(cone_angle),
                         area=to_device(mi.Float, octree.area, 'area'))
    return DeviceCloud(
        variant=mi.variant(), surfel_count=len(octree.order), node_count=octree.node_count,
        extent=tuple(float(e) for e in octree.bbox_max[0] - octree.bbox_min[0]), **surfels,
        centroid=centroid, spread=spread, **boxes, start=start, count=count,
        sh_area=sh_area, sh_power=sh_power, nodes=nodes,
        discs=records(*surfels['positions'], surfels['radii'], *surfels['normals'],
                      dr.zeros(mi.Float, dr.width(surfels['radii']))),
        subtrees=tuple((int(c), int(octree.skip[c])) for c in np.flatnonzero(octree.depth == 1)))


class _HostCopy:
    """A surfel array's host copy. A baked cloud's light is made on the device and stays
    there: its host copy is downloaded the first time it is read (to save the cloud)."""

    def __set_name__(self, owner, name):
        self.name = name

    def __get__(self, cloud, owner=None):
        if cloud is None:
            return self
        if cloud._host[self.name] is None:
            cloud._host[self.name] = to_host(getattr(cloud._device, self.name), self.name)
        return cloud._host[self.name]


class PointCloud:
    """Surfels (positions, normals, radii, albedo, emission, radiance, mirror
    reflectance, caustic part of the radiance, index of refraction of glass) and their
    octree.

    Made from host arrays (a loaded file), uploaded once per variant by :meth:`device`,
    or by :meth:`on_device` from what a bake made on the device (each array then crosses
    between host and device at most once: see :mod:`mi_pcb.transfers`).
    """

    positions, normals, radii = _HostCopy(), _HostCopy(), _HostCopy()
    albedo, emission, radiance = _HostCopy(), _HostCopy(), _HostCopy()
    mirror, caustic, ior = _HostCopy(), _HostCopy(), _HostCopy()
    clip0, clip1, clip2 = _HostCopy(), _HostCopy(), _HostCopy()

    def __init__(self, positions, normals, radii, albedo, emission, radiance, octree,
                 settings=None, timings=None, mirror=None, caustic=None, ior=None,
                 **clips):
        radiance = np.asarray(radiance, np.float32)
        unknown = sorted(set(clips) - set(CLIP_ARRAYS))
        if unknown:
            raise TypeError(f'PointCloud: unexpected keyword arguments {unknown}')

        def vectors(values):   # (N, 3), zero where not given
            return np.zeros_like(radiance) if values is None else np.asarray(values, np.float32)
        self._setup(dict(
            positions=np.asarray(positions, np.float32), normals=np.asarray(normals, np.float32),
            radii=np.asarray(radii, np.float32), albedo=np.asarray(albedo, np.float32),
            emission=np.asarray(emission, np.float32), radiance=radiance,
            mirror=vectors(mirror), caustic=vectors(caustic),
            ior=np.zeros(len(radiance), np.float32) if ior is None else
            np.asarray(ior, np.float32),
            **{name: vectors(clips.get(name)) for name in CLIP_ARRAYS}),
            octree, settings, timings)

    @classmethod
    def on_device(cls, device, octree, settings, host=None, harmonics=None):
        """A cloud whose arrays are on the device already (`device`, a DeviceCloud);
        `host` holds the host copies made on the way (name -> array), `harmonics` the
        NodeHarmonics that summed its node harmonics."""
        cloud = cls.__new__(cls)
        cloud._setup(dict({name: None for name in SURFEL_ARRAYS}, **(host or {})), octree,
                     settings, None, device, harmonics)
        return cloud

    def _setup(self, host, octree, settings, timings, device=None, harmonics=None):
        """The one initializer: host copies (name -> array, or None where only the device
        holds it), the octree, and the device arrays and harmonics where already made."""
        self._host = host
        self.octree = octree
        self.settings = dict(settings or {})
        self.timings = dict(timings or {})
        self.scene_key = None   # the content key of the scene it was baked from, if known
        self._device = device
        self._harmonics = harmonics
        # The surfels' placement on the device (a baked cloud only, not a loaded one) and
        # the octree's order of it (mi.UInt32): what relighting after an edit starts from.
        self.placement, self.placement_order = None, None

    def __len__(self):
        return len(self.octree.order)

    def node_harmonics(self):
        """The device's NodeHarmonics of this cloud (its surfels' lobes and the node
        levels), made once: the bake sums the cloud's harmonics with it and the bounces
        re-sum their power with the same one."""
        device = self.device()      # first: a variant switch uploads anew, harmonics too
        if self._harmonics is None:
            from .node_harmonics import NodeHarmonics
            self._harmonics = NodeHarmonics(device.normals, device.radii,
                                            (device.start, device.count))
        return self._harmonics

    def _any_positive(self, name):
        """Whether any surfel's `name` array (mirror, caustic, ior) holds a positive value,
        read from the host copy where there is one, else on the device."""
        if self._host[name] is not None:
            return bool(np.any(self._host[name] > 0))
        import drjit as dr
        values = getattr(self._device, name)
        return bool(dr.any((dr.max(values) if dr.depth_v(values) > 1 else values) > 0))

    @property
    def has_mirrors(self):
        """Whether any surfel is a mirror (the camera gather then follows them)."""
        return self._any_positive('mirror')

    @property
    def has_glass(self):
        """Whether any surfel is glass (gathers then refract through them)."""
        return self._any_positive('ior')

    @property
    def has_caustics(self):
        """Whether any surfel's light came partly by way of mirrors or glass."""
        return self._any_positive('caustic')

    @property
    def areas(self):
        return np.pi * self.radii.astype(np.float64) ** 2

    def __repr__(self):
        return (f'PointCloud[surfels={len(self)}, nodes={self.octree.node_count}, '
                f'settings={self.settings}]')

    # -- device --------------------------------------------------------------------------
    def device(self):
        """Flat Dr.Jit arrays of this cloud for the current variant (uploaded once)."""
        import drjit as dr
        import mitsuba as mi
        if self._device is not None and self._device.variant == mi.variant():
            return self._device
        # Another variant's arrays (or none): from the host copies.
        sh_area, sh_power = self._host_harmonics()
        surfels = {name: to_device(getattr(mi, SURFEL_TYPES[name]), getattr(self, name), name)
                   for name in SURFEL_ARRAYS}
        self._device = device_cloud(surfels, self.octree, to_device(mi.Float, sh_area.ravel(),
                                    'sh_area'), to_device(mi.Float, sh_power.ravel(), 'sh_power'))
        self._harmonics = None
        dr.eval(*device_arrays(self._device))
        return self._device

    def _host_harmonics(self):
        """The node harmonics on the host (sh_area (M, 9), sh_power (M, 3, 9)),
        downloaded once from the device where they were summed."""
        t = self.octree
        if t.sh_area is None:
            t.sh_area = to_host(self._device.sh_area, 'sh_area').reshape(-1, SH_COEFFS)
        if t.sh_power is None:
            t.sh_power = to_host(self._device.sh_power, 'sh_power').reshape(-1, 3, SH_COEFFS)
        return t.sh_area, t.sh_power

    # -- files ---------------------------------------------------------------------------
    def save(self, path):
        """Writes the cloud to a compressed ``.npz`` file."""
        self._host_harmonics()
        arrays = {name: getattr(self, name) for name in SURFEL_ARRAYS}
        arrays.update({'octree_' + name: getattr(self.octree, name) for name in Octree.ARRAYS})
        meta = {'version': FILE_VERSION, 'settings': self.settings, 'timings': self.timings,
                'scene_key': self.scene_key}
        np.savez_compressed(path, meta=np.array(json.dumps(meta)), **arrays)

    @classmethod
    def load(cls, path):
        """Reads a cloud written by :meth:`save` (a path or a file object); raises
        ValueError naming the file and the fault of a truncated, foreign, inconsistent or
        corrupted file."""
        try:
            with np.load(path, allow_pickle=False) as data:
                arrays = {name: data[name] for name in data.files}
        except (zipfile.BadZipFile, EOFError, OSError, ValueError) as error:
            if isinstance(error, FileNotFoundError):
                raise
            raise ValueError(f"mi_pcb: point cloud file '{path}' is truncated or not a "
                             f"point cloud file ({type(error).__name__}: {error})") from None
        try:
            meta = json.loads(str(arrays.pop('meta')))
        except (KeyError, ValueError):
            raise ValueError(f"mi_pcb: point cloud file '{path}' has no readable "
                             "metadata") from None
        if meta.get('version') != FILE_VERSION:
            raise ValueError(f"mi_pcb: point cloud file '{path}' has version "
                             f"{meta.get('version')}, expected {FILE_VERSION}")
        check_cloud_arrays(path, arrays)
        octree = Octree(**{name: arrays['octree_' + name] for name in Octree.ARRAYS})
        cloud = cls(*(arrays[name] for name in SURFEL_ARRAYS[:6]), octree=octree,
                    settings=meta.get('settings'), timings=meta.get('timings'),
                    **{name: arrays[name] for name in SURFEL_ARRAYS[6:]})
        cloud.scene_key = meta.get('scene_key')
        return cloud

    def write_ply(self, path, exposure=1.0):
        """Binary PLY: position, normal, sRGB colour of (emission + radiance), radius."""
        linear = np.clip((self.emission + self.radiance) * exposure, 0.0, 1.0)
        srgb = np.where(linear <= 0.0031308, 12.92 * linear,
                        1.055 * np.power(linear, 1 / 2.4) - 0.055)
        vertex = np.empty(len(self), dtype=[
            ('x', '<f4'), ('y', '<f4'), ('z', '<f4'), ('nx', '<f4'), ('ny', '<f4'),
            ('nz', '<f4'), ('red', 'u1'), ('green', 'u1'), ('blue', 'u1'), ('radius', '<f4')])
        for i, axis in enumerate('xyz'):
            vertex[axis] = self.positions[:, i]
            vertex['n' + axis] = self.normals[:, i]
        for i, channel in enumerate(('red', 'green', 'blue')):
            vertex[channel] = np.round(srgb[:, i] * 255).astype(np.uint8)
        vertex['radius'] = self.radii
        header = ['ply', 'format binary_little_endian 1.0', f'element vertex {len(self)}']
        header += [f'property float {a}' for a in ('x', 'y', 'z', 'nx', 'ny', 'nz')]
        header += [f'property uchar {c}' for c in ('red', 'green', 'blue')]
        header += ['property float radius', 'end_header']
        with open(path, 'wb') as f:
            f.write(('\n'.join(header) + '\n').encode('ascii'))
            f.write(vertex.tobytes())
