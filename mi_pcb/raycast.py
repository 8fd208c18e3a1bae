"""Ray casts against the surfel discs: through the flat octree, and by brute force.

Both find, per lane, the nearest disc a ray crosses (discs are two-sided for
occlusion). A disc crossed from its back gets its distance inflated by a small
fraction of its radius, so that of two coincident discs (the two sides of a two-sided
material) the one facing the ray wins. The octree walk is one ``dr.while_loop`` per
lane over the depth-first node array: a node whose bounds the ray misses, or reaches
only beyond the best hit so far, is skipped (jump to ``skip``); an inner node is
opened (step to the next index); a leaf queues its surfels, tested one per iteration.
"""

import drjit as dr
import mitsuba as mi

from .edge_clips import CLIP_ARRAYS
from .point_cloud import DISC_RECORD, NODE_RECORD

#: Marks "no surfel" in hit indices.
NO_HIT = 0xFFFFFFFF

#: Back-facing hits are pushed back by this fraction of the disc radius.
BACKFACE_BIAS = 1e-3

#: Every disc hit is pushed back by this fraction of the radius times its squared distance
#: from the disc's centre over the radius squared: of overlapping discs of one plane,
#: the one whose centre lies nearest takes the point (each disc then stands for about its
#: own cell of the surface), not the one met first. The first one met took the overlaps in
#: octree order, so a sharp shadow line kept the light of one side of it: the canyon's
#: sunlit strip, 0.8 m tall at the top of a wall, lost 9-14 % of its light in the gathers
#: of the wall across the street (docs/compare_cpu/session19/red_wall_gather.py).
#: Below BACKFACE_BIAS, so that a back face never wins over the front face it lies on.
#: Of discs of unequal radii (camera mode), the boundary lies where q^2 / r are equal:
#: a disc's share grows with its radius, not with its area. The key is also the distance
#: the gathers take for nearness and for following a mirror: at most 5e-4 of a radius
#: beyond the disc's plane, within PLANE_TOLERANCE.
CENTRE_BIAS = 0.5 * BACKFACE_BIAS

#: A disc counts as above a gather's tangent plane when its centre rises more than this
#: fraction of its (scaled) radius over it.
PLANE_TOLERANCE = 1e-3

#: Most opaque constants kept (see opaque_constant): each new cloud's node count adds
#: one, so a long run of re-bakes (an animation) would otherwise keep them all.
MAX_OPAQUE_CONSTANTS = 64

_OPAQUE = {}


def opaque_constant(dtype, value):
    """`value` as an opaque width-1 array of `dtype`: a kernel input rather than a
    literal compiled in, so that one kernel serves every cloud and setting. Made once per
    variant and value (each ``dr.opaque`` launches a memset), the MAX_OPAQUE_CONSTANTS
    used last kept."""
    key = (mi.variant(), dtype, value)
    constant = _OPAQUE.pop(key, None)
    if constant is None:
        constant = dr.opaque(dtype, value)
        if len(_OPAQUE) >= MAX_OPAQUE_CONSTANTS:
            _OPAQUE.pop(next(iter(_OPAQUE)))   # the least recently used
    _OPAQUE[key] = constant
    return constant


def edge_reach(q, clips):
    """How far points q of discs (from their centres) reach past the edges their discs
    stop at, `clips` (as within_edges): at least 1, and q / edge_reach(q, clips) is the
    point pulled in along its radius onto the nearest edge it crosses."""
    reach = mi.Float(1.0)
    for clip in clips:
        reach = dr.maximum(reach, dr.dot(q, clip))
    return reach


def within_edges(q, clips):
    """Whether points q of discs (from their centres) lie on the near side of the edges
    their discs stop at, `clips` (one mi.Vector3f per edge: see :mod:`mi_pcb.edge_clips`)."""
    inside = mi.Bool(True)
    for clip in clips:
        inside &= dr.dot(q, clip) <= 1.0
    return inside


def disc_at(cloud, j, active):
    """Position (mi.Point3f), radius and normal of surfels j: one packet load of their
    records (point_cloud.DISC_RECORD)."""
    disc = dr.gather(mi.ArrayXf, cloud.discs, j, active, shape=(DISC_RECORD, dr.width(j)))
    return (mi.Point3f(disc[0], disc[1], disc[2]), disc[3],
            mi.Vector3f(disc[4], disc[5], disc[6]))


def disc_hit(cloud, j, o, d, tmin, best_t, radius_scale, active, plane=None):
    """Distance key of surfel j's disc along the ray, and whether it beats best_t.
    With `plane` (the normal of a tangent plane through o), only discs whose centre lies
    above that plane count. A disc stops at the edges of its mesh (see within_edges)."""
    p, r, n = disc_at(cloud, j, active)
    r = r * radius_scale
    cos = dr.dot(d, n)
    t = dr.dot(p - o, n) / cos
    q = o + t * d - p
    key = t + dr.select(cos > 0, BACKFACE_BIAS * r, 0.0) + CENTRE_BIAS * dr.squared_norm(q) / r
    hit = active & (dr.abs(cos) > 1e-12) & (t > tmin) & (dr.squared_norm(q) <= r * r) \
        & (key < best_t)
    hit &= within_edges(q, [dr.gather(mi.Vector3f, getattr(cloud, name), j, hit)
                            for name in CLIP_ARRAYS])
    if plane is not None:
        # A gather ignores discs centred on or below its tangent plane: the neighbours on
        # its own surface, and the enlarged discs of a convex edge's other face, which
        # overhang the edge and would shadow the directions that graze past it.
        hit &= dr.dot(p - o, plane) > PLANE_TOLERANCE * r
    return key, hit


