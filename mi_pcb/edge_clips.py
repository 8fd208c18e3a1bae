"""Where a surfel's disc stops: the edges at which its mesh ends or folds.

A disc's rim (out to ``radius_scale`` times its radius) closes the gaps between its
neighbours on one surface. Past an edge where the surface ends or folds there are no
neighbours, and the rim adds surface that is not there: thin_blind's slats, 7 cm wide
under one row of discs 3.3 cm in radius (30 000 surfels), reached 1.5 cm past either side
in the gather's casts, 43 % more slat than there is: the light of the slat below read
+45 % (0.44 against path's 0.30 on its top face, a gather at every pixel; 4e2dd65).

So the gather and the ray casts stop a disc at such an edge. Each surfel keeps up to
MAX_CLIPS edge lines, in its plane, as c = v / |v|^2 (v from the surfel's centre to the
line, at right angles to it); a point q of the disc (from its centre) is part of it where
q . c <= 1 for each. An edge cuts a disc only where the disc, cut there, still covers its
lattice cell (see min_distance): a strip far narrower than a disc (a slat's 8 mm side
under discs of 3.6 cm) keeps its whole disc, whose overhang past the strip's sides makes
up, in area, for the gaps between its few discs along it.

The edges a surfel may be clipped by are the open ones of its triangle and of the
triangles that continue it across its other edges (a quad's two halves, a tessellated
plane's first ring). An edge is open where no other triangle of the mesh meets it, more
than two do, or the one that does folds away by more than CREASE_COS (the signed angle
of consistently wound normals: a fin folded back onto itself is open). Triangles of no
area neither meet nor continue anything. A line is used only where the surfel's foot on
it lies within the edge.

:func:`clip_vectors` computes the clips on the device, one lane a surfel, from the mesh's
edge tables (:func:`edge_tables`, built once on the host); :func:`edge_clips` is its slow
obvious twin on the host (numpy), which the tests hold it to. Not handled: at a reflex
corner of a non-convex outline (an L-shaped plate), an edge's line runs on past the
corner and may cut surface there; meshes only (Mitsuba's ``rectangle`` and ``cube`` are
meshes; its ``disk`` and ``sphere`` shapes, and camera-mode surfels, which come from ray
hits, carry no edge lines).
"""

import functools
from dataclasses import dataclass

import drjit as dr
import mitsuba as mi
import numpy as np

from .transfers import to_device

#: An edge between triangles whose normals are further apart than this cosine (about 25
#: degrees, as the sparse gather's NORMAL_COS: a fold the gather raster does not resolve
#: better) is a crease: the discs of either side stop there.
CREASE_COS = 0.9

#: Edge lines kept per surfel (a strip's two sides and its end, or a corner's two edges).
MAX_CLIPS = 3

#: The surfel arrays that hold them (mi.Vector3f each, zero where no edge clips).
CLIP_ARRAYS = tuple(f'clip{k}' for k in range(MAX_CLIPS))

#: Surfels whose clips are computed at once (bounds the host memory: about 2 kB each).
CHUNK = 1 << 16


@functools.lru_cache(maxsize=None)
def min_distance():
    """Edges nearer than this many disc radii do not cut the disc (0.57): its cell is a
    strip narrower than the disc, which its rim, cut, no longer covers. The least distance
    x from an edge at which a rim of COVER_SCALE radii (the smallest), cut at the edge,
    still reaches the far corners of a lattice cell of the disc's area (pi radii^2) whose
    side lies on the edge (the lattice's rows lie half a cell inside a piece's sides, so
    the cell is 2 x by pi / (2 x)): (pi / (4 x))^2 + x^2 = COVER_SCALE^2, on the branch
    below the square cell's x = sqrt(pi) / 2. By bisection."""
    from .gather import COVER_SCALE     # here: gather imports this module
    scale = COVER_SCALE
    lo, hi = 1e-3, np.sqrt(np.pi) / 2
    for _ in range(60):
        x = 0.5 * (lo + hi)
        lo, hi = (x, hi) if (np.pi / (4 * x)) ** 2 + x * x > scale * scale else (lo, x)
    return hi



def _welded(vertices, mesh_of_vertex):
    """Vertex ids that are equal where positions (float32) and meshes are."""
    keys = np.empty((len(vertices), 4), np.float32)
    keys[:, :3] = vertices + np.float32(0.0)       # -0.0 as +0.0
    keys.view(np.int32)[:, 3] = mesh_of_vertex
    _, ids = np.unique(keys.view(np.dtype((np.void, 16))).ravel(), return_inverse=True)
    return ids.ravel().astype(np.int64)


