"""The point-based gather: incoming light at shading points from the surfel octree.

Per lane, one symbolic ``dr.while_loop`` walks the depth-first node array with skip
indices and rasterizes what it meets into a per-lane raster (``dr.alloc_local``; see
:mod:`mi_pcb.raster`):

* a node wholly below the tangent plane is culled, and so is one facing away (by its
  normal cone, or with the lane behind every disc's plane) that would be accepted as
  one disc (a larger one is opened: discs seen from behind occlude, as in the exact ray
  cast);
* a node the lane lies outside of, whose area subtends less than ``max_solid_angle``,
  is accepted as one disc: a cap of directions of its projected area towards the lane
  (from its area harmonics) about its surfels' area-weighted mean position, shaped as
  the ellipse of their spread seen from the lane, if its light varies little enough:
  its solid angle times the relative spread of its surfels' radiance
  (:func:`~mi_pcb.node_harmonics.node_light_spread`) over 2, a bound of the light a
  cluster shows in the wrong place, below ``max_spread_solid_angle``;
* otherwise the node is opened; a leaf queues its surfels, each a disc tested exactly
  per pixel (ray-disc), which keeps corners and contact regions free of leaks.

Every element has a solid core (its true cap or disc; per pixel, the nearest core
wins); a disc also has a rim out to ``radius_scale`` (at least ``COVER_SCALE``) times its
radius. Then each pixel is resolved:
one that no core covers, or whose nearest rim lies clearly in front of its core (a gap
between discs, or a silhouette; any rim in front of a disc seen from behind), is ray cast
exactly through the octree. A node's radiance towards the lane is its power over its
projected area (both from spherical harmonics), a surfel's is its outgoing radiance; a
pixel that sees nothing contributes nothing (emitters are direct lighting), or, given an
``environment``, the environment's radiance in its direction (:mod:`mi_pcb.env_light`:
the environment occluded by the cloud), where a second cast with larger discs finds it
open too if one is asked for (closing the gaps of camera-mode clouds). The sum over
pixels of weight x radiance is returned, weights from a lobe (default: each pixel's exact
cosine-weighted solid angle).

The raster is turned about the normal by a per-lane angle (``rotation``, a number in
[0, 1) per gather): a fixed raster gives neighbouring shading points of a surface the
same pixel layout, so its discretisation error is the same smooth function of position
everywhere and shows as stripes; random angles turn it into noise uncorrelated between
gathers (as micro-rendering does).
Each gather also samples every pixel at its own point, jittered over the pixel
(:func:`raster_jitter`, hashed from the rotation; :func:`pixel_sample`): a pixel's fixed
centroid left the band of directions near the horizon unseen, which turning does not
change (it moves pixels only around the normal).

Where the gathers are fewer than the lanes a GPU holds (the surfels' own, in the bounce
solve), a gather's walk can run as one lane per subtree of the root, their rasters
merged per pixel afterwards (:func:`_split_walk`): the same rasters, with the lanes'
loops a few times shorter.

:func:`reference_gather` is the slow obvious version: every pixel's ray cast against
every surfel disc, no octree, no clusters.
"""

from dataclasses import dataclass

import drjit as dr
import mitsuba as mi
import numpy as np

from .node_harmonics import node_light_spread, node_sums
from .parameters import parameter
from .point_cloud import NODE_RECORD, SPREAD_TERMS
from .raster import make_raster
from .edge_clips import CLIP_ARRAYS
from .raycast import (BACKFACE_BIAS, CENTRE_BIAS, NO_HIT, PLANE_TOLERANCE, box_span,
                      disc_at, opaque_constant,
                      raycast_brute_force, raycast_octree, within_edges)
from .sh import SH_COEFFS, sh_basis

#: Element ids in the raster: surfel index, or node index with this bit set.
NODE_FLAG = 0x80000000
NO_ELEMENT = 0xFFFFFFFF
#: A raster pixel whose nearest core is a disc seen from behind: occluded, sends nothing.
BACK_FACE = 0xFFFFFFFE
#: A split walk (gather's `split`) runs for fewer gathers than this: a GPU holds about
#: this many lanes at once (an H100: 132 x 2048), and gathers are long loops, latency-
#: bound where lanes are few. (The Cornell box's 19 317 surfels walked 6 240 loop steps
#: on average, at most 10 564; split into its 6 normal classes, at most 4 739 a lane.)
SPLIT_BELOW_LANES = 1 << 17
#: and where the split rasters fit this many pixels (12 bytes each: 1.5 GiB).
MAX_SPLIT_PIXELS = 1 << 27


def is_cap(element):
    """Whether raster elements (Dr.Jit or numpy arrays of ids) are a node's cap: a node
    id, not NO_ELEMENT nor BACK_FACE (the two ids above every node's)."""
    return (element >= NODE_FLAG) & (element < BACK_FACE)


#: Discs are splatted (rim) and ray cast at no less than this multiple of their radius.
#: A disc has its surfel's share of the surface as area, so true discs cannot
#: tile it: circles of the cells' area leave 9 % of a hexagonal layout and more of a
#: stratified one uncovered, and a ray cast at radius_scale 1.0 saw through the surface
#: there (-24 % indirect light on the Cornell box). 1.5 is the default radius_scale, the
#: scale at which the area mode's layouts were checked to close (sphere furnace:
#: 1e-4 of the hemisphere lost at 2 000 surfels).
COVER_SCALE = 1.5


#: Most mirror reflections and glass refractions a gather pixel follows (see
#: :func:`follow_mirrors`).
MAX_MIRROR_BOUNCES = 4

#: Most glass discs a ray inside glass passes unbent (see :func:`follow_mirrors`).
MAX_GLASS_PASSES = 8


@dataclass(frozen=True)
class GatherSettings:
    """Gather parameters: defaults, ranges and docs in mi_pcb.parameters (the ``pcb``
    rows), which checks each value on creation."""
    max_solid_angle: float = parameter('pcb', 'max_solid_angle').default
    raster_res: int = parameter('pcb', 'raster_res').default
    radius_scale: float = parameter('pcb', 'radius_scale').default
    max_spread_solid_angle: float = parameter('pcb', 'max_spread_solid_angle').default

    @property
    def disc_scale(self):
        """Scale of the discs' rims and of the exact ray casts: radius_scale, but never
        below COVER_SCALE. The rim must reach as far as the cast discs, or the pixels
        where those differ from the cores are never disputed (radius_scale 1.0 with the
        cast alone at 1.5 still lost 2-3 % of one bounce on the Cornell box)."""
        return max(self.radius_scale, COVER_SCALE)

    def __post_init__(self):
        for name in ('max_solid_angle', 'raster_res', 'radius_scale', 'max_spread_solid_angle'):
            object.__setattr__(self, name, parameter('pcb', name).check(getattr(self, name)))


class DeviceRaster:
    """Raster tables on the device: pixel directions and weights, and the list of the
    pixels with weight (`count` of them)."""

    def __init__(self, res):
        r = make_raster(res)
        self.res, self.size, self.count = res, r.size, len(r.pixels)
        self.direction = mi.Vector3f(r.direction.T.astype(np.float32))
        self.cos_weight = mi.Float(r.cos_weight.astype(np.float32))
        self.pixels = mi.UInt32(r.pixels.astype(np.uint32))


_RASTERS = {}


def device_raster(res):
    """The raster tables for `res`, uploaded once per variant."""
    key = (mi.variant(), res)
    if key not in _RASTERS:
        _RASTERS[key] = DeviceRaster(res)
    return _RASTERS[key]


