"""Surfels inside closed solids, which the bake leaves out.

Where solids overlap (walls modelled as boxes that run into each other at a room's
edges), part of one's surface lies inside the other. Surfels there cannot be seen and
get no light (their shadow rays start inside a solid), yet their discs reach out of the
crease: thin_blind's creases and the rim of its back wall were 5-9 % dark with them.

A surfel is inside when at least INSIDE_VOTES of six rays from it (along its normal,
against it and along both tangents, from just off its surface) first meet a one-sided
surface from behind. Two-sided, see-through and glass surfaces have no inside (their
back is a surface too), so hits on them do not count: a room of two-sided walls whose
normals point out, or an object inside a glass case, keeps its surfels; so does a floor
under a one-sided table top (one ray of six).
"""

import drjit as dr
import mitsuba as mi
import numpy as np

from .direct_light import surfel_offset
from .surfels import registry_ids
from .transfers import to_device

#: Rays (of six) that must meet a one-sided surface from behind for a surfel to be inside.
INSIDE_VOTES = 4


def _one_sided_table(scene):
    """Per shape registry id (mi.Bool, uploaded): whether the shape's BSDF is one-sided
    (no back side: opaque and not two-sided). A table, not a BSDF call per hit: the call
    traced every BSDF of the scene into the kernel (5 s to compile for large_scene on
    the CPU). Shapes not listed (an instance's own shapes) count as two-sided."""
    shapes = scene.shapes()
    ids = registry_ids(shapes)
    table = np.zeros(int(ids.max(initial=0)) + 1, bool)
    table[ids] = [not mi.has_flag(shape.bsdf().flags(), mi.BSDFFlags.BackSide)
                  for shape in shapes]
    return to_device(mi.Bool, table, 'one_sided')


def inside_solids(scene, samples):
    """Per surfel (mi.Bool) of `samples` (:class:`~mi_pcb.surfels.SurfelSamples`):
    whether it lies inside a closed solid."""
    one_sided = _one_sided_table(scene)
    origin = samples.p + samples.n * surfel_offset(samples)
    frame = mi.Frame3f(samples.n)

    # One ray per loop step (one ray cast in the kernel, not six to compile).
    def body(k, votes):
        axis = dr.select(k < 2, frame.n, dr.select(k < 4, frame.s, frame.t))
        direction = dr.select((k & 1) == 0, axis, -axis)
        si = scene.ray_intersect(mi.Ray3f(origin, direction), mi.RayFlags.Minimal, False)
        shape = dr.reinterpret_array(mi.UInt32, si.shape)
        listed = si.is_valid() & (shape < dr.width(one_sided))
        behind = listed & dr.gather(mi.Bool, one_sided, shape, listed) \
            & (dr.dot(si.n, direction) > 0)
        return k + 1, votes + mi.UInt32(behind)

    _, votes = dr.while_loop(state=(mi.UInt32(0), dr.zeros(mi.UInt32, len(samples))),
                             cond=lambda k, votes: k < 6, body=body, labels=('k', 'votes'),
                             label='mi_pcb.inside_solids')
    return votes >= INSIDE_VOTES
