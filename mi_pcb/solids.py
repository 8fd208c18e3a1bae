"""Surfels inside closed solids or under a near cover, which the bake leaves out, and the
layers of the others (the covers of their own facing over them), which the octree keeps
apart.

Where solids overlap (walls modelled as boxes that run into each other at a room's
edges), part of one's surface lies inside the other. Surfels there cannot be seen and
get no light (their shadow rays start inside a solid), yet their discs reach out of the
crease: thin_blind's creases and the rim of its back wall were 5-9 % dark with them.

A surfel is inside when at least INSIDE_VOTES of six rays from it (along its normal,
against it and along both tangents, from just off its surface) first meet a one-sided
surface from behind, or when all six meet an opaque surface (one- or two-sided) from
behind and no sensor is so enclosed. The second case is the inside of a closed
two-sided solid, where a two-sided material's back twins face (:mod:`mi_pcb.surfels`):
unlit, never seen from outside, yet in the octree's nodes beside the lit face 8 mm away
on thin_blind's slats (the same normal class), so that each cluster of a slat sent half
its light (thin_blind, 100 000 surfels: the indirect light -7.8 % against path; with the
slats one-sided, which path renders alike, +0.7 %). Where a sensor is enclosed (a room
of two-sided walls whose normals point out, seen from inside), such insides stay.
See-through and glass surfaces have no inside (what they hold is seen), so hits on
them never count; nor do hits on two-sided surfaces for the first case (an open
two-sided tube keeps its inner face: its rays along the axis leave it).

A surfel is covered when an opaque surface lies over it nearer than its disc's radius:
COVER_RAYS rays, along its normal and tilted 45 degrees from it four ways, all meet one
within that radius. It lies in a slit thinner than its own disc (the floor under a
panel 1 mm above it, the floor under an object standing on it, the ceiling above a
light hung 1 cm below): what it receives and sends passes through that slit, which a
disc cannot resolve, and path sees it dark. Its disc is seen by almost nothing, but it
shares the octree's nodes with the lit cover (one normal class): glossy's floor panel
1 mm above the floor made the panel's clusters dark (test07's panel sent 0.66 of its
light), and the gold sphere standing on it reflected them 16 % dark (24 % with four
times the surfels: more of the nodes' light then came from clusters); without clusters
-0.7 %, with the covered surfels left out +2.1 % (tests/test_leaks.py test06, test07).

A surfel whose cover lies farther than its disc's radius stays: the disc resolves the
slit. Its layer counts the covers of its own facing over it: the opaque surfaces with a
face turned as its own (one-sided ones met from behind, two-sided ones) that the ray
along its normal crosses, continued past every surface it meets. The floor under a panel
10 cm up is in layer 1, as is the floor under a box (whose top the ray crosses after its
bottom) and the ceiling above a light hung 1 cm below it once the discs are smaller than
that (bleeding_room at 120 000 surfels). The octree keeps layers apart
(:mod:`mi_pcb.octree`): in the cover's nodes such surfels made its clusters send the
mean of its lit face and their dark one (the panel seen from 2.5 m: -35 % against the
exact cast, the box -34 %, test_leaks test08; bleeding_room's floor -1.4 % in red
against path). A layer where the cover does not darken the surfel costs light: its
island leaves a hole in its surface's other nodes, which their caps do not keep. Hence
the votes (LAYER_VOTES). Covers that are instances' shapes count as see-through (the
side tables do not list them) and give no layer.
"""

import drjit as dr
import mitsuba as mi
import numpy as np

from .direct_light import surfel_offset
from .octree import MAX_LAYER
from .surfels import registry_ids
from .transfers import to_device

#: Rays (of six) that must meet a one-sided surface from behind for a surfel to be inside.
INSIDE_VOTES = 4

#: Rays that must meet a surface within a surfel's radius for it to be covered.
COVER_RAYS = 5


#: Surfaces a ray is continued past while a surfel's layer is counted.
LAYER_HITS = 16

#: Rays cast for a surfel's layer: along its normal, then four tilted from it.
LAYER_RAYS = 5

#: A surfel has a layer only where its first cover of its facing reaches past it, two
#: ways at least, as far as it lies above it (the tilted rays at 45 degrees meet it):
#: where the cover hides at least half of its cosine-weighted hemisphere if it reaches so
#: far all around, and so darkens it. A light or an object narrower than its height over
#: a surface does not, nor a row of them as separate shapes: in layers of their own,
#: many_lights' ceiling above each small sphere light (votes from its neighbours) left
#: holes that the ceiling's caps around them did not keep (relMSE +9 %). A steeper tilt
#: (cos 0.25) left the darkest middle of a panel six times as wide as its height in
#: layer 0 and only a ring about it in layer 1.
LAYER_VOTES = 2

#: Cosine of the tilt from the normal of the four rays that vote on a surfel's layer.
LAYER_TILT_COS = 0.5 ** 0.5

