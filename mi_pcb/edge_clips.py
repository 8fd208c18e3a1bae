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
it lies within the edge. Not handled: at a reflex corner of a non-convex outline (an
L-shaped plate), an edge's line runs on past the corner and may cut surface there; meshes
only (Mitsuba's ``rectangle`` and ``cube`` are meshes; its ``disk`` and ``sphere`` shapes,
and camera-mode surfels, which come from ray hits, carry no edge lines).
"""

import functools

import numpy as np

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