@dataclass
class GatherResult:
    radiance: object   # mi.Color3f: sum over pixels of lobe weight x radiance
    occlusion: object  # mi.Float: cosine-weighted covered fraction of the hemisphere
    cost: object       # mi.UInt32: loop iterations (nodes, surfels, pixels)
    nearness: object = None  # mi.Float: cosine-weighted mean over the hemisphere of
                             # 1 / distance (0 where uncovered): 1 / Ward's harmonic mean
                             # distance
    elements: object = None  # mi.UInt32 (lane * pixel count + q): what each pixel saw
    tints: object = None     # mi.Color3f (as elements): the mirrors' reflectance on the way
    arrivals: object = None  # mi.Vector3f (as elements): the light's direction off the element


def _cap_box(local, cos_alpha, res):
    """Pixel rows/columns [i0, i1] x [j0, j1] that can hold directions of the cap of
    angular radius alpha around `local`: each component c = cos(theta) ranges over
    [cos(min(pi, theta + alpha)), cos(max(0, theta - alpha))]."""
    cos_a = dr.clip(cos_alpha, -1.0, 1.0)
    sin_a = dr.safe_sqrt(1.0 - cos_a * cos_a)

    def span(c):
        s = dr.safe_sqrt(1.0 - c * c)
        lo = dr.select(c <= -cos_a, -1.0, c * cos_a - s * sin_a)
        hi = dr.select(c >= cos_a, 1.0, c * cos_a + s * sin_a)
        first = dr.clip(mi.Int32(dr.floor((lo + 1.0) * (0.5 * res))), 0, res - 1)
        last = dr.clip(mi.Int32(dr.floor((hi + 1.0) * (0.5 * res))), 0, res - 1)
        return first, last
    i0, i1 = span(local.x)
    j0, j1 = span(local.y)
    return i0, i1, j0, j1


#: The smallest eigenvalue a cap's projected spread keeps, relative to its trace: a
#: node of surfels in a line (seen along its plane) still gets an ellipse.
MIN_SPREAD = 1e-5


def _cap_ellipse(cloud, node, active, e_dir, dist, area):
    """The ellipse of a node's cap, seen along `e_dir` from `dist` away: the node's
    spread (DeviceCloud.spread) projected on the plane across `e_dir` (basis
    mi.Frame3f(e_dir).s, .t), scaled so that its area is `area`. Returns its inverse
    matrix (a, b, c: the cap holds a q_s^2 + 2 b q_s q_t + c q_t^2 <= 1) and its longest
    semi-axis over `dist` (at most 1): a bound of the sine of the angle it spans from p,
    for its pixel box."""
    terms = len(SPREAD_TERMS)
    xx, yy, zz, xy, xz, yz = (dr.gather(mi.Float, cloud.spread, node * terms + k, active)
                              for k in range(terms))
    f = mi.Frame3f(e_dir)

    def form(u, v):                   # u^T C v
        return (u.x * (xx * v.x + xy * v.y + xz * v.z) + u.y * (xy * v.x + yy * v.y + yz * v.z)
                + u.z * (xz * v.x + yz * v.y + zz * v.z))
    # Positive semi-definite whatever the float32 rounding, then no thinner than
    # MIN_SPREAD allows.
    a, c = dr.maximum(form(f.s, f.s), 0.0), dr.maximum(form(f.t, f.t), 0.0)
    b = dr.clip(form(f.s, f.t), -dr.sqrt(a * c), dr.sqrt(a * c))
    floor = MIN_SPREAD * dr.maximum(a + c, 1e-30)
    a, c = a + floor, c + floor
    det = dr.maximum(a * c - b * b, 1e-30)
    # Area pi sqrt(det(k C)) = area: k = area / (pi sqrt(det)).
    k = area / (dr.pi * dr.sqrt(det))
    inverse = mi.Vector3f(c, -b, a) / (k * det)
    longest = k * (0.5 * (a + c) + dr.sqrt(dr.square(0.5 * (a - c)) + b * b))
    return inverse, dr.minimum(1.0, dr.sqrt(longest) / dr.maximum(dist, 1e-30))


def _in_ellipse(d, cos_d, e_dir, dist, inverse):
    """Whether the ray along `d` (cos_d = d . e_dir) from p meets the plane across
    `e_dir` at `dist` inside the cap ellipse of inverse matrix `inverse`
    (:func:`_cap_ellipse`)."""
    f = mi.Frame3f(e_dir)
    t = dist / dr.maximum(cos_d, 1e-30)
    qs, qt = t * dr.dot(d, f.s), t * dr.dot(d, f.t)
    return (cos_d > 0) & (inverse.x * qs * qs + 2.0 * inverse.y * qs * qt
                          + inverse.z * qt * qt <= 1.0)


def _sh_at(coeffs, node, offset, stride, basis, active):
    """sum_k coeffs[node * stride + offset + k] basis[k]."""
    base = node * stride + offset
    value = dr.gather(mi.Float, coeffs, base, active) * basis[0]
    for k in range(1, SH_COEFFS):
        value += dr.gather(mi.Float, coeffs, base + k, active) * basis[k]
    return value


def element_radiance(cloud, radiance, sh_power, element, towards, active):
    """Radiance an element (surfel or node id) sends along the world direction
    `towards` (pointing from the element to the receiver)."""
    is_node = active & (element >= NODE_FLAG)
    is_surfel = active & (element < NODE_FLAG)
    node = element & (NODE_FLAG - 1)
    basis = sh_basis(towards.x, towards.y, towards.z)
    area = _sh_at(cloud.sh_area, node, 0, SH_COEFFS, basis, is_node)
    power = mi.Color3f(*(_sh_at(sh_power, node, c * SH_COEFFS, 3 * SH_COEFFS, basis, is_node)
                         for c in range(3)))
    node_radiance = dr.select(area > 0, dr.maximum(power / dr.maximum(area, 1e-30), 0.0), 0.0)
    surfel_radiance = dr.gather(mi.Color3f, radiance, element, is_surfel)
    return dr.select(is_node, node_radiance, surfel_radiance)


def raster_frame(n, rotation=None):
    """The raster's frame: ``mi.Frame3f(n)`` turned about n by 2 pi `rotation` (per lane,
    in [0, 1); None: not turned). Pixel weights are unchanged by the turn: the Nusselt
    grid's pixels only move around the unit disc."""
    frame = mi.Frame3f(n)
    if rotation is None:
        return frame
    sin, cos = dr.sincos(2.0 * dr.pi * mi.Float(rotation))
    return mi.Frame3f(cos * frame.s + sin * frame.t, cos * frame.t - sin * frame.s, frame.n)


def point_rotation(p):
    """A raster rotation in [0, 1) hashed from the bits of a point's coordinates: for
    callers with no sampler at hand (lanes compacted or gathered from elsewhere); distinct
    shading points get unrelated angles."""
    bits = [dr.reinterpret_array(mi.UInt32, c) for c in (p.x, p.y, p.z)]
    return mi.sample_tea_float32(mi.sample_tea_32(bits[0], bits[1])[0], bits[2])


def index_rotation(index):
    """A raster rotation in [0, 1) hashed from an element index (the surfel gathers)."""
    return mi.sample_tea_float32(mi.UInt32(index), mi.UInt32(0x2545F491))


def raster_jitter(rotation):
    """Where a lane samples each raster pixel: an offset in [0, 1)^2 of the pixel's side,
    hashed from the lane's raster rotation (None, with no rotation: each pixel's
    centroid). Every call with one rotation gives the same offsets (a recorded gather's
    pixels are re-integrated along the same directions)."""
    if rotation is None:
        return None
    bits = dr.reinterpret_array(mi.UInt32, mi.Float(rotation))
    a, b = mi.sample_tea_32(bits, mi.UInt32(0x68E31DA4))
    return mi.Point2f(mi.Float(a >> 8), mi.Float(b >> 8)) * (1.0 / (1 << 24))