def open_edges(vertices, faces, mesh_of_face):
    """Per triangle edge k (opposite corner k): whether it is open (see the module), and
    the one triangle that continues the surface across it (-1 where none)."""
    triangles = len(faces)
    mesh_of_vertex = np.zeros(len(vertices), np.int64)
    mesh_of_vertex[faces.ravel()] = np.repeat(mesh_of_face, 3)
    ids = _welded(vertices.astype(np.float32), mesh_of_vertex)[faces]   # (T, 3)
    corners = vertices[faces]
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    length = np.linalg.norm(normal, axis=1, keepdims=True)
    normal /= np.maximum(length, 1e-300)
    # Edges run from corner k + 1 to k + 2; those of triangles of no area are left out.
    a, b = ids[:, [1, 2, 0]].ravel(), ids[:, [2, 0, 1]].ravel()
    real = np.repeat(length[:, 0] > 0, 3)
    key = np.where(real, np.minimum(a, b) * (int(ids.max()) + 1) + np.maximum(a, b), -1
                   - np.arange(3 * triangles))
    order = np.argsort(key, kind='stable')
    sorted_key = key[order]
    starts = np.flatnonzero(np.r_[True, sorted_key[1:] != sorted_key[:-1]])
    size = np.diff(np.r_[starts, len(key)])
    # Edges on exactly two triangles: each one's partner.
    partner = np.full(len(key), -1, np.int64)
    two = starts[size == 2]
    partner[order[two]], partner[order[two + 1]] = order[two + 1], order[two]
    other = np.where(partner >= 0, partner // 3, -1)
    # Consistently wound neighbours run along their shared edge in opposite directions;
    # where they run alike, one normal is flipped.
    wound = np.where(a[np.maximum(partner, 0)] == b, 1.0, -1.0)
    cos = wound * np.einsum('ij,ij->i', normal[np.arange(triangles).repeat(3)],
                            normal[np.maximum(other, 0)])
    continues = (other >= 0) & (cos >= CREASE_COS)
    return ~continues.reshape(triangles, 3), np.where(continues, other, -1).reshape(triangles, 3)


#: An across entry where no triangle continues the surface.
NONE = 0xFFFFFFFF


@dataclass
class EdgeTables:
    """A stack of meshes' buffers on the device, flat as Mitsuba's meshes hold them, and
    their edges (see :func:`open_edges`): bit k of ``open`` is triangle t's edge k's
    openness, ``across[3 t + k]`` the triangle continuing it (NONE where none)."""
    faces: object      # mi.UInt32, 3 per triangle
    vertices: object   # mi.Float, 3 per vertex (float32, as the meshes)
    open: object       # mi.UInt32, one per triangle
    across: object     # mi.UInt32, 3 per triangle


def edge_tables(vertices, faces, mesh_of_face):
    """EdgeTables of stacked meshes: `vertices` (V, 3) float32, `faces` (T, 3) and
    `mesh_of_face` (T,)."""
    is_open, across = open_edges(vertices.astype(np.float64), faces, mesh_of_face)
    bits = (is_open * np.array([1, 2, 4])).sum(axis=1)
    return EdgeTables(
        faces=to_device(mi.UInt32, np.ravel(faces).astype(np.uint32), 'mesh_faces'),
        vertices=to_device(mi.Float, np.ravel(vertices).astype(np.float32), 'mesh_vertices'),
        open=to_device(mi.UInt32, bits.astype(np.uint32), 'edge_open'),
        across=to_device(mi.UInt32, np.where(across >= 0, across, NONE).ravel()
                         .astype(np.uint32), 'edge_across'))


def clip_vectors(tables, triangle, b1, b2, area, active=True):
    """The MAX_CLIPS clip vectors (mi.Vector3f each, zero where no edge clips) of surfels
    on triangles `triangle` (mi.UInt32) of `tables` (EdgeTables) at barycentrics (b1, b2),
    each standing for `area`: :func:`edge_clips` in one kernel, in float64 like it."""
    def corner(tri, k, valid):
        vertex = dr.gather(mi.UInt32, tables.faces, tri * 3 + k, valid)
        return mi.Vector3d(dr.gather(mi.Vector3f, tables.vertices, vertex, valid))

    # The surfel's point, its plane's normal and the least distance of a clipping edge.
    p = [corner(triangle, k, active) for k in range(3)]
    b1, b2 = mi.Float64(b1), mi.Float64(b2)
    x = p[0] * (1.0 - b1 - b2) + p[1] * b1 + p[2] * b2
    n = dr.cross(p[1] - p[0], p[2] - p[0])
    n /= dr.maximum(dr.norm(n), 1e-300)
    reach = min_distance() * dr.sqrt(mi.Float64(area) / np.pi)
    # Candidate edges: the triangle's own three and those of each triangle across them.
    triangles = [(triangle, active)]
    for j in range(3):
        other = dr.gather(mi.UInt32, tables.across, triangle * 3 + j, active)
        triangles.append((other, active & (other != NONE)))
    # The MAX_CLIPS nearest kept lines, nearest first; ties keep the earlier candidate.
    nearest = [(mi.Float64(dr.inf), mi.Vector3d(0.0)) for _ in range(MAX_CLIPS)]
    for tri, valid in triangles:
        bits = dr.gather(mi.UInt32, tables.open, tri, valid)
        for k in range(3):
            is_open = valid & ((bits & (1 << k)) != 0)
            # The edge's ends (opposite corner k), in the surfel's plane, from its point.
            start, end = (corner(tri, (k + step) % 3, is_open) - x for step in (1, 2))
            start -= dr.dot(start, n) * n
            end -= dr.dot(end, n) * n
            edge = end - start
            length2 = dr.squared_norm(edge)
            along = -dr.dot(start, edge) / dr.maximum(length2, 1e-300)
            v = start + along * edge
            distance = dr.norm(v)
            keep = is_open & (length2 > 0) & (along >= 0) & (along <= 1) \
                & (distance >= reach) & (distance > 0)
            distance = dr.select(keep, distance, dr.inf)
            # Insert it where it belongs (strictly nearer than those after it).
            closer = [distance < held for held, _ in nearest]
            nearest = _inserted(nearest, closer, distance, v)
    clips = []
    for distance, v in nearest:
        c = v / dr.select(dr.isfinite(distance), dr.square(distance), 1.0)
        keep = dr.isfinite(distance)
        clips.append(mi.Vector3f(*(dr.select(keep & dr.isfinite(axis), axis, 0.0)
                                   for axis in c)))
    return clips


def _inserted(nearest, closer, distance, v):
    """`nearest` ((distance, v) pairs, ascending) with (distance, v) put before the first
    pair it is `closer` than, those after it shifted down one (the last one drops out)."""
    result = [tuple(dr.select(closer[0], new, held) for new, held in
                    zip((distance, v), nearest[0]))]
    for i in range(1, len(nearest)):
        here = tuple(dr.select(closer[i], new, held) for new, held in
                     zip((distance, v), nearest[i]))
        result.append(tuple(dr.select(closer[i - 1], shifted, kept) for shifted, kept in
                            zip(nearest[i - 1], here)))
    return result


def _candidate_edges(faces, is_open, across):
    """Per triangle, the 12 edge slots (triangle, k) it may be clipped by: its own three and
    the three of each triangle across its edges, and which of them are open."""
    triangles = len(faces)
    own = np.arange(triangles)
    tri = np.concatenate([np.repeat(own[:, None], 3, 1)]
                         + [np.repeat(np.maximum(across[:, k], 0)[:, None], 3, 1)
                            for k in range(3)], axis=1)                    # (T, 12)
    k = np.tile(np.arange(3), 4)[None, :].repeat(triangles, 0)
    valid = np.concatenate([np.ones((triangles, 3), bool)]
                           + [np.repeat((across[:, k] >= 0)[:, None], 3, 1)
                              for k in range(3)], axis=1)
    return tri, k, valid & is_open[tri, k]


def edge_clips(vertices, faces, mesh_of_face, triangle, b1, b2, area):
    """(N, MAX_CLIPS, 3) float32: the clip vectors c of surfels on triangles `triangle` of
    stacked meshes (float64 `vertices`, `faces`, `mesh_of_face`) at barycentrics (b1, b2),
    each standing for `area`; zero where no edge clips."""
    clips = np.zeros((len(triangle), MAX_CLIPS, 3), np.float32)
    if len(triangle) == 0:
        return clips
    is_open, across = open_edges(vertices, faces, mesh_of_face)
    slots = _candidate_edges(faces, is_open, across)
    for first in range(0, len(triangle), CHUNK):
        part = slice(first, first + CHUNK)
        clips[part] = _clips(vertices, faces, slots, triangle[part], b1[part], b2[part],
                             area[part])
    return clips


def _clips(vertices, faces, slots, triangle, b1, b2, area):
    """edge_clips for one chunk of surfels, from the triangles' candidate edge slots."""
    tri, k, valid = (slot[triangle] for slot in slots)                    # (N, 12)
    corners = vertices[faces[triangle]]                                    # (N, 3, 3)
    x = corners[:, 0] * (1.0 - b1 - b2)[:, None] + corners[:, 1] * b1[:, None] \
        + corners[:, 2] * b2[:, None]
    n = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    radius = np.sqrt(area / np.pi)
    # The edge's ends (opposite corner k: corners k + 1 and k + 2), in the surfel's plane.
    start = vertices[faces[tri, (k + 1) % 3]] - x[:, None]
    end = vertices[faces[tri, (k + 2) % 3]] - x[:, None]
    start -= np.einsum('nsi,ni->ns', start, n)[..., None] * n[:, None]
    end -= np.einsum('nsi,ni->ns', end, n)[..., None] * n[:, None]
    edge = end - start
    length2 = np.einsum('nsi,nsi->ns', edge, edge)
    along = -np.einsum('nsi,nsi->ns', start, edge) / np.maximum(length2, 1e-300)
    v = start + along[..., None] * edge                 # the foot, from the surfel
    distance = np.linalg.norm(v, axis=2)
    keep = valid & (length2 > 0) & (along >= 0) & (along <= 1) \
        & (distance >= min_distance() * radius[:, None]) & (distance > 0)
    distance = np.where(keep, distance, np.inf)
    nearest = np.argsort(distance, axis=1, kind='stable')[:, :MAX_CLIPS]
    rows = np.arange(len(triangle))[:, None]
    chosen = np.isfinite(distance[rows, nearest])
    c = v[rows, nearest] / np.where(chosen, distance[rows, nearest] ** 2, 1.0)[..., None]
    return np.where(chosen[..., None] & np.isfinite(c), c, 0.0).astype(np.float32)