def box_span(bmin, bmax, o, inv_d):
    """Entry and exit distances of a ray (origin o, inverse direction inv_d) through an
    axis-aligned box; it meets the box where exit >= max(entry, 0)."""
    t0 = (bmin - o) * inv_d
    t1 = (bmax - o) * inv_d
    t_near = dr.max(dr.minimum(t0, t1))
    t_far = dr.min(dr.maximum(t0, t1))
    return t_near, t_far


def _safe_inverse(d):
    tiny = 1e-30
    return dr.rcp(dr.select(dr.abs(d) < tiny, dr.copysign(tiny, d), d))


def raycast_octree(cloud, o, d, tmin, tmax, radius_scale=1.0, active=True, plane=None):
    """Nearest disc along each ray through the octree: (distance key, surfel index).

    The index is NO_HIT where no disc lies in (tmin, tmax). `cloud` is a
    :class:`~mi_pcb.point_cloud.DeviceCloud`; `plane` as for :func:`disc_hit`.
    """
    o, d = mi.Point3f(o), mi.Vector3f(d)
    inv_d = _safe_inverse(d)
    node_count = opaque_constant(mi.UInt32, cloud.node_count)
    width = dr.width(o)
    state = (mi.UInt32(0), dr.zeros(mi.UInt32, width), dr.zeros(mi.UInt32, width),
             dr.zeros(mi.Float, width) + tmax, dr.full(mi.UInt32, NO_HIT, width), mi.UInt32(0))

    def cond(node, j, j_end, best_t, best, visits):
        return active & ((node < node_count) | (j < j_end))

    def body(node, j, j_end, best_t, best, visits):
        # Lanes with queued leaf surfels test one disc.
        in_leaf = j < j_end
        key, hit = disc_hit(cloud, j, o, d, tmin, best_t, radius_scale, in_leaf, plane)
        best_t = dr.select(hit, key, best_t)
        best = dr.select(hit, j, best)
        j = dr.select(in_leaf, j + 1, j)

        # The other lanes test a node's bounds: skip it, open it, or queue its surfels.
        at_node = ~in_leaf
        # Bounds hold the baked discs; enlarged discs need them grown by the excess.
        # (The first half of the node's record in one packet load, its surfel range in
        # another: point_cloud.NODE_RECORD.)
        box = dr.gather(mi.ArrayXf, cloud.nodes, 2 * node, at_node,
                        shape=(NODE_RECORD // 2, width))
        grow = box[6] * (radius_scale - 1.0)
        bmin = mi.Point3f(box[0], box[1], box[2]) - grow
        bmax = mi.Point3f(box[3], box[4], box[5]) + grow
        t_near, t_far = box_span(bmin, bmax, o, inv_d)
        enter = at_node & (t_far >= dr.maximum(t_near, tmin)) & (t_near < best_t)
        skip = dr.reinterpret_array(mi.UInt32, box[7])
        leaf = skip == node + 1
        first, count = (dr.reinterpret_array(mi.UInt32, value) for value in dr.gather(
            mi.ArrayXf, cloud.nodes, NODE_RECORD // 2 * node + 7, enter & leaf,
            shape=(2, width)))
        j = dr.select(enter & leaf, first, j)
        j_end = dr.select(enter & leaf, first + count, j_end)
        node = dr.select(at_node, dr.select(enter & ~leaf, node + 1, skip), node)
        return node, j, j_end, best_t, best, visits + 1

    node, j, j_end, best_t, best, visits = dr.while_loop(
        state=state, cond=cond, body=body,
        labels=('node', 'j', 'j_end', 'best_t', 'best', 'visits'),
        label='mi_pcb.raycast_octree')
    return best_t, best, visits


def raycast_brute_force(cloud, o, d, tmin, tmax, radius_scale=1.0, active=True, plane=None):
    """Reference for :func:`raycast_octree`: tests every disc, in surfel order."""
    o, d = mi.Point3f(o), mi.Vector3f(d)
    plane = None if plane is None else mi.Vector3f(plane)
    width = dr.width(o)
    surfel_count = dr.opaque(mi.UInt32, cloud.surfel_count)
    state = (mi.UInt32(0), dr.zeros(mi.Float, width) + tmax, dr.full(mi.UInt32, NO_HIT, width))

    def body(j, best_t, best):
        key, hit = disc_hit(cloud, j, o, d, tmin, best_t, radius_scale, True, plane)
        return j + 1, dr.select(hit, key, best_t), dr.select(hit, j, best)

    j, best_t, best = dr.while_loop(
        state=state, cond=lambda j, best_t, best: active & (j < surfel_count), body=body,
        labels=('j', 'best_t', 'best'), label='mi_pcb.raycast_brute_force')
    return best_t, best