#: A pixel sample this close to the unit circle (squared radius) is not taken: its
#: direction would lie in the tangent plane.
RIM_LIMIT = 1.0 - 1e-4


def pixel_sample(raster, k, jitter, active=True):
    """Pixel k's sample: (local direction, z along the normal; weight). With no `jitter`,
    the pixel's cosine-weighted centroid and its weight (the projected area of its part
    of the unit disc). With one (:func:`raster_jitter`), the point at that offset in the
    pixel, lifted onto the hemisphere, and the pixel's whole area where the point lies
    in the unit disc (else 0): over the offsets, weight x radiance is an unbiased
    estimate of the pixel's light, rim pixels included (the sum over pixels is pi on
    average; :func:`_normalised` makes it pi in every lane). The centroid alone cannot
    see light close to the horizon: directions within 10 degrees of the tangent plane
    were never sampled at raster_res 12, and half of the band within 16 degrees (a
    street's sky beyond the houses across it: -10 % in blue on their walls)."""
    if jitter is None:
        return (dr.gather(mi.Vector3f, raster.direction, k, active),
                dr.gather(mi.Float, raster.cos_weight, k, active))
    side = 2.0 / raster.res
    xy = mi.Point2f(mi.Float(k // raster.res), mi.Float(k % raster.res)) * side - 1.0 \
        + side * jitter
    r2 = dr.squared_norm(xy)
    inside = r2 < RIM_LIMIT
    return (mi.Vector3f(xy.x, xy.y, dr.safe_sqrt(1.0 - r2)),
            dr.select(inside, side * side, 0.0))


def _normalised(weights, *sums):
    """`sums` (per lane, over the pixels) scaled so that the lane's pixel `weights` sum
    to pi: a closed furnace (every pixel sees a surfel) stays exact with jittered
    pixels, whose weights sum to pi only on average."""
    scale = dr.pi / dr.maximum(weights, 1e-30)
    return tuple(value * scale for value in sums)


def _nodes_holding(cloud, flags):
    """Per node (mi.Bool): whether its subtree holds a surfel with `flags` (mi.Bool per
    surfel); a node's surfels are the range [start, start + count)."""
    holds = node_sums(mi.UInt32(flags), 1, cloud.start, cloud.count) > 0.5
    dr.eval(holds)
    return holds


def cosine_lobe(direction, cos_weight):
    """Default lobe: the pixel's cosine-weighted solid angle (sum over pixels: pi)."""
    return mi.Color3f(cos_weight)


def gather(cloud, p, n, settings, radiance=None, sh_power=None, lobe=cosine_lobe,
           active=True, record=False, rotation=None, mirror_tint=None, environment=None,
           mirror_bounces=MAX_MIRROR_BOUNCES, glass_ior=None, light_spread=None,
           split=False):
    """Gathers incoming light at points p (mi.Point3f) with normals n (mi.Vector3f).

    `cloud` is a :class:`~mi_pcb.point_cloud.DeviceCloud`; `radiance` (surfel outgoing
    radiance, mi.Color3f) and `sh_power` (27 floats per node) default to the cloud's.
    `lobe(local_direction, cos_weight)` weights each pixel (local frame:
    ``mi.Frame3f(n)``, whatever the rotation). `rotation` (mi.Float in [0, 1) per lane,
    or None) turns the raster about n by 2 pi rotation (:func:`raster_frame`).
    With `record`, the result keeps the element each pixel saw: visibility does not
    depend on radiance, so :func:`regather` re-integrates new radiance without a walk
    (give it the same rotation).
    `mirror_tint` (mi.Color3f per surfel, or None): the delta reflectance of mirror
    surfels (0 elsewhere); a pixel that sees a mirror surfel follows its reflection
    (:func:`follow_mirrors`), and with `glass_ior` (mi.Float per surfel, 0 but on glass)
    one that sees a glass surfel refracts through it; at most `mirror_bounces` of these
    (a path length that max_depth allows; at most MAX_MIRROR_BOUNCES); with `record`,
    the result keeps each pixel's tint and arrival direction too, for :func:`regather`.
    `light_spread` (mi.Float per node, or None: summed here from `radiance`): the
    relative spread of each node's light (:func:`~mi_pcb.node_harmonics.node_light_spread`
    of `radiance`), which the cut reads (callers that gather often with one radiance
    pass it, made once).
    `environment` (or None): (lanes, radiance, cover_scale): in `lanes` (mi.Bool), the
    pixels that see no element take ``radiance(d, active)``, the radiance (mi.Color3f)
    arriving from world directions d (0 where not active); with a `cover_scale` above
    ``disc_scale`` (else None), only those that a second cast, with discs of that
    multiple of their radius, finds open too. Not with `record` (regather re-integrates
    the cloud's light alone).
    With `split`, where the lanes are few enough (:func:`_split_walk`), each lane's walk
    runs as one lane per subtree of the root, for a GPU that holds more lanes than there
    are gathers (the same result; two launches more: the inputs evaluated together, and
    the walk).
    """
    if record and environment is not None:
        raise ValueError('mi_pcb: gather records no environment light (record and '
                         'environment together)')
    if mirror_bounces < 1:
        mirror_tint, glass_ior = None, None
    follows = mirror_tint is not None or glass_ior is not None
    radiance = cloud.radiance if radiance is None else radiance
    sh_power = cloud.sh_power if sh_power is None else sh_power
    if light_spread is None:
        light_spread = node_light_spread(radiance, cloud.radii, cloud.start, cloud.count)
    raster = device_raster(settings.raster_res)
    res = raster.res
    p, n = mi.Point3f(p), mi.Vector3f(n)
    frame, jitter = raster_frame(n, rotation), raster_jitter(rotation)
    active = mi.Bool(active)
    scale = settings.disc_scale
    node_count = opaque_constant(mi.UInt32, cloud.node_count)
    max_solid_angle = opaque_constant(mi.Float, settings.max_solid_angle)
    # (solid x spread / 2 < max_spread_solid_angle, as solid x spread < twice it.)
    max_spread_solid_angle = opaque_constant(mi.Float, 2.0 * settings.max_spread_solid_angle)
    # Nodes holding mirror or glass surfels are never one cluster: their pixels must
    # meet those surfels themselves to follow them.
    holds_mirror = _nodes_holding(cloud, _is_delta_surfel(mirror_tint, glass_ior)) \
        if follows else None

    def walk(p, n, frame, jitter, active, first_node, node_end):
        """The walk of lanes (p, n) over nodes [first_node, node_end): their rasters
        (depth, ids, rim) and loop iterations."""
        width = dr.width(p)
        # Per pixel: nearest solid (core) depth and element, nearest rim depth.
        depth = dr.alloc_local(mi.Float, raster.size, dr.full(mi.Float, dr.inf, width))
        ids = dr.alloc_local(mi.UInt32, raster.size, dr.full(mi.UInt32, NO_ELEMENT, width))
        rim = dr.alloc_local(mi.Float, raster.size, dr.full(mi.Float, dr.inf, width))
        zero_u = dr.zeros(mi.UInt32, width)
        zero_f = dr.zeros(mi.Float, width)
        state = dict(node=zero_u + first_node, j=mi.UInt32(zero_u), j_end=mi.UInt32(zero_u),
                     cursor=mi.UInt32(zero_u), box_size=mi.UInt32(zero_u),
                     box_i=mi.UInt32(zero_u), box_j=mi.UInt32(zero_u), box_w=zero_u + 1,
                     e_id=mi.UInt32(zero_u), e_is_node=dr.zeros(mi.Bool, width),
                     e_pos=dr.zeros(mi.Point3f, width), e_nrm=dr.zeros(mi.Vector3f, width),
                     e_r=mi.Float(zero_f), e_dir=dr.zeros(mi.Vector3f, width),
                     e_ell=dr.zeros(mi.Vector3f, width),
                     e_dist=mi.Float(zero_f), e_half=dr.zeros(mi.Vector3f, width),
                     e_boxc=dr.zeros(mi.Point3f, width),
                     **{'e_' + name: dr.zeros(mi.Vector3f, width) for name in CLIP_ARRAYS},
                     cost=mi.UInt32(zero_u))
        names = tuple(state)

        def cond(*values):
            s = dict(zip(names, values[:-3]))
            return active & ((s['cursor'] < s['box_size']) | (s['j'] < s['j_end'])
                             | (s['node'] < node_end))

        def body(*values):
            s = dict(zip(names, values[:-3]))
            depth, ids, rim = values[-3:]

            busy = active & (s['cursor'] < s['box_size'])

            # 1. A lane with no pixels pending takes the next queued surfel of a leaf,
            take_s = active & ~busy & (s['j'] < s['j_end'])
            js = s['j']
            sp, sr, sm = disc_at(cloud, js, take_s)
            sr = sr * scale
            sv = sp - p
            # A disc seen from behind is splatted too: it occludes, as in the exact ray cast
            # (culling it let pixels see through gaps of a solid's near side onto the
            # front-facing discs behind it: +2 % light against reference_gather).
            ok_s = take_s & (dr.dot(sv, n) > PLANE_TOLERANCE * sr)
            back_s = dr.dot(sm, sv) >= 0
            # Glass is refracted through from either side: its back is kept by id.
            back_s &= ~_is_glass(glass_ior, js, take_s)
            s['j'] = dr.select(take_s, js + 1, js)

            # 2. or tests a node: cull, accept as one disc, or open.
            take_n = active & ~busy & ~take_s & (s['node'] < node_end)
            node = s['node']
            # (The node's fields in one packet load: point_cloud.NODE_RECORD.)
            record = dr.gather(mi.ArrayXf, cloud.nodes, node, take_n,
                               shape=(NODE_RECORD, width))
            centre, half, nv, dist_n, radius_n, below = _node_reach(
                mi.Point3f(record[0], record[1], record[2]),
                mi.Point3f(record[3], record[4], record[5]), p, n)
            outside = dist_n > radius_n
            # Facing away: the angle between the cone axis and the direction to p exceeds
            # pi/2 + cone + spread (spread: the bounding sphere's angular radius), in cosines.
            axis = mi.Vector3f(record[8], record[9], record[10])
            cone_sin, cone_cos = record[11], record[12]
            spread_sin = dr.minimum(radius_n / dr.maximum(dist_n, 1e-30), 1.0)
            spread_cos = dr.safe_sqrt(1.0 - spread_sin * spread_sin)
            sum_sin = cone_sin * spread_cos + cone_cos * spread_sin
            sum_cos = cone_cos * spread_cos - cone_sin * spread_sin
            view_cos = dr.dot(axis, -nv) / dr.maximum(dist_n, 1e-30)
            facing_away = outside & (sum_cos > 0) & (view_cos <= -sum_sin)
            # Or behind the plane of every disc: n_i . (p - x_i) <= 0 for each surfel i, bound
            # by the axis a, the box and the cone (|n_i - a| <= its chord). Exact for flat
            # nodes, where the cone test leaves a band of spread on either side of the plane:
            # a wall's outer face, seen from inside the room near the wall's own plane.
            chord = dr.safe_sqrt(2.0 * (1.0 - cone_cos))
            facing_away |= outside & (dr.dot(axis, -nv) + dr.dot(half, dr.abs(axis))
                                      + chord * (dist_n + radius_n) <= 0)
            solid = record[13] / dr.maximum(dist_n * dist_n, 1e-30)
            small = outside & (solid < max_solid_angle)
            # A node facing away is culled only where it would be accepted as one disc (its
            # back sends nothing, and clusters do not occlude by their back); a larger one is
            # opened so that its discs occlude what lies behind them, as they do in the ray cast.
            cull = take_n & (below | (facing_away & small))
            # Clusters carry a bias against reference_gather, bounded by tests (test_gather):
            # the node harmonics sum clamped cosines truncated to order 2 (0.094 instead of 0
            # at grazing per unit area), and a cap stands for its node's surfels as one
            # elliptic patch (see the splat below). Accepting only nodes whose normal cone faces
            # p wholly (their harmonics are then linear) doubled the gather's time for 0.2 %
            # of the image means.
            accept = take_n & ~cull & small
            # A cluster shows its surfels' mean light L over its whole cap, but where part
            # of it is hidden (behind a partition, round a corner) the part seen may be
            # brighter or darker: if a fraction f of the node's area is seen, the light
            # shown wrongly is solid x f |L_seen - L| <= solid x sqrt(f (1 - f)) sigma <=
            # solid x sigma / 2 (Cauchy-Schwarz; sigma: the area-weighted standard
            # deviation of its radiance). Relative to L that is solid x spread / 2, which
            # must stay below max_spread_solid_angle: a node whose light varies is opened
            # until its parts are small or even enough. Uniform nodes (spread 0) are cut as
            # before. (Culling a node facing away keeps the plain test: it sends nothing.)
            # The hidden-light room's clusters straddling the partition's line, half lit and
            # half dark, showed the bright half's light on the dark side: +12 / +17 / +18 %
            # of the image's channel means, now +2 / +3 / +3 % (docs/RESULTS.md).
            # (Uniform ones whatever the threshold: at 0 too, as the parameter says.)
            spread = dr.gather(mi.Float, light_spread, node, accept)
            accept &= (spread == 0) | (solid * spread < max_spread_solid_angle)
            if holds_mirror is not None:
                accept &= ~dr.gather(mi.Bool, holds_mirror, node, take_n)
            skip = dr.reinterpret_array(mi.UInt32, record[7])
            leaf = skip == node + 1
            open_leaf = take_n & ~cull & ~accept & leaf
            first = dr.reinterpret_array(mi.UInt32, record[14])
            s['j'] = dr.select(open_leaf, first, s['j'])
            s['j_end'] = dr.select(open_leaf, first + dr.reinterpret_array(mi.UInt32, record[15]),
                                   s['j_end'])
            s['node'] = dr.select(take_n, dr.select(take_n & ~cull & ~accept & ~leaf, node + 1,
                                                    skip), node)
            # An accepted node's cap: its projected area towards p (area harmonics), about
            # the area-weighted mean of its surfels. About its box's centre, the cap of a
            # node that a face not aligned with the axes fills in part spilled onto the
            # empty rest of the box, in front of what lies behind, while the exact cast
            # found the face's surfels where the cap left them open (a block turned 45
            # degrees: +24 % of its top's light; now +5 %, test_gather test13).
            cap_c = dr.gather(mi.Point3f, cloud.centroid, node, accept)
            cv = cap_c - p
            dist_c = dr.norm(cv)
            toward_p = -cv / dr.maximum(dist_c, 1e-30)
            area_p = _sh_at(cloud.sh_area, node, 0, SH_COEFFS,
                            sh_basis(toward_p.x, toward_p.y, toward_p.z), accept)
            ok_n = accept & (area_p > 0)
            # The cap's shape: the ellipse of its surfels' spread as seen from p (their
            # covariance projected on the plane across the view), scaled to the projected
            # area. A round cap held by its node's box covered only a disc's width of a
            # thin node's strip (a block's vertical side seen from above: -6.6 % of its
            # light, the pixels left to the floor's caps behind it).
            e_ell, cap_sin = _cap_ellipse(cloud, node, ok_n, -toward_p, dist_c, area_p)
            # Its solid pixels lie in its box, within the box's diameter of the centroid:
            # that bounds the pixel box too (a grazing flat node's ellipse is long).
            cap_sin = dr.minimum(cap_sin, 2.0 * radius_n / dr.maximum(dist_c, 1e-30))

            # New element (surfel or node): set it up and queue the pixel box of its cap (a
            # node) or of its disc's rim (a surfel).
            new = ok_s | ok_n
            ev = dr.select(ok_n, cv, sv)
            e_dist = dr.norm(ev)
            e_dir = ev / dr.maximum(e_dist, 1e-30)
            sin_s = dr.select(ok_n, cap_sin, dr.minimum(1.0, sr / dr.maximum(e_dist, 1e-30)))
            box_cos = dr.safe_sqrt(1.0 - sin_s * sin_s)
            i0, i1, j0, j1 = _cap_box(frame.to_local(e_dir), box_cos, res)
            box_w = mi.UInt32(j1 - j0 + 1)
            s['box_i'] = dr.select(new, mi.UInt32(i0), s['box_i'])
            s['box_j'] = dr.select(new, mi.UInt32(j0), s['box_j'])
            s['box_w'] = dr.select(new, box_w, s['box_w'])
            s['box_size'] = dr.select(new, mi.UInt32(i1 - i0 + 1) * box_w, s['box_size'])
            s['cursor'] = dr.select(new, 0, s['cursor'])
            s['e_id'] = dr.select(new, dr.select(ok_n, node | NODE_FLAG,
                                                 dr.select(back_s, BACK_FACE, js)), s['e_id'])
            s['e_is_node'] = dr.select(new, ok_n, s['e_is_node'])
            s['e_pos'] = dr.select(new, dr.select(ok_n, cap_c, sp), s['e_pos'])
            s['e_boxc'] = dr.select(new, centre, s['e_boxc'])
            s['e_nrm'] = dr.select(new, dr.select(ok_n, axis, sm), s['e_nrm'])
            s['e_r'] = dr.select(new, sr, s['e_r'])
            s['e_dir'] = dr.select(new, e_dir, s['e_dir'])
            s['e_ell'] = dr.select(ok_n, e_ell, s['e_ell'])
            s['e_dist'] = dr.select(new, e_dist, s['e_dist'])
            s['e_half'] = dr.select(new, half, s['e_half'])
            # A disc stops at its mesh's edges (a cap has none).
            for name in CLIP_ARRAYS:
                s['e_' + name] = dr.select(new, dr.gather(mi.Vector3f, getattr(cloud, name), js,
                                                          ok_s), s['e_' + name])

            # 3. Splat one pixel of the pending element's box (a new element starts at once):
            #    its core (the true disc, or the cap within its node's box) is solid; a
            #    disc's rim out to radius_scale, and a cap's node box, only mark the pixel as
            #    disputed. (Rims out to radius_scale around caps, tried before the boxes, sent
            #    the pixels a farther core held to the exact cast: bleeding_room's walls 2 %
            #    short in red.)
            splat = active & (s['cursor'] < s['box_size'])
            k = (s['box_i'] + s['cursor'] // s['box_w']) * res + s['box_j'] \
                + s['cursor'] % s['box_w']
            local_k, w_k = pixel_sample(raster, k, jitter, splat)
            d_k = frame.to_world(local_k)
            cos_m = dr.dot(d_k, s['e_nrm'])
            t_s = dr.dot(s['e_pos'] - p, s['e_nrm']) / cos_m
            q_k = p + t_s * d_k - s['e_pos']
            q2 = dr.squared_norm(q_k)
            on_plane = (dr.abs(cos_m) > 1e-12) & (t_s > 0)
            r2 = s['e_r'] * s['e_r']
            front = on_plane & within_edges(q_k, [s['e_' + name] for name in CLIP_ARRAYS])
            core_s, rim_s = front & (q2 * (scale * scale) <= r2), front & (q2 <= r2)
            cos_k = dr.dot(d_k, s['e_dir'])
            is_node = s['e_is_node']
            valid = splat & (w_k > 0)
            # A cap (an elliptic stand-in of its node's projected area) is solid only where
            # the pixel's ray passes through its node's box, and its whole box is its rim. Round
            # caps spilled past a tall wall node's corner onto the ceiling beyond, and left
            # the corners of a block's faces open to the caps behind it: bleeding_room's
            # surfel light with clusters was +1.0..1.4 % in red and -2 % in blue against
            # discs alone, where the covered surfels (mi_pcb.solids) no longer hid it; now
            # within 0.6 %. Disputed pixels go to the exact cast as a disc's rim sends them.
            box_near, box_far = box_span(s['e_boxc'] - s['e_half'], s['e_boxc'] + s['e_half'], p,
                                         dr.rcp(d_k))
            in_box = box_far >= dr.maximum(box_near, 0.0)
            core = valid & dr.select(is_node, _in_ellipse(d_k, cos_k, s['e_dir'], s['e_dist'],
                                                          s['e_ell']) & in_box, core_s)
            in_rim = valid & ~core & dr.select(is_node, in_box, rim_s)
            # A disc seen from behind is pushed back a little, as in the exact cast: the
            # inward twin of a two-sided solid's surfel lies on it, and the first of the two
            # splatted took the pixel (black where the twin came first: its order is the
            # octree's, in which the twins are two normal classes apart).
            # A cap lies on its node's mean plane through the centroid, within its box along
            # the pixel's ray: at the centroid's distance for every pixel, a cap of the
            # ceiling hidden 1 cm behind a light panel (another layer, mi_pcb.octree) took
            # the pixels where its centroid lay nearer than the panel cap's.
            t_cap = dr.clip(dr.select(on_plane, t_s, box_near), dr.maximum(box_near, 0.0), box_far)
            # Of overlapping discs of one plane, the one centred nearest takes the pixel (as
            # in the exact cast: CENTRE_BIAS).
            t_hit = dr.select(is_node, t_cap,
                              t_s + dr.select(s['e_id'] == BACK_FACE, BACKFACE_BIAS * s['e_r'], 0.0)
                              + CENTRE_BIAS * q2 / s['e_r'])
            win = core & (t_hit < depth.read(k, core))
            depth.write(t_hit, k, win)
            ids.write(s['e_id'], k, win)
            t_rim = dr.select(is_node, dr.maximum(box_near, 0.0), t_hit)
            rim.write(t_rim, k, in_rim & (t_rim < rim.read(k, in_rim)))
            s['cursor'] = dr.select(splat, s['cursor'] + 1, s['cursor'])
            s['cost'] = dr.select(active, s['cost'] + 1, s['cost'])
            return tuple(s[name] for name in names) + (depth, ids, rim)

        values = dr.while_loop(state=tuple(state.values()) + (depth, ids, rim), cond=cond,
                               body=body, labels=names + ('depth', 'ids', 'rim'),
                               label='mi_pcb.gather')
        cost = values[names.index('cost')]
        depth, ids, rim = values[-3:]
        return depth, ids, rim, cost

    if split and _splits(cloud, _lane_count(p, n, rotation, active), raster):
        depth, ids, rim, cost = _split_walk(walk, cloud, p, n, rotation, active, raster)
    else:
        depth, ids, rim, cost = walk(p, n, frame, jitter, active, 0, node_count)
    return _resolve(cloud, radiance, sh_power, raster, settings, p, frame, jitter, depth, ids,
                    rim, lobe, cost, active, record, mirror_tint, environment,
                    min(mirror_bounces, MAX_MIRROR_BOUNCES), glass_ior)


def _node_reach(bmin, bmax, p, n):
    """The walk's first look at a node's box (bmin, bmax) from p: its centre and half
    size, the offset to the centre and its length, the box's bounding radius, and whether
    the box lies wholly below p's tangent plane (normal n)."""
    centre = 0.5 * (bmin + bmax)
    half = 0.5 * (bmax - bmin)
    nv = centre - p
    below = dr.dot(nv, n) + dr.dot(half, dr.abs(n)) <= 0
    return centre, half, nv, dr.norm(nv), dr.norm(half), below


def _splits(cloud, width, raster):
    """Whether a gather of `width` lanes splits its walk (gather's `split`): the root has
    subtrees, the gathers are fewer than SPLIT_BELOW_LANES and their split rasters fit
    MAX_SPLIT_PIXELS."""
    parts = len(cloud.subtrees)
    return parts > 1 and width < SPLIT_BELOW_LANES and \
        width * parts * raster.size <= MAX_SPLIT_PIXELS


def _lane_count(*values):
    """The width the values (arrays, or None) broadcast to."""
    return max(dr.width(v) for v in values if v is not None)


def _split_walk(walk, cloud, p, n, rotation, active, raster):
    """`walk`'s rasters and costs of lanes (p, n), each walked as one lane per subtree of
    the root (``cloud.subtrees``, the normal classes: no node is walked twice), merged:
    per pixel the nearest core of the subtrees, in their depth-first order (a tie goes to
    the first, as in one walk), and the nearest rim; the costs summed. The rasters of one
    walk over every node, with as many times the lanes. (Where a lane would not open the
    root, one walk over every node runs in its first part's lane.) The subtrees' rasters pass
    through device memory (pixel-major, the lanes side by side), so the walk is a launch
    of its own."""
    width = _lane_count(p, n, rotation, active)
    parts, size = len(cloud.subtrees), raster.size
    # (Sizes as kernel inputs: one kernel serves every cloud.)
    lanes, across = opaque_constant(mi.UInt32, width * parts), opaque_constant(mi.UInt32, width)
    # The lanes of one subtree side by side: part-major (their walks are alike).
    lane = dr.arange(mi.UInt32, width * parts)
    of, part = lane % across, lane // across
    first, end = (mi.UInt32([bounds[i] for bounds in cloud.subtrees]) for i in (0, 1))

    # The gathers' inputs, evaluated together (a gather from each would evaluate it alone).
    rotation = None if rotation is None else mi.Float(rotation)
    dr.eval(p, n, rotation, active)

    def per_lane(kind, values):
        return values if dr.width(values) == 1 else dr.gather(kind, values, of)

    p_s, n_s = per_lane(mi.Point3f, p), per_lane(mi.Vector3f, n)
    turn = None if rotation is None else per_lane(mi.Float, rotation)
    # A lane within the root box's bounding sphere, with some of the box above its
    # tangent plane, opens the root as one walk does (it neither accepts nor culls it
    # there): its subtrees split. Any other walks every node in its first part's lane.
    _, _, _, dist, radius, below = _node_reach(
        dr.gather(mi.Point3f, cloud.bbox_min, mi.UInt32(0)),
        dr.gather(mi.Point3f, cloud.bbox_max, mi.UInt32(0)), p_s, n_s)
    opens = ~below & (dist <= radius)
    depth, ids, rim, cost = walk(
        p_s, n_s, raster_frame(n_s, turn), raster_jitter(turn),
        per_lane(mi.Bool, active) & (opens | (part == 0)),
        dr.select(opens, dr.gather(mi.UInt32, first, part), 0),
        dr.select(opens, dr.gather(mi.UInt32, end, part),
                  opaque_constant(mi.UInt32, cloud.node_count)))
    # Each lane's raster out to device memory.
    spilled = tuple(dr.empty(kind, size * width * parts)
                    for kind in (mi.Float, mi.UInt32, mi.Float))

    def spill(q, *local):
        for target, values in zip(spilled, local):
            dr.scatter(target, values.read(q), q * lanes + lane)
        return (q + 1, *local)

    dr.while_loop(state=(dr.zeros(mi.UInt32, width * parts), depth, ids, rim),
                  cond=lambda q, *local: q < size, body=spill, label='mi_pcb.gather_spill')
    dr.eval(cost)        # in the walk's launch, with the scatters
    # Merged per gather lane, in subtree order (the costs too: no atomics, no memset).
    mine = dr.arange(mi.UInt32, width)
    total = mi.UInt32(0)
    for k in range(parts):
        total += dr.gather(mi.UInt32, cost, k * across + mine)
    merged = (dr.alloc_local(mi.Float, size, dr.full(mi.Float, dr.inf, width)),
              dr.alloc_local(mi.UInt32, size, dr.full(mi.UInt32, NO_ELEMENT, width)),
              dr.alloc_local(mi.Float, size, dr.full(mi.Float, dr.inf, width)))

    def merge(q, depth, ids, rim):
        near = dr.full(mi.Float, dr.inf, width)
        element = dr.full(mi.UInt32, NO_ELEMENT, width)
        near_rim = dr.full(mi.Float, dr.inf, width)
        for k in range(parts):
            slot = q * lanes + k * across + mine
            d = dr.gather(mi.Float, spilled[0], slot)
            nearer = d < near
            near = dr.select(nearer, d, near)
            element = dr.select(nearer, dr.gather(mi.UInt32, spilled[1], slot, nearer), element)
            near_rim = dr.minimum(near_rim, dr.gather(mi.Float, spilled[2], slot))
        depth.write(near, q)
        ids.write(element, q)
        rim.write(near_rim, q)
        return q + 1, depth, ids, rim

    _, depth, ids, rim = dr.while_loop(state=(dr.zeros(mi.UInt32, width), *merged),
                                       cond=lambda q, *local: q < size, body=merge,
                                       label='mi_pcb.gather_merge')
    return depth, ids, rim, total


def _pixel_light(cloud, radiance, sh_power, raster, frame, jitter, lobe_frame, q, element,
                 lobe, active, arrival=None, tint=1.0, sky=None):
    """Pixel q's lobe-weighted radiance from `element`, and its cosine weight (`frame`:
    the raster's, :func:`raster_frame`; `lobe_frame`: the lobe's, ``mi.Frame3f(n)``).
    `arrival`: the direction the light travels from the element (default: back along the
    pixel's), `tint` the mirrors' reflectance on the way; `sky`: the radiance of a pixel
    that sees no element (None: nothing)."""
    k = dr.gather(mi.UInt32, raster.pixels, q, active)
    local, w = pixel_sample(raster, k, jitter, active)
    d = frame.to_world(local)
    seen = active & (element != NO_ELEMENT)
    L = element_radiance(cloud, radiance, sh_power, element, -d if arrival is None else arrival,
                         seen)
    if sky is not None:
        L, seen = dr.select(seen, L, sky), active
    return dr.select(seen, lobe(lobe_frame.to_local(d), w) * tint * L, 0.0), w


def regather(cloud, n, settings, elements, radiance, sh_power, lobe=cosine_lobe,
             active=True, rotation=None, tints=None, arrivals=None):
    """Re-integrates a recorded gather (``gather(..., record=True)``'s elements, and its
    tints and arrivals where it followed mirrors; made with this `rotation`) for new
    surfel radiance and node power: the same pixels see the same elements."""
    raster = device_raster(settings.raster_res)
    frame, jitter = raster_frame(mi.Vector3f(n), rotation), raster_jitter(rotation)
    lobe_frame = mi.Frame3f(frame.n)
    width = dr.width(frame.n)
    lane = dr.arange(mi.UInt32, width)
    count = raster.count

    def body(q, total, weights):
        slot = lane * count + q
        element = dr.gather(mi.UInt32, elements, slot, active)
        tint = 1.0 if tints is None else dr.gather(mi.Color3f, tints, slot, active)
        arrival = None if arrivals is None else dr.gather(mi.Vector3f, arrivals, slot, active)
        light, w = _pixel_light(cloud, radiance, sh_power, raster, frame, jitter, lobe_frame,
                                q, element, lobe, active, arrival, tint)
        return q + 1, total + light, weights + w

    q, total, weights = dr.while_loop(
        state=(mi.UInt32(0), dr.zeros(mi.Color3f, width), dr.zeros(mi.Float, width)),
        cond=lambda q, total, weights: active & (q < count), body=body,
        labels=('q', 'total', 'weights'), label='mi_pcb.regather')
    return total if jitter is None else _normalised(weights, total)[0]


def _is_glass(glass_ior, element, active):
    """Whether the surfels `element` (where `active`) are glass (False without
    `glass_ior`)."""
    if glass_ior is None:
        return mi.Bool(False)
    return dr.gather(mi.Float, glass_ior, element, active) > 0


def _is_mirror(mirror_tint, element, active):
    """Whether the surfels `element` (where `active`) are mirrors (False without
    `mirror_tint`)."""
    if mirror_tint is None:
        return mi.Bool(False)
    return dr.max(dr.gather(mi.Color3f, mirror_tint, element, active)) > 0


def _is_delta_surfel(mirror_tint, glass_ior, element=None, active=True):
    """Whether surfels (all, or those of `element` where `active`) are mirrors or glass;
    either array may be None (none of that kind)."""
    if element is None:
        some = mirror_tint if mirror_tint is not None else glass_ior
        element = dr.arange(mi.UInt32, dr.width(some))
    surfel = active & (element < NODE_FLAG)
    return surfel & (_is_mirror(mirror_tint, element, surfel) |
                     _is_glass(glass_ior, element, surfel))


def follow_mirrors(cloud, mirror_tint, o, d, t, element, settings, tmin, active,
                   limit=MAX_MIRROR_BOUNCES, glass_ior=None):
    """Follows the pixels that see a mirror surfel (albedo 0: they sent nothing, so the
    light a mirror reflects onto a surface was missing): reflect about the surfel's
    normal at the hit o + t d and cast the reflected ray exactly through the octree
    (discs above the mirror's plane); and those that see a glass surfel (`glass_ior`
    > 0): refract through it (Snell's law about its normal, into or out of the glass by
    the side the ray meets; unbent where it has no exit), the light passing in full
    (Fresnel's reflected part stands for itself, as the surfels' gathers see the same
    surroundings). Inside the glass, a glass disc met from the front is a neighbour of
    the face the ray came in by (the discs of a convex surface lie just inside each
    other's planes): the ray passes it unbent. Up to `limit` reflections and
    refractions (and MAX_GLASS_PASSES such passes); a pixel still on a mirror or glass
    surfel after that sees nothing. `mirror_tint` or `glass_ior` may be None (no surfel
    of that kind). Returns (element, direction of the last ray, product of the mirrors'
    tints, visits, whether the last ray left the cloud: it sees the environment)."""
    width = dr.width(t)

    def body(bounce, passes, o, d, t, element, tint, visits, escaped, inside):
        n_m = dr.gather(mi.Vector3f, cloud.normals, element)
        ior = 0.0 if glass_ior is None else dr.gather(mi.Float, glass_ior, element)
        glass = ior > 0
        front = dr.dot(d, n_m) < 0
        passed = glass & inside & front
        bends = ~passed
        if mirror_tint is not None:
            tint *= dr.select(glass, 1.0, dr.gather(mi.Color3f, mirror_tint, element))
        o = mi.Point3f(o + t * d)
        # Snell's law with the normal facing the ray: eta = n_from / n_to.
        facing_n = dr.select(front, n_m, -n_m)
        eta = dr.select(front, dr.rcp(dr.maximum(ior, 1e-6)), ior)
        cos_i = -dr.dot(d, facing_n)
        k = 1.0 - dr.square(eta) * (1.0 - dr.square(cos_i))
        refracted = eta * d + (eta * cos_i - dr.safe_sqrt(k)) * facing_n
        reflected = d - 2.0 * dr.dot(d, n_m) * n_m
        # Where Snell's law has no exit (the discs' normals tilt a grazing path past the
        # critical angle; a true sphere has none), the ray leaves unbent: reflected, it
        # circled inside the glass until it was given up.
        turned = dr.select(glass, dr.select(k > 0, refracted, d), reflected)
        d = dr.normalize(mi.Vector3f(dr.select(bends, turned, d)))
        inside = dr.select(glass & bends, front, inside)
        # The next cast sees the discs on the side the ray goes to.
        plane = dr.select(dr.dot(d, n_m) > 0, n_m, -n_m)
        key, hit, v = raycast_octree(cloud, o, d, tmin, dr.inf, settings.disc_scale, True,
                                     plane=plane)
        some = hit != NO_HIT
        # A disc crossed from behind sends nothing this way, but glass passes either way.
        facing = (dr.dot(dr.gather(mi.Vector3f, cloud.normals, hit, some), d) < 0) | \
            _is_glass(glass_ior, hit, some)
        element = dr.select(some & facing, hit, NO_ELEMENT)
        return (bounce + dr.select(bends, 1, 0), passes + dr.select(passed, 1, 0), o, d, key,
                element, tint, visits + v, ~some, inside)

    zero = dr.zeros(mi.UInt32, width)
    state = (zero, mi.UInt32(zero), mi.Point3f(o), mi.Vector3f(d), mi.Float(t),
             mi.UInt32(element), dr.full(mi.Color3f, 1.0, width), mi.UInt32(zero),
             dr.zeros(mi.Bool, width), dr.zeros(mi.Bool, width))
    bounce, passes, o, d, t, element, tint, visits, escaped, inside = dr.while_loop(
        state=state,
        cond=lambda bounce, passes, o, d, t, element, tint, visits, escaped, inside:
            _is_delta_surfel(mirror_tint, glass_ior, element,
                             active & (bounce < limit) & (passes < MAX_GLASS_PASSES)),
        body=body, labels=('bounce', 'passes', 'o', 'd', 't', 'element', 'tint', 'visits',
                           'escaped', 'inside'),
        label='mi_pcb.gather_mirrors')
    # A mirror or glass surfel seen after the last bounce allowed sends nothing (its
    # albedo is 0).
    return element, d, tint, visits, escaped


def _box_entry(cloud, node, p, d, active):
    """Where the ray p + t d enters `node`'s box (t >= 0; inf where it misses it)."""
    near, far = box_span(dr.gather(mi.Point3f, cloud.bbox_min, node, active),
                         dr.gather(mi.Point3f, cloud.bbox_max, node, active), p, dr.rcp(d))
    near = dr.maximum(near, 0.0)
    return dr.select(far >= near, near, dr.inf)


def _resolve(cloud, radiance, sh_power, raster, settings, p, frame, jitter, depth, ids, rim,
             lobe, cost, active, record, mirror_tint=None, environment=None,
             mirror_bounces=MAX_MIRROR_BOUNCES, glass_ior=None):
    """Sums lobe x radiance over the raster's pixels. A pixel is disputed when no core
    covers it, or when a rim lies clearly in front of its core (a gap between discs, or a
    silhouette; any rim in front of a core seen from behind): its ray is then cast
    exactly through the octree; one the cast finds open takes the `environment`'s
    radiance."""
    width = dr.width(cost)
    count = raster.count
    # Cores on one surface overlap each other's rims at similar depths; only a rim this
    # much nearer than the core disputes it.
    margin = 1.0 - min(0.5, settings.max_solid_angle ** 0.5)
    tmin = cloud.ray_tmin

    lane = dr.arange(mi.UInt32, width)
    elements = dr.full(mi.UInt32, NO_ELEMENT, width * count) if record else None
    follows = mirror_tint is not None or glass_ior is not None
    tints = dr.full(mi.Color3f, 1.0, width * count) if record and follows else None
    arrivals = dr.zeros(mi.Vector3f, width * count) if record and follows else None
    lobe_frame = mi.Frame3f(frame.n)

    def body(q, total, covered, nearness, weights, cost, depth, ids, rim):
        k = dr.gather(mi.UInt32, raster.pixels, q, active)
        element = ids.read(k, active)
        local, w = pixel_sample(raster, k, jitter, active)
        d = frame.to_world(local)
        rim_k, depth_k = rim.read(k, active), depth.read(k, active)
        # (A jittered rim pixel whose sample lies outside the unit disc has no weight.)
        # A core seen from behind is disputed by any rim in front of it, margin or not:
        # it sends nothing, so the margin's premise (a rim and a core of one surface at
        # similar depths show the same light) does not hold, and the exact cast finds
        # the rim's disc, in front. Behind the gaps between a thin wall's true-size
        # front cores its back face's cores took the pixels, black, where the front's
        # rims lay less than the margin nearer (a 2 cm wall seen from 0.6 m: depth ratio
        # 0.97): thin_blind's room and slats gathered 0.6-0.8 % and 2.8 % too little
        # against reference_gather, which the caps' own excess hid until the box rule
        # below took it away (docs/RESULTS.md, "thin_blind's back faces").
        disputed = active & (w > 0) & ((element == NO_ELEMENT)
                                       | (rim_k < margin * depth_k)
                                       | ((element == BACK_FACE) & (rim_k < depth_k)))
        # A cap's core is disputed too where a rim lies in front of its node's whole box:
        # what the rim stands for is nearer than anything the cap stands for. The margin
        # alone let a cap 12 % behind a partition's discs take the pixels between their
        # true-size cores (a lit wall's leaf seen through the partition, 35 times the
        # light of the partition's surfel there; the hidden-light room's gathers against
        # reference_gather went from up to +33 % to up to +13 %; docs/RESULTS.md, "A light
        # behind a partition, fixed").
        cap = active & (w > 0) & is_cap(element)
        disputed |= cap & (rim_k < _box_entry(cloud, element & (NODE_FLAG - 1), p, d, cap))
        t_cast, hit, visits = raycast_octree(cloud, p, d, tmin, dr.inf, settings.disc_scale,
                                             disputed, plane=frame.n)
        # A disc crossed from behind occludes but sends nothing this way (glass is
        # refracted through from either side).
        cast_hit = disputed & (hit != NO_HIT)
        facing = (dr.dot(dr.gather(mi.Vector3f, cloud.normals, hit, cast_hit), d) < 0) | \
            _is_glass(glass_ior, hit, cast_hit)
        occluded = dr.select(disputed, hit != NO_HIT, element != NO_ELEMENT)
        element = dr.select(disputed, dr.select((hit != NO_HIT) & facing, hit, NO_ELEMENT),
                            dr.select(element == BACK_FACE, NO_ELEMENT, element))
        distance = dr.select(disputed, t_cast, depth_k)
        arrival, tint, escaped = None, 1.0, None
        if follows:
            element, last, tint, mirror_visits, escaped = follow_mirrors(
                cloud, mirror_tint, p, d, distance, element, settings, tmin, active,
                mirror_bounces, glass_ior)
            arrival = -last
            cost += mirror_visits
        if record:
            slot = lane * count + q
            dr.scatter(elements, element, slot, active)
            if follows:
                dr.scatter(tints, tint, slot, active)
                dr.scatter(arrivals, arrival, slot, active)
        sky = None
        if environment is not None:
            # Open pixels see the environment (where a cast with larger discs finds them
            # open too, if asked for).
            lanes, sky_radiance, cover_scale = environment
            open_sky = active & lanes & ~occluded
            if cover_scale is not None and cover_scale > settings.disc_scale:
                _, hit_sky, sky_visits = raycast_octree(cloud, p, d, tmin, dr.inf,
                                                        cover_scale, open_sky, plane=frame.n)
                cost += dr.select(open_sky, sky_visits, 0)
                open_sky &= hit_sky == NO_HIT
            sky = sky_radiance(d, open_sky)
            if escaped is not None:
                # A pixel whose mirror or glass path leaves the cloud sees the environment
                # along its last ray (the tint applies; the larger discs' second cast is
                # not repeated there).
                through = active & lanes & escaped
                sky = dr.select(through, sky_radiance(last, through), sky)
        light, w = _pixel_light(cloud, radiance, sh_power, raster, frame, jitter, lobe_frame,
                                q, element, lobe, active, arrival, tint, sky)
        total += light
        covered += dr.select(active & occluded, w, 0.0)
        nearness += dr.select(active & occluded, w / dr.maximum(distance, tmin), 0.0)
        weights += dr.select(active, w, 0.0)
        cost += dr.select(disputed, visits, 0)
        return q + 1, total, covered, nearness, weights, cost + 1, depth, ids, rim

    q, total, covered, nearness, weights, cost, depth, ids, rim = dr.while_loop(
        state=(mi.UInt32(0), dr.zeros(mi.Color3f, width), *(dr.zeros(mi.Float, width)
                                                            for _ in range(3)),
               cost, depth, ids, rim),
        cond=lambda q, *rest: active & (q < count), body=body,
        labels=('q', 'total', 'covered', 'nearness', 'weights', 'cost', 'depth', 'ids', 'rim'),
        label='mi_pcb.gather_resolve')
    if jitter is not None:
        total, covered, nearness = _normalised(weights, total, covered, nearness)
    return GatherResult(radiance=total, occlusion=covered / dr.pi, cost=cost,
                        nearness=nearness / dr.pi, elements=elements, tints=tints,
                        arrivals=arrivals)


def reference_gather(cloud, p, n, settings, radiance=None, lobe=cosine_lobe, active=True,
                     rotation=None):
    """Slow reference for :func:`gather`: every pixel's ray cast against every surfel disc
    (``disc_scale`` times its radius; a disc crossed from behind occludes and sends
    nothing), no octree, no clusters; the raster turned by `rotation` as in the gather."""
    radiance = cloud.radiance if radiance is None else radiance
    raster = device_raster(settings.raster_res)
    p, n = mi.Point3f(p), mi.Vector3f(n)
    frame, lobe_frame = raster_frame(n, rotation), mi.Frame3f(n)
    jitter = raster_jitter(rotation)
    width = dr.width(p)
    tmin = cloud.ray_tmin

    def body(q, total, covered, weights):
        k = dr.gather(mi.UInt32, raster.pixels, q)
        local, w = pixel_sample(raster, k, jitter)
        d = frame.to_world(local)
        _, hit = raycast_brute_force(cloud, p, d, tmin, dr.inf, settings.disc_scale, active,
                                     plane=n)
        some = active & (hit != NO_HIT)
        seen = some & (dr.dot(dr.gather(mi.Vector3f, cloud.normals, hit, some), d) < 0)
        L = dr.gather(mi.Color3f, radiance, hit, seen)
        total += dr.select(seen, lobe(lobe_frame.to_local(d), w) * L, 0.0)
        some &= w > 0
        covered += dr.select(some, w, 0.0)
        return q + 1, total, covered, weights + w

    q, total, covered, weights = dr.while_loop(
        state=(mi.UInt32(0), dr.zeros(mi.Color3f, width), dr.zeros(mi.Float, width),
               dr.zeros(mi.Float, width)),
        cond=lambda q, *rest: active & (q < raster.count), body=body,
        labels=('q', 'total', 'covered', 'weights'), label='mi_pcb.reference_gather')
    if jitter is not None:
        total, covered = _normalised(weights, total, covered)
    return GatherResult(radiance=total, occlusion=covered / dr.pi,
                        cost=dr.zeros(mi.UInt32, width))
