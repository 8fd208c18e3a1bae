"""Surfels inside closed solids or under a near cover, which the bake leaves out, and
surfels under a farther cover of their own facing, which the octree keeps apart.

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
slit. It is under a cover of its own facing when the ray along its normal first meets a
one-sided opaque surface from behind, or a two-sided one (whose surfels include a face
turned as its own): the floor under a panel 10 cm up, the ceiling above a light hung
1 cm below once the discs are smaller than that (bleeding_room at 120 000 surfels). The
octree keeps such surfels in nodes of their own (:mod:`mi_pcb.octree`): in the cover's
nodes they made its clusters send the mean of its lit face and their dark one (the
panel seen from 2.5 m: -35 % against the exact cast, test_leaks test08; bleeding_room's
floor -1.4 % in red against path). A cover met from the front (a closed solid's near
face, a table top's underside) does not count: its face of the surfel's facing lies
beyond it, and so does the ceiling a floor sees.
"""

import drjit as dr
import mitsuba as mi
import numpy as np

from .direct_light import surfel_offset
from .surfels import registry_ids
from .transfers import to_device

#: Rays (of six) that must meet a one-sided surface from behind for a surfel to be inside.
INSIDE_VOTES = 4

#: Rays that must meet a surface within a surfel's radius for it to be covered.
COVER_RAYS = 5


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


def _covers(scene, tables, origin, frame, reach):
    """Whether all COVER_RAYS rays from `origin` (along frame.n, and tilted from it by
    45 degrees towards +-s and +-t) meet an opaque surface, from either side, within
    `reach` (mi.Float per lane); and whether the one along frame.n first meets, at any
    distance, an opaque surface with a face turned as frame.n is (a one-sided surface
    met from behind, or a two-sided one)."""
    one_sided, opaque = tables
    tilt = dr.sqrt(0.5)

    def body(k, covered, under):
        side = dr.select(k < 3, frame.s, frame.t) * dr.select((k & 1) == 0, tilt, -tilt)
        direction = dr.select(k == 0, frame.n, frame.n * tilt + side)
        si = scene.ray_intersect(mi.Ray3f(origin, direction), mi.RayFlags.Minimal, False)
        shape = dr.reinterpret_array(mi.UInt32, si.shape)
        hit = si.is_valid() & (shape < dr.width(opaque))
        hit &= dr.gather(mi.Bool, opaque, shape, hit)
        turned = ~dr.gather(mi.Bool, one_sided, shape, hit) | (dr.dot(si.n, direction) > 0)
        under = dr.select(k == 0, hit & turned, under)
        return k + 1, covered & hit & (si.t <= reach), under

    every = dr.full(mi.Bool, True, dr.width(origin))
    _, covered, under = dr.while_loop(
        state=(mi.UInt32(0), every, mi.Bool(every)), cond=lambda k, covered, under: k < COVER_RAYS,
        body=body, labels=('k', 'covered', 'under'), label='mi_pcb.covered_surfels')
    return covered, under


def hidden_surfels(scene, samples):
    """Per surfel of `samples` (:class:`~mi_pcb.surfels.SurfelSamples`), two mi.Bool:
    whether it lies inside a closed solid or is covered (hidden), and whether it lies
    under a cover of its own facing (the octree keeps it apart from the cover's face)."""
    tables = _side_tables(scene)
    origin = samples.p + samples.n * surfel_offset(samples)
    frame = mi.Frame3f(samples.n)
    one, any_opaque = _votes(scene, tables, origin, frame)
    inside = one >= INSIDE_VOTES
    if not _sensor_enclosed(scene, tables):
        inside |= any_opaque == 6
    covered, under = _covers(scene, tables, origin, frame, dr.sqrt(samples.area / dr.pi))
    return inside | covered, under