#: How far off the first cover's tangent plane (over the distance to it) a tilted ray's
#: crossing may lie and still vote: the same cover, flat or gently curved. Shapes that
#: share a BSDF are one mesh to Mitsuba (its default optimize=True merges them): thin_blind's
#: wall boxes are one, and rays from the room's floor leaving the ceiling's box through its
#: top and the walls' boxes through their outsides voted on the "same shape" (99.6 % of
#: the floor in layer 1).
COVER_PLANE = 0.25


def _side_tables(scene):
    """Per shape registry id (mi.Bool each, uploaded): whether the shape's BSDF is
    one-sided (opaque, no back side), and whether it is opaque at all (no transmission,
    no null lobe). Tables, not a BSDF call per hit: the call traced every BSDF of the
    scene into the kernel (5 s to compile for large_scene on the CPU). Shapes not listed
    (an instance's own shapes) count as see-through."""
    shapes = scene.shapes()
    ids = registry_ids(shapes)
    one_sided = np.zeros(int(ids.max(initial=0)) + 1, bool)
    opaque = np.zeros_like(one_sided)
    for i, shape in zip(ids, shapes):
        flags = shape.bsdf().flags()
        opaque[i] = not (mi.has_flag(flags, mi.BSDFFlags.Transmission)
                         or mi.has_flag(flags, mi.BSDFFlags.Null))
        one_sided[i] = opaque[i] and not mi.has_flag(flags, mi.BSDFFlags.BackSide)
    return to_device(mi.Bool, one_sided, 'one_sided'), to_device(mi.Bool, opaque, 'opaque')


def _votes(scene, tables, origin, frame):
    """Of six rays from `origin` (along frame.n, against it, along both tangents): how
    many first meet a one-sided surface from behind, and how many an opaque one."""
    one_sided, opaque = tables

    # One ray per loop step (one ray cast in the kernel, not six to compile).
    def body(k, one, any_opaque):
        axis = dr.select(k < 2, frame.n, dr.select(k < 4, frame.s, frame.t))
        direction = dr.select((k & 1) == 0, axis, -axis)
        si = scene.ray_intersect(mi.Ray3f(origin, direction), mi.RayFlags.Minimal, False)
        shape = dr.reinterpret_array(mi.UInt32, si.shape)
        behind = si.is_valid() & (shape < dr.width(opaque)) & (dr.dot(si.n, direction) > 0)
        behind_opaque = behind & dr.gather(mi.Bool, opaque, shape, behind)
        behind_one = behind_opaque & dr.gather(mi.Bool, one_sided, shape, behind_opaque)
        return k + 1, one + mi.UInt32(behind_one), any_opaque + mi.UInt32(behind_opaque)

    zero = dr.zeros(mi.UInt32, dr.width(origin))
    _, one, any_opaque = dr.while_loop(
        state=(mi.UInt32(0), zero, mi.UInt32(zero)), cond=lambda k, one, any_opaque: k < 6,
        body=body, labels=('k', 'one', 'any_opaque'), label='mi_pcb.inside_solids')
    return one, any_opaque


def _sensor_enclosed(scene, tables):
    """Whether any sensor of the scene sits inside a closed opaque solid (all six axis
    rays from its origin meet a surface from behind)."""
    origins = [sensor.world_transform() @ mi.ScalarPoint3f(0.0) for sensor in scene.sensors()]
    if not origins:
        return False
    origin = mi.Point3f(*np.array(origins, np.float32).reshape(-1, 3).T)
    _, any_opaque = _votes(scene, tables, origin, mi.Frame3f(mi.Vector3f(0, 0, 1)))
    return bool(dr.any(any_opaque == 6))


def _cover_ray(frame, k, cos_t):
    """Direction of cover ray k: 0 along frame.n, 1-4 tilted from it to cosine `cos_t`
    towards +s, -s, +t, -t."""
    sin_t = (1.0 - cos_t * cos_t) ** 0.5
    side = dr.select(k < 3, frame.s, frame.t) * dr.select((k & 1) == 0, sin_t, -sin_t)
    return dr.select(k == 0, frame.n, frame.n * cos_t + side)


def _opaque_hit(si, opaque):
    """The registry id of the shape `si` met (mi.UInt32), and whether it met one that
    the side table `opaque` lists as opaque."""
    shape = dr.reinterpret_array(mi.UInt32, si.shape)
    listed = si.is_valid() & (shape < dr.width(opaque))
    return shape, listed & dr.gather(mi.Bool, opaque, shape, listed)


def _covered(scene, tables, origin, frame, reach):
    """Whether all COVER_RAYS rays from `origin` (along frame.n, and tilted from it by
    45 degrees towards +-s and +-t) meet an opaque surface, from either side, within
    `reach` (mi.Float per lane)."""
    _, opaque = tables

    def body(k, covered):
        ray = mi.Ray3f(origin, _cover_ray(frame, k, dr.sqrt(0.5)))
        ray.maxt = reach
        _, hit = _opaque_hit(scene.ray_intersect(ray, mi.RayFlags.Minimal, False), opaque)
        return k + 1, covered & hit

    _, covered = dr.while_loop(
        state=(mi.UInt32(0), dr.full(mi.Bool, True, dr.width(origin))),
        cond=lambda k, covered: k < COVER_RAYS, body=body, labels=('k', 'covered'),
        label='mi_pcb.covered_surfels')
    return covered


def _layers(scene, tables, origin, frame):
    """Per lane (mi.UInt32, at most MAX_LAYER): how many opaque surfaces with a face
    turned as frame.n is (one-sided ones met from behind, two-sided ones) the ray from
    `origin` along frame.n crosses, of the first LAYER_HITS surfaces it meets; 0 unless
    at least LAYER_VOTES of the four rays tilted from it to LAYER_TILT_COS (towards +-s,
    +-t) cross the same cover: the same shape, with the same turn, within sqrt(2) times
    the distance at which they would meet it if it were flat and parallel to the surfel,
    and within COVER_PLANE times the first crossing's distance of that crossing's
    tangent plane."""
    one_sided, opaque = tables
    cos_t = LAYER_TILT_COS
    width = dr.width(origin)

    # One ray cast per loop step: ray k (0 along frame.n, 1-4 tilted) is continued past
    # each surface it meets until it is done, then the next one starts from `origin`.
    def body(k, o, travelled, hits, layer, first, cover, plane, votes):
        d = _cover_ray(frame, k, cos_t)
        si = scene.ray_intersect(mi.Ray3f(o, d), mi.RayFlags.Minimal, False)
        hit = si.is_valid()
        shape, solid = _opaque_hit(si, opaque)
        turned = solid & (~dr.gather(mi.Bool, one_sided, shape, solid) | (dr.dot(si.n, d) > 0))
        travelled = travelled + dr.select(hit, si.t, 0.0)
        hits += 1
        normal_ray = k == 0
        opens = normal_ray & turned & (layer == 0)
        first = dr.select(opens, travelled, first)
        cover = dr.select(opens, shape, cover)
        plane = dr.select(opens, si.n, plane)
        layer = dr.select(normal_ray & turned, layer + 1, layer)
        reach = (2.0 ** 0.5 / cos_t) * first
        off_plane = dr.abs(dr.dot(d * travelled - frame.n * first, plane))
        vote = ~normal_ray & turned & (shape == cover) & (travelled <= reach) \
            & (off_plane <= COVER_PLANE * first)
        votes = dr.select(vote, votes + 1, votes)
        done = ~hit | (hits >= LAYER_HITS) | dr.select(normal_ray, layer >= MAX_LAYER,
                                                       vote | (travelled > reach))
        # The tilted rays only matter where the normal's crosses a cover.
        k = dr.select(done, dr.select(normal_ray & (layer == 0), LAYER_RAYS, k + 1), k)
        o = dr.select(done, origin, si.spawn_ray(d).o)
        travelled = dr.select(done, 0.0, travelled)
        hits = dr.select(done, 0, hits)
        return k, o, travelled, hits, layer, first, cover, plane, votes

    zero = dr.zeros(mi.UInt32, width)
    state = (mi.UInt32(zero), mi.Point3f(origin), dr.zeros(mi.Float, width), mi.UInt32(zero),
             mi.UInt32(zero), dr.full(mi.Float, dr.inf, width), mi.UInt32(zero),
             mi.Vector3f(frame.n), mi.UInt32(zero))
    _, _, _, _, layer, _, _, _, votes = dr.while_loop(
        state=state, cond=lambda k, *rest: k < LAYER_RAYS, body=body,
        labels=('k', 'o', 'travelled', 'hits', 'layer', 'first', 'cover', 'plane', 'votes'),
        label='mi_pcb.surfel_layers')
    return dr.select(votes >= LAYER_VOTES, layer, 0)


def hidden_surfels(scene, samples):
    """Per surfel of `samples` (:class:`~mi_pcb.surfels.SurfelSamples`): whether it lies
    inside a closed solid or is covered (mi.Bool), and its layer (mi.UInt32), the
    covers of its own facing over it (the octree keeps layers apart)."""
    tables = _side_tables(scene)
    origin = samples.p + samples.n * surfel_offset(samples)
    frame = mi.Frame3f(samples.n)
    one, any_opaque = _votes(scene, tables, origin, frame)
    inside = one >= INSIDE_VOTES
    if not _sensor_enclosed(scene, tables):
        inside |= any_opaque == 6
    hidden = inside | _covered(scene, tables, origin, frame, dr.sqrt(samples.area / dr.pi))
    return hidden, _layers(scene, tables, origin, frame)
