"""Surfel placement on the device (Dr.Jit): ``area`` and ``camera`` modes.

Both return a :class:`SurfelSamples` of device arrays: where each surfel lies, which
way it faces, how much surface it stands for, and which shape it came from (for its
BSDF and emitter). Lighting is computed afterwards by :mod:`mi_pcb.direct_light`.
"""

import dataclasses
from dataclasses import dataclass
import warnings

import drjit as dr
import mitsuba as mi
import numpy as np

from .edge_clips import CLIP_ARRAYS, clip_vectors, edge_tables
from .parameters import FLOOR_SHARE, MIN_SURFELS_PER_SHAPE, auto_surfel_count
from .transfers import to_device

#: Most surfaces one camera ray is followed through.
MAX_LAYERS = 64

#: Rays per axis of camera mode's pilot pass (measures surfaces crossed per ray).
PILOT_RAYS = 64

#: Camera mode's bundles of parallel lines: how many directions (over a hemisphere;
#: a surface's nearest one lies within 28 degrees of its normal, so its lattice is
#: stretched by at most 1 / cos 28 = 1.13), and rays per axis of a bundle in the pilot.
LINE_DIRECTIONS = 16
PILOT_LINES = 16

#: The bundle index of the camera's own rays (the lines' are 0 .. LINE_DIRECTIONS - 1).
CAMERA = LINE_DIRECTIONS

#: Slots a march writes crossings into (rays x an equal share, at most MAX_LAYERS each).
CROSSING_SLOTS = 1 << 20


@dataclass
class SurfelSamples:
    """Surfels on the device, before lighting."""
    p: object       # mi.Point3f
    n: object       # mi.Normal3f: the side the surfel reflects to
    n_geo: object   # mi.Normal3f: the shape's own normal at p (n or -n)
    uv: object      # mi.Point2f
    area: object    # mi.Float: surface the surfel stands for
    shape: object   # mi.UInt32: registry id of the shape (reinterpret as mi.ShapePtr)
    clip0: object   # mi.Vector3f: an edge where its disc stops (mi_pcb.edge_clips; 0: none)
    clip1: object   # mi.Vector3f: a second one (CLIP_ARRAYS names them all)
    clip2: object   # mi.Vector3f: a third

    def __len__(self):
        return dr.width(self.area)


def allocate_counts(areas, total):
    """Splits `total` over shapes in proportion to area (largest remainder), but at least
    a floor each (MIN_SURFELS_PER_SHAPE, lowered so that the floors take at most
    FLOOR_SHARE of `total`; at least 1, so more than `total` where it is below the number
    of shapes); shapes of zero area get none."""
    areas = np.asarray(areas, np.float64)
    has_area = areas > 0
    floor = max(1, min(MIN_SURFELS_PER_SHAPE,
                       int(FLOOR_SHARE * total) // max(1, int(has_area.sum()))))
    # Water-filling: a shape whose share of what the others leave is below the floor
    # gets the floor, until every other share is above it.
    at_floor = np.zeros(len(areas), bool)
    while True:
        free = has_area & ~at_floor
        left = total - floor * int(at_floor.sum())
        share = np.where(free, areas / max(areas[free].sum(), 1e-300) * left, 0.0)
        below = free & (share < floor)
        if not below.any():
            break
        at_floor |= below
    counts = np.floor(share).astype(np.int64)
    spare = int(left - counts.sum())
    if spare > 0 and free.any():
        order = np.flatnonzero(free)[np.argsort((counts - share)[free], kind='stable')]
        counts[order[:spare]] += 1
    counts[at_floor] = floor
    return np.where(has_area, np.maximum(counts, 1), 0)


def systematic_counts(share, spans):
    """Integer counts summing to round(share.sum()) over each span (slices, one after the
    other) with every partial sum within 1/2 of the shares' (systematic sampling):
    pieces much smaller than one surfel get one in turn, in their order, instead of all
    rounding to zero. The partial sums restart on every span (one cumsum each: one sum
    over all spans less an offset would round otherwise)."""
    partial = np.empty(len(share))
    for span in spans:
        np.cumsum(share[span], out=partial[span])
    edges = np.round(partial)
    before = np.concatenate(([0.0], edges[:-1]))
    before[[span.start for span in spans]] = 0.0
    return (edges - before).astype(np.int64)


def _row_counts(piece_of_row, share_of_row, counts):
    """Points per row: counts[p] over the rows of piece p, one each and the rest by the
    largest remainder of the rows' area shares (share_of_row sums to 1 per piece)."""
    rows_per_piece = np.bincount(piece_of_row, minlength=len(counts))
    extra = counts - rows_per_piece
    want = share_of_row * extra[piece_of_row]
    base = np.floor(want).astype(np.int64)
    left = extra - np.bincount(piece_of_row, weights=base, minlength=len(counts)).astype(np.int64)
    # Rank of each row's remainder within its piece, largest first.
    order = np.lexsort((base - want, piece_of_row))
    first_row = np.cumsum(rows_per_piece) - rows_per_piece
    rank = np.empty(len(order), np.int64)
    rank[order] = np.arange(len(order)) - first_row[piece_of_row[order]]
    return 1 + base + (rank < left[piece_of_row])


def _rows(rows):
    """Piece of each row and the row's index within its piece, rows[p] rows per piece."""
    piece_of_row = np.repeat(np.arange(len(rows)), rows)
    k = np.arange(len(piece_of_row)) - np.repeat(np.cumsum(rows) - rows, rows)
    return piece_of_row, k


def row_lattice(counts, piece_of_row, share_of_row):
    """A lattice of rows over pieces (parameter squares [0, 1]^2, rows stacked along t):
    counts[p] points for piece p, spaced evenly along each row at s = (j + 1/2) / n_row.
    Returns each point's row, its s, and the share of its piece's area it stands for."""
    per_row = _row_counts(piece_of_row, share_of_row, counts)
    row = np.repeat(np.arange(len(per_row)), per_row)
    j = np.arange(len(row)) - np.repeat(np.cumsum(per_row) - per_row, per_row)
    return row, (j + 0.5) / per_row[row], share_of_row[row] / per_row[row]


def row_count(height, area, count):
    """Rows of a lattice of `count` points over a piece of `area` `height` across its
    rows: square cells of side sqrt(area / count), at least one row, at most count."""
    spacing = np.sqrt(area / np.maximum(count, 1))
    return np.clip(np.round(height / np.maximum(spacing, 1e-30)), 1, np.maximum(count, 1)
                   ).astype(np.int64)


def concat(arrays):
    """Concatenates Dr.Jit arrays of one type (flat or 2/3-vector) along their lanes."""
    first = arrays[0]
    if dr.depth_v(first) == 1:
        return dr.concat(arrays)
    return type(first)(*(dr.concat([a[i] for a in arrays]) for i in range(len(first))))


def registry_ids(shapes):
    """Registry ids (np.uint32) of `shapes`: what a ray's ``si.shape`` and
    :attr:`SurfelSamples.shape` hold, reinterpreted as mi.UInt32."""
    return np.array([dr.reinterpret_array(mi.UInt32, mi.ShapePtr(shape))[0]
                     for shape in shapes], np.uint32)


def _is_instance(shape):
    return shape.class_name() == 'Instance'


def _two_sided(shape_ids):
    """Which surfels lie on a BSDF that reflects diffusely or glossily on its back side."""
    bsdf = dr.reinterpret_array(mi.ShapePtr, shape_ids).bsdf()
    flags = bsdf.flags()
    return mi.has_flag(flags, mi.BSDFFlags.BackSide) & mi.has_flag(flags, mi.BSDFFlags.Smooth)


def _with_back_twins(s):
    """Appends a twin facing -n to every surfel whose material reflects on both sides."""
    twin = dr.compress(_two_sided(s.shape))
    if dr.width(twin) == 0:
        return s

    def cat(x):
        return concat([x, dr.gather(type(x), x, twin)])
    p, n_geo, uv, area, shape = map(cat, (s.p, s.n_geo, s.uv, s.area, s.shape))
    n = concat([s.n, -dr.gather(type(s.n), s.n, twin)])
    return SurfelSamples(p=p, n=n, n_geo=n_geo, uv=uv, area=area, shape=shape,
                         **{name: cat(getattr(s, name)) for name in CLIP_ARRAYS})


@dataclass
class _Pieces:
    """Meshes cut into lattice pieces, each the image of the parameter square under
    p(s, t) = corner + s along + t across - taper s t along: parallelograms (taper 0,
    two triangles that share their longest edge) and single triangles (taper 1: rows
    parallel to the longest edge, shrinking to the apex at t = 1)."""
    corner: np.ndarray   # (P, 3) float64
    along: np.ndarray    # (P, 3): the longer side (a parallelogram's) or the longest edge
    across: np.ndarray   # (P, 3)
    taper: np.ndarray    # (P,) 0 or 1
    area: np.ndarray     # (P,)
    tri_s: np.ndarray    # (P,) triangle holding the points with s >= t
    tri_t: np.ndarray    # (P,) triangle holding the points with s < t
    mesh: np.ndarray     # (P,) the mesh the piece lies on

    def height(self):
        """Extent across the rows (perpendicular to `along`)."""
        return self.area * (1.0 + self.taper) / np.maximum(np.linalg.norm(self.along, axis=1),
                                                            1e-300)

    def point(self, piece, s_along, t_across):
        """Points p(s, t) of the given pieces, as their x, y and z arrays (axis by axis:
        the same floats as on (N, 3) rows, in a fraction of the time)."""
        tapered = self.taper[piece] * s_along * t_across

        def of_piece(vectors, axis):
            return vectors[:, axis][piece]
        return [of_piece(self.corner, axis) + s_along * of_piece(self.along, axis)
                + t_across * of_piece(self.across, axis) - tapered * of_piece(self.along, axis)
                for axis in range(3)]


def _mesh_pieces(vertices, faces, mesh_of_face):
    """Lattice pieces of triangle meshes stacked into one vertex and one face array (faces
    index the stacked vertices, mesh_of_face is nondecreasing), in the order of their
    first triangle: mesh by mesh."""
    corners = vertices[faces]                                      # (T, 3 corners, 3)
    area = 0.5 * np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0],
                                         corners[:, 2] - corners[:, 0]), axis=1)
    # Edge k lies opposite corner k; the longest one is the base, its opposite the apex.
    edge_len = np.linalg.norm(corners[:, [2, 0, 1]] - corners[:, [1, 2, 0]], axis=2)
    apex = np.argmax(edge_len, axis=1)
    triangles = np.arange(len(faces))
    base_start = corners[triangles, (apex + 1) % 3]
    base_end = corners[triangles, (apex + 2) % 3]
    apex_point = corners[triangles, apex]

    # Pairs: triangles of one mesh whose longest edges join the same two points (by
    # position: split vertices share none of their indices) and whose apexes mirror each
    # other through its midpoint, to float32 precision of the coordinates.
    ends = np.empty((len(faces), 2, 4), np.float32)
    ends[:, 0, :3], ends[:, 1, :3] = base_start, base_end
    ends.view(np.int32)[:, :, 3] = mesh_of_face[:, None]   # no point is on two meshes
    _, point_id = np.unique(ends.reshape(-1, 4).view(np.dtype((np.void, 16))),
                            return_inverse=True)
    point_id = point_id.reshape(-1, 2).astype(np.int64)
    key = np.min(point_id, axis=1) * (int(point_id.max()) + 1) + np.max(point_id, axis=1)
    order = np.argsort(key, kind='stable')
    same = key[order[1:]] == key[order[:-1]]
    alone = np.ones(len(order) + 1, bool)
    alone[1:-1] = ~same
    # Exactly two triangles on the edge: order[i], order[i + 1] with i a pair start.
    pair_start = np.flatnonzero(same & alone[:-2] & alone[2:])
    first, second = order[pair_start], order[pair_start + 1]
    scale = np.max(np.abs(np.concatenate((base_start[first], base_end[first], apex_point[first],
                                          apex_point[second]), axis=1)), axis=1)
    mirror = np.linalg.norm(apex_point[first] + apex_point[second] - base_start[first]
                            - base_end[first], axis=1)
    flat = mirror <= 16 * np.finfo(np.float32).eps * (scale + edge_len[first, apex[first]])
    flat &= (area[first] > 0) & (area[second] > 0)
    first, second = first[flat], second[flat]
    paired = np.zeros(len(faces), bool)
    paired[first] = paired[second] = True
    single = np.flatnonzero(~paired)

    # Parallelogram base_start, apex 1, base_end, apex 2: edges from base_start to either
    # apex, rows along the longer.
    to_apex1 = apex_point[first] - base_start[first]
    to_apex2 = apex_point[second] - base_start[first]
    swap = np.linalg.norm(to_apex2, axis=1) > np.linalg.norm(to_apex1, axis=1)
    along = np.where(swap[:, None], to_apex2, to_apex1)
    across = np.where(swap[:, None], to_apex1, to_apex2)
    # Points with more of to_apex1 than of to_apex2 lie in the first triangle's half.
    tri_s = np.where(swap, second, first)
    tri_t = np.where(swap, first, second)
    parts = _Pieces(corner=np.concatenate((base_start[first], base_start[single])),
                    along=np.concatenate((along, base_end[single] - base_start[single])),
                    across=np.concatenate((across, apex_point[single] - base_start[single])),
                    taper=np.concatenate((np.zeros(len(first)), np.ones(len(single)))),
                    area=np.concatenate((area[first] + area[second], area[single])),
                    tri_s=np.concatenate((tri_s, single)), tri_t=np.concatenate((tri_t, single)),
                    mesh=mesh_of_face[np.concatenate((first, single))])
    first_triangle = np.argsort(np.concatenate((np.minimum(first, second), single)), kind='stable')
    return _Pieces(*(getattr(parts, field)[first_triangle]
                     for field in _Pieces.__dataclass_fields__))


def _barycentric(point, corner0, corner1, corner2):
    """Barycentric coordinates (b1, b2) of points in triangles (corner0, corner1, corner2),
    each given as its x, y and z arrays."""
    def minus(x, y):
        return [x_axis - y_axis for x_axis, y_axis in zip(x, y)]

    def dot(x, y):
        return x[0] * y[0] + x[1] * y[1] + x[2] * y[2]   # ((x + y) + z), as numpy's sum
    edge1, edge2, offset = minus(corner1, corner0), minus(corner2, corner0), minus(point, corner0)
    d11, d12, d22 = dot(edge1, edge1), dot(edge1, edge2), dot(edge2, edge2)
    d1, d2 = dot(offset, edge1), dot(offset, edge2)
    det = np.maximum(d11 * d22 - d12 * d12, 1e-300)
    b1 = np.clip((d22 * d1 - d12 * d2) / det, 0.0, 1.0)
    b2 = np.clip((d11 * d2 - d12 * d1) / det, 0.0, 1.0 - b1)
    return b1, b2


def _segment_starts(segment_of, segments):
    """Index of each segment's first element in an array sorted by segment, and the
    segments' sizes."""
    sizes = np.bincount(segment_of, minlength=segments)
    return np.cumsum(sizes) - sizes, sizes


def mesh_lattice(vertices, faces, counts, mesh_of_face=None):
    """counts[m] surfels over each mesh m of triangle meshes stacked into one vertex and
    one face array (faces index the stacked vertices; mesh_of_face, nondecreasing, says
    which mesh each face is on; None: one mesh, counts a number). Returns (triangle,
    barycentric b1, b2, area, mesh) for each surfel, mesh by mesh.

    Why a lattice of rows per piece: sampling the mesh through its triangle
    distribution (Mitsuba's sample_position) warps a stratified square into each
    triangle, which stretches cells along the edges and leaves gaps between the last
    surfels and the edge: in a closed cube of 12 triangles 1e-3 of what a surfel sees
    was uncovered, 95 instead of 100 in the albedo 0.99 furnace. Rows of square cells
    whose first and last rows and points lie half a cell inside the piece's sides put
    a surfel within a disc's reach of every point up to the edges; quads (two
    triangles) take one lattice, so their diagonal is no seam. Pieces far smaller than
    a surfel get one in turn (systematic), and lend their area to the next piece that
    has one.

    All meshes are placed at once (numpy over all their pieces); each one's surfels are
    those it would get alone."""
    if mesh_of_face is None:
        mesh_of_face = np.zeros(len(faces), np.int64)
    counts = np.atleast_1d(counts)
    meshes = len(counts)
    pieces = _mesh_pieces(vertices, faces, mesh_of_face)
    piece_count = len(pieces.area)
    mesh_start, pieces_per_mesh = _segment_starts(pieces.mesh, meshes)
    spans = [slice(start, start + size) for start, size in zip(mesh_start.tolist(),
                                                               pieces_per_mesh.tolist())]
    # Each mesh's area by numpy's pairwise sum, as np.sum of that mesh alone (reduceat
    # adds in another order).
    mesh_area = np.array([pieces.area[span].sum() for span in spans])
    piece_counts = systematic_counts(pieces.area / mesh_area[pieces.mesh] * counts[pieces.mesh],
                                     spans)
    has = piece_counts > 0
    # Owner: the next piece of the mesh with a surfel, else the mesh's last one.
    index = np.arange(piece_count)
    owner = np.minimum.accumulate(np.where(has, index, piece_count)[::-1])[::-1]
    last_owner = np.maximum.reduceat(np.where(has, index, -1), mesh_start)
    elsewhere = owner == piece_count
    elsewhere[~elsewhere] = pieces.mesh[owner[~elsewhere]] != pieces.mesh[~elsewhere]
    owner[elsewhere] = last_owner[pieces.mesh[elsewhere]]
    area = np.bincount(owner, weights=pieces.area, minlength=piece_count)
    # Rows of square cells; a row's share of the piece is its length times its height.
    piece_of_row, row_in_piece = _rows(
        np.where(has, row_count(pieces.height(), pieces.area, piece_counts), 0))
    rows = np.bincount(piece_of_row, minlength=piece_count)[piece_of_row]
    row_bottom, row_top = row_in_piece / rows, (row_in_piece + 1) / rows
    taper = pieces.taper[piece_of_row]
    # The integral of 1 - taper t over the row, and of t (1 - taper t).
    width = (row_top - row_bottom) * (1.0 - 0.5 * taper * (row_bottom + row_top))
    moment = (row_top ** 2 - row_bottom ** 2) / 2 - taper * (row_top ** 3 - row_bottom ** 3) / 3
    row_share = width / (1.0 - 0.5 * taper)
    row, s_along, fraction = row_lattice(piece_counts, piece_of_row, row_share)
    piece = piece_of_row[row]
    t_across = (moment / width)[row]                                   # the row's centroid
    mesh = pieces.mesh[piece]
    # A piece with one surfel (smaller than a cell) takes it at a stratified point drawn
    # uniformly over its area, not at its centroid: the centroids of a fan of slivers
    # lie on one arc (85 % of such a floor was outside every disc's reach).
    lone = np.flatnonzero(piece_counts[piece] == 1)
    if len(lone):
        # Low-discrepancy in both coordinates and uncorrelated with the pieces' order
        # (a Hammersley point's first coordinate grows with it): radical inverse and
        # the golden-ratio sequence, numbered from 0 on every mesh.
        lone_mesh = mesh[lone]
        number = np.arange(len(lone)) - np.searchsorted(lone_mesh, lone_mesh)
        radical, golden = radical_inverse_2(number), np.modf(number * 0.6180339887498949 + 0.5)[0]
        tapered = pieces.taper[piece[lone]] > 0
        s_along[lone] = radical
        t_across[lone] = np.where(tapered, 1.0 - np.sqrt(1.0 - golden), golden)  # density 1 - t
    points = pieces.point(piece, s_along, t_across)
    triangle = np.where(s_along >= t_across, pieces.tri_s[piece], pieces.tri_t[piece])
    coordinates = np.ascontiguousarray(vertices.T)
    corner_vertices = (faces[:, corner][triangle] for corner in range(3))
    b1, b2 = _barycentric(points, *([axis[vertex] for axis in coordinates]
                                    for vertex in corner_vertices))
    return triangle, b1, b2, area[piece] * fraction, mesh


def radical_inverse_2(k):
    """Van der Corput radical inverse in base 2 of uint32 numpy array k, as float64."""
    k = k.astype(np.uint32)
    k = ((k << 16) | (k >> 16)).astype(np.uint32)
    k = (((k & 0x00FF00FF) << 8) | ((k & 0xFF00FF00) >> 8)).astype(np.uint32)
    k = (((k & 0x0F0F0F0F) << 4) | ((k & 0xF0F0F0F0) >> 4)).astype(np.uint32)
    k = (((k & 0x33333333) << 2) | ((k & 0xCCCCCCCC) >> 2)).astype(np.uint32)
    k = (((k & 0x55555555) << 1) | ((k & 0xAAAAAAAA) >> 1)).astype(np.uint32)
    return k.astype(np.float64) / 2.0**32


def hammersley(counts):
    """Hammersley points of the unit square, counts[i] for shape i one after the other:
    the k-th of c is ((k + 1/2) / c, radical_inverse_2(k) + 1 / (2 c')), c' = c rounded
    up to a power of two: parameters for shapes other than meshes. (A lattice of rows
    through their sample_position was tried: it covers a rectangle and a disk to the
    edges, but a closed sphere of 5 000 surfels lost 5.6e-4 of its hemispheres to it and
    2e-4 or less to these points.)"""
    counts = np.atleast_1d(counts)
    count = np.repeat(counts, counts)
    index = np.arange(len(count)) - np.repeat(np.cumsum(counts) - counts, counts)
    return ((index + 0.5) / count,
            radical_inverse_2(index) + 0.5 / np.exp2(np.ceil(np.log2(np.maximum(count, 2)))))


def see_through_flags(flags):
    """Whether BSDF flags are those of a surface light passes unbent (a thin dielectric,
    a null BSDF, a mask of glass): no smooth lobe, and a null one or a transmission that
    is not delta. Such surfaces get no surfels, so gathers see through them (black discs
    there stopped every gather ray: the floor under a thin pane gathered nothing through
    it); their direct light reaches the surfels behind them through direct_light's null
    paths. Glass (delta transmission, no null lobe: glass_flags) gets surfels that
    gathers refract through (their ``ior``). `flags`: one shape's (an int: a bool back)
    or per lane (mi.UInt32: a mi.Bool back)."""
    null = (flags & int(mi.BSDFFlags.Null)) != 0
    diffuse_through = ((flags & int(mi.BSDFFlags.Transmission)) != 0) & \
        ((flags & int(mi.BSDFFlags.DeltaTransmission)) == 0)
    return (null | diffuse_through) & ((flags & int(mi.BSDFFlags.Smooth)) == 0)


def glass_flags(flags):
    """Whether BSDF flags are glass's: a delta transmission, no null and no smooth lobe
    (a ``dielectric``; a mask or blend of it with ``null`` passes light unbent instead).
    `flags` as in see_through_flags."""
    return ((flags & int(mi.BSDFFlags.DeltaTransmission)) != 0) & \
        ((flags & int(mi.BSDFFlags.Null)) == 0) & ((flags & int(mi.BSDFFlags.Smooth)) == 0)


def _usable(shapes):
    """The shapes with a finite, positive area that light does not simply pass, and one
    warning naming those of zero or non-finite area."""
    shapes = [s for s in shapes if not see_through_flags(s.bsdf().flags())]
    areas = np.array([float(s.surface_area()[0]) for s in shapes])
    ok = np.isfinite(areas) & (areas > 0)
    if not ok.all():
        names = ', '.join(sorted({s.id() or s.class_name() for s, k in zip(shapes, ok) if not k}))
        warnings.warn(f'mi_pcb: {int((~ok).sum())} shape(s) of zero or non-finite area get '
                      f'no surfels ({names})', stacklevel=3)
    return [s for s, k in zip(shapes, ok) if k], areas[ok]


def in_stable_order(shapes):
    """`shapes` sorted by id, type and bounds: Mitsuba's loader merges meshes in parallel
    and lists them in no fixed order, and the surfels (their Hammersley points, their
    order, hence the bake's float sums) must not depend on it."""
    def key(shape):
        box = shape.bbox()
        return (shape.id(), shape.class_name(), tuple(box.min), tuple(box.max))
    return sorted(shapes, key=key)


@dataclass
class _StackedMeshes:
    """Meshes' buffers, one after the other; faces index the stacked vertices."""
    vertices: np.ndarray       # (V, 3) float32
    faces: np.ndarray          # (T, 3) int64
    mesh_of_face: np.ndarray   # (T,)
    texcoords: np.ndarray      # (V, 2) float32, zero on meshes without texcoords

    @classmethod
    def of(cls, meshes):
        positions = [mesh.vertex_positions_buffer().numpy().reshape(-1, 3) for mesh in meshes]
        faces = [mesh.faces_buffer().numpy().reshape(-1, 3).astype(np.int64) for mesh in meshes]
        vertex_counts = np.array([len(mesh_positions) for mesh_positions in positions])
        vertex_starts = np.cumsum(vertex_counts) - vertex_counts
        texcoords = np.zeros((vertex_counts.sum(), 2), np.float32)
        for mesh, start, vertex_count in zip(meshes, vertex_starts, vertex_counts):
            if mesh.has_vertex_texcoords():
                texcoords[start:start + vertex_count] = \
                    mesh.vertex_texcoords_buffer().numpy().reshape(-1, 2)
        return cls(vertices=np.concatenate(positions),
                   faces=np.concatenate([mesh_faces + start
                                         for mesh_faces, start in zip(faces, vertex_starts)]),
                   mesh_of_face=np.repeat(np.arange(len(meshes)),
                                          [len(mesh_faces) for mesh_faces in faces]),
                   texcoords=texcoords)


@dataclass
class _Placement:
    """Where area mode puts each surfel, on the host: its shape (an index into the shapes
    sampled), the triangle and barycentrics (b1, b2) on a mesh or the Hammersley point
    (the sample of sample_position) elsewhere, and the area it stands for."""
    shape: np.ndarray      # (N,) int64
    triangle: np.ndarray   # (N,) uint32: a face of the stacked meshes, 0 off meshes
    sample: np.ndarray     # (2, N) float32: (b1, b2) or the Hammersley point
    area: np.ndarray       # (N,) float32


def _place(shapes, areas, counts, is_mesh, meshes):
    """counts[i] surfels on shapes[i] (of area areas[i]), shape by shape in order: all
    meshes' lattices at once, all other shapes' Hammersley points at once."""
    mesh_shapes, other_shapes = np.flatnonzero(is_mesh), np.flatnonzero(~is_mesh)
    sizes = counts.copy()
    if meshes is not None:
        triangle, b1, b2, mesh_area, mesh_of_point = mesh_lattice(
            meshes.vertices.astype(np.float64), meshes.faces, counts[mesh_shapes],
            meshes.mesh_of_face)
        mesh_point_start, sizes[mesh_shapes] = _segment_starts(mesh_of_point, len(mesh_shapes))
    shape_start = np.cumsum(sizes) - sizes
    shape_of_surfel = np.repeat(np.arange(len(shapes)), sizes)
    placement = _Placement(shape=shape_of_surfel,
                           triangle=np.zeros(len(shape_of_surfel), np.uint32),
                           sample=np.zeros((2, len(shape_of_surfel)), np.float32),
                           area=np.zeros(len(shape_of_surfel), np.float32))
    if meshes is not None:
        at = (shape_start[mesh_shapes][mesh_of_point] + np.arange(len(mesh_of_point))
              - mesh_point_start[mesh_of_point])
        placement.triangle[at] = triangle
        placement.sample[0, at], placement.sample[1, at] = b1, b2
        placement.area[at] = mesh_area
    if len(other_shapes):
        at = np.flatnonzero(~is_mesh[shape_of_surfel])
        placement.sample[0, at], placement.sample[1, at] = hammersley(counts[other_shapes])
        placement.area[at] = np.repeat(areas[other_shapes] / counts[other_shapes],
                                       counts[other_shapes])
    return placement


#: Bits of a shape's kind in sample_area's kernel.
_MESH, _FLIPPED, _TEXCOORDS = 1, 2, 4


def _mesh_surface(meshes, tables, triangle, barycentric, kind, on_mesh):
    """Position, face normal and uv at barycentrics (b1, b2) of triangles of stacked
    meshes (lanes on_mesh; their faces and vertices on the device in `tables`, an
    edge_clips.EdgeTables), by the operations of Mitsuba's
    Mesh::compute_surface_interaction (the same floats), for all meshes at once."""
    texcoords = to_device(mi.Float, np.ravel(meshes.texcoords).astype(np.float32),
                          'mesh_texcoords')
    corner = dr.gather(mi.Vector3u, tables.faces, triangle, on_mesh)
    p0, p1, p2 = (dr.gather(mi.Point3f, tables.vertices, vertex, on_mesh)
                  for vertex in corner)
    uv0, uv1, uv2 = (dr.gather(mi.Point2f, texcoords, vertex, on_mesh) for vertex in corner)
    b1, b2 = barycentric.x, barycentric.y
    b0 = 1.0 - b1 - b2
    position = dr.fma(p0, b0, dr.fma(p1, b1, p2 * b2))
    normal = mi.Normal3f(dr.normalize(dr.cross(p1 - p0, p2 - p0)))
    normal = dr.select((kind & _FLIPPED) != 0, -normal, normal)
    uv = dr.select((kind & _TEXCOORDS) != 0, dr.fma(uv2, b2, dr.fma(uv1, b1, uv0 * b0)),
                   barycentric)
    return position, normal, uv


def sample_area(scene, count):
    """Surfels over every shape in proportion to area, with a floor per shape
    (:func:`allocate_counts`; ``area`` mode): on meshes a lattice of rows per quad or
    triangle that reaches its edges, elsewhere Hammersley points through the shape's
    sample_position. None where the scene has no area.

    The placement is computed on the host for all shapes at once, then one kernel
    evaluates it for all of them (meshes by their stacked buffers, other shapes through
    one vectorized sample_position): per-shape values reach it as arrays, never as
    literals in its code, so it compiles once for any number of shapes."""
    shapes = in_stable_order(scene.shapes())
    # Mitsuba gives instances no area or sampling: they are skipped, with one warning.
    instances = [shape for shape in shapes if _is_instance(shape)]
    if instances:
        warnings.warn(f"mi_pcb: surfel_mode='area' cannot sample instances: {len(instances)} "
                      "get no surfels (surfel_mode='camera' places surfels on them)",
                      stacklevel=3)
        shapes = [shape for shape in shapes if not _is_instance(shape)]
    shapes, areas = _usable(shapes)
    if not shapes:
        return None
    counts = allocate_counts(areas, count)
    is_mesh = np.array([shape.is_mesh() for shape in shapes])
    meshes = _StackedMeshes.of([shape for shape in shapes if shape.is_mesh()]) \
        if is_mesh.any() else None
    placement = _place(shapes, areas, counts, is_mesh, meshes)

    # Lanes: the surfels, then a twin facing -n of every surfel whose material reflects
    # on both sides.
    two_sided = np.array([mi.has_flag(flags, mi.BSDFFlags.BackSide)
                          and mi.has_flag(flags, mi.BSDFFlags.Smooth)
                          for flags in (shape.bsdf().flags() for shape in shapes)])
    surfels = len(placement.shape)
    lane_of = np.concatenate((np.arange(surfels), np.flatnonzero(two_sided[placement.shape])))
    kind = np.array([(_MESH | _FLIPPED * shape.has_flipped_normals()
                      | _TEXCOORDS * shape.has_vertex_texcoords()) if shape.is_mesh() else 0
                     for shape in shapes], np.uint32)
    registry_id = registry_ids(shapes)
    lane_shape = placement.shape[lane_of]
    shape_id = to_device(mi.UInt32, registry_id[lane_shape].astype(np.uint32), 'surfel_shape')
    lane_kind = to_device(mi.UInt32, kind[lane_shape].astype(np.uint32), 'surfel_kind')
    sample = mi.Point2f(*(to_device(mi.Float, placement.sample[axis, lane_of].astype(np.float32),
                                    f'surfel_sample_{axis}') for axis in (0, 1)))
    on_mesh = (lane_kind & _MESH) != 0

    area = to_device(mi.Float, placement.area[lane_of].astype(np.float32), 'surfel_area')

    # Device: one kernel for every lane.
    clips = [dr.zeros(mi.Vector3f, len(lane_of)) for _ in CLIP_ARRAYS]
    if meshes is not None:
        tables = edge_tables(meshes.vertices, meshes.faces, meshes.mesh_of_face)
        triangle = to_device(mi.UInt32, placement.triangle[lane_of].astype(np.uint32),
                             'surfel_triangle')
        position, normal, uv = _mesh_surface(meshes, tables, triangle, sample, lane_kind,
                                             on_mesh)
        clips = clip_vectors(tables, triangle, sample.x, sample.y, area, on_mesh)
    if not is_mesh.all():
        others = dr.reinterpret_array(mi.ShapePtr, dr.select(on_mesh, 0, shape_id))
        # Evaluated, not symbolic: a symbolic call traces every shape alive in the
        # process, and an instance or shape group of another scene has no
        # sample_position. Evaluated, it calls the shapes its lanes hold.
        with dr.scoped_set_flag(dr.JitFlag.SymbolicCalls, False):
            drawn = others.sample_position(0.0, sample, ~on_mesh)
        surface = (drawn.p, drawn.n, drawn.uv)
        if meshes is None:
            # Broadcast fields that come out of the call as constants, if any.
            position, normal, uv = (field + dr.zeros(type(field), len(lane_of))
                                    for field in surface)
        else:
            position, normal, uv = (dr.select(on_mesh, on, off) for on, off in
                                    zip((position, normal, uv), surface))
    twin = dr.arange(mi.UInt32, len(lane_of)) >= dr.opaque(mi.UInt32, surfels)
    return SurfelSamples(p=position, n=dr.select(twin, -normal, normal), n_geo=normal, uv=uv,
                         area=area, shape=shape_id, **dict(zip(CLIP_ARRAYS, clips)))


def _camera_rays(sensor, grid, frustum_scale):
    """Rays through a (w, h) grid over the sensor's frustum enlarged by frustum_scale."""
    w, h = grid
    idx = dr.arange(mi.UInt32, w * h)
    x, y = mi.Float(idx % w), mi.Float(idx // w)
    f = float(frustum_scale)
    pos = mi.Point2f(0.5 + ((x + 0.5) / w - 0.5) * f, 0.5 + ((y + 0.5) / h - 0.5) * f)
    ray, _ = sensor.sample_ray(0.0, 0.5, pos, mi.Point2f(0.5))
    dr.eval(ray)   # once, not again in every kernel of the march
    return ray


@dataclass
class _Pinhole:
    """The sensor as a pinhole: its film maps affinely onto the plane one unit along
    its axis, P(x, y) = corner + x u + y v (film coordinates x, y in [0, 1])."""
    origin: object   # mi.Point3f
    axis: object     # mi.Vector3f, unit
    corner: object   # mi.Vector3f
    u: object        # mi.Vector3f
    v: object        # mi.Vector3f

    @classmethod
    def of(cls, sensor):
        def ray_at(x, y):
            ray, _ = sensor.sample_ray(0.0, 0.5, mi.Point2f(x, y), mi.Point2f(0.5))
            return ray
        centre = ray_at(0.5, 0.5)
        axis = mi.Vector3f(centre.d)

        def on_plane(x, y):
            d = ray_at(x, y).d
            return d / dr.dot(d, axis)
        corner = on_plane(0.0, 0.0)
        return cls(origin=mi.Point3f(centre.o), axis=axis, corner=corner,
                   u=on_plane(1.0, 0.0) - corner, v=on_plane(0.0, 1.0) - corner)

    def ray_density(self, p, n, grid, frustum_scale):
        """Crossings per unit area at surface points p (normals n) of the rays of
        _camera_rays(grid, frustum_scale) (zero outside the enlarged frustum), and the
        |cosine| between the ray and the surface."""
        to_p = p - self.origin
        dist = dr.norm(to_p)
        depth = dr.dot(to_p, self.axis)
        q = to_p / depth - self.corner
        x = dr.dot(q, self.u) / dr.squared_norm(self.u)
        y = dr.dot(q, self.v) / dr.squared_norm(self.v)
        half = 0.5 * frustum_scale
        inside = (depth > 0) & (dr.abs(x - 0.5) <= half) & (dr.abs(y - 0.5) <= half)
        # A grid cell spans `cell` on the plane; along a ray meeting the plane at angle
        # alpha (cos alpha = depth / dist) that is a solid angle cell cos^3 alpha, an area
        # cell cos^3 alpha dist^2 across the ray at p, and that over |cos| on the surface.
        cell = dr.norm(dr.cross(self.u, self.v)) * frustum_scale ** 2 / (grid[0] * grid[1])
        cos = dr.abs(dr.dot(n, to_p)) / dist
        across = cell * (depth / dist) ** 3 * dr.square(dist)
        return dr.select(inside, cos / across, 0.0), cos


def _line_directions():
    """LINE_DIRECTIONS unit vectors spread evenly over the upper hemisphere (a Fibonacci
    spiral): a line crosses the same surfaces either way, so a hemisphere covers all."""
    i = np.arange(LINE_DIRECTIONS) + 0.5
    z = 1.0 - i / LINE_DIRECTIONS
    phi = i * np.pi * (3.0 - np.sqrt(5.0))
    r = np.sqrt(1.0 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def _line_rays(scene, per_axis, seed):
    """Bundles of parallel rays, one per direction of _line_directions, each the rays
    of a per_axis^2 grid across the scene's bounding sphere that cross the sphere,
    shifted by a random offset per bundle. Returns the rays, each ray's bundle and the
    grid's cell area: with the offset uniform, a bundle of direction d crosses a surface
    of normal n |n . d| / cell times per unit area in expectation, anywhere in the sphere."""
    bbox = scene.bbox()
    centre = np.array(bbox.center(), np.float64)
    radius = 0.5 * float(dr.norm(bbox.max - bbox.min)) * 1.01 + 1e-6
    step = 2.0 * radius / per_axis
    rng = np.random.default_rng(seed)
    grid = (np.arange(per_axis) + 0.5) * step - radius
    origins, directions, bundles = [], [], []
    for k, d in enumerate(_line_directions()):
        frame = mi.Frame3f(mi.Vector3f(*(float(c) for c in d)))
        s, t = np.array(frame.s).ravel(), np.array(frame.t).ravel()
        a, b = np.meshgrid(grid + (rng.random() - 0.5) * step, grid + (rng.random() - 0.5) * step)
        a, b = a.ravel(), b.ravel()
        crosses = a * a + b * b <= radius * radius
        a, b = a[crosses], b[crosses]
        origins.append(centre + a[:, None] * s + b[:, None] * t - 2.0 * radius * d)
        directions.append(np.broadcast_to(d, (len(a), 3)))
        bundles.append(np.full(len(a), k, np.uint32))
    o, d = np.concatenate(origins).T, np.concatenate(directions).T
    ray = mi.Ray3f(mi.Point3f(o.astype(np.float32)), mi.Vector3f(d.astype(np.float32)))
    bundle = mi.UInt32(np.concatenate(bundles))
    dr.eval(ray, bundle)
    return ray, bundle, step * step


def _nearest_line(n):
    """Per normal n: the bundle whose direction is nearest to +-n, and |cos| to it."""
    best, best_cos = dr.zeros(mi.UInt32, dr.width(n)), dr.zeros(mi.Float, dr.width(n))
    for k, d in enumerate(_line_directions()):
        cos = dr.abs(dr.dot(n, mi.Vector3f(*(float(c) for c in d))))
        nearer = cos > best_cos
        best, best_cos = dr.select(nearer, k, best), dr.select(nearer, cos, best_cos)
    return best, best_cos


def _march(scene, ray, bundle, keep, visit=None):
    """Follows each ray through at most MAX_LAYERS surfaces in one symbolic loop (traced
    and compiled once, whatever the depth: a Python loop over layers traced the scene's
    intersection anew per layer, 40-60 ms each on an instanced scene, on any device).
    At each surface crossed, keep(p, n, bundle) says whether the crossing stays and the
    area it stands for; visit(si, area, slot, kept) sees the kept ones, slot counting the
    ray's kept crossings so far. Returns each ray's count of kept crossings."""
    width = dr.width(ray.o)

    def body(ray, count, layer, active):
        si = scene.ray_intersect(ray, active)
        hit = active & si.is_valid()
        kept, area = keep(si.p, si.n, bundle)
        kept &= hit & ~see_through_flags(si.bsdf().flags())
        if visit is not None:
            visit(si, area, count, kept)
        return (si.spawn_ray(ray.d), count + dr.select(kept, 1, 0), layer + 1,
                hit & (layer + 1 < MAX_LAYERS))

    _, count, _, _ = dr.while_loop(
        state=(mi.Ray3f(ray), dr.zeros(mi.UInt32, width), dr.zeros(mi.UInt32, width),
               dr.full(mi.Bool, True, width)),
        cond=lambda ray, count, layer, active: active, body=body,
        labels=('ray', 'count', 'layer', 'active'), label='mi_pcb.surfel_march')
    return count


def _march_into(scene, ray, bundle, keep, offset, limit, size):
    """One march writing ray i's first `limit` kept crossings at offset[i], offset[i] + 1,
    ... of `size`-long arrays [p, n, uv, area, shape id, bundle]. Returns them and each
    ray's count of kept crossings (all of them, also past `limit`)."""
    out = [dr.zeros(mi.Point3f, size), dr.zeros(mi.Normal3f, size), dr.zeros(mi.Point2f, size),
           dr.zeros(mi.Float, size), dr.zeros(mi.UInt32, size), dr.zeros(mi.UInt32, size)]
    dr.eval(out)

    def visit(si, area, slot, kept):
        fields = (si.p, si.n, si.uv, area, dr.reinterpret_array(mi.UInt32, si.shape), bundle)
        for target, value in zip(out, fields):
            dr.scatter(target, value, offset + slot, kept & (slot < limit))
    count = _march(scene, ray, bundle, keep, visit)
    dr.eval(out, count)
    return out, count


def _crossings(scene, ray, bundle, keep):
    """Surfels where the rays cross surfaces (at most MAX_LAYERS per ray): keep(p, n,
    bundle) says which crossings stay and the area each stands for. Returns [p, n, uv,
    area, shape id, bundle] of the kept crossings (ray by ray, front to back), or None."""
    # One march into CROSSING_SLOTS slots, an equal share per ray; where a ray kept more
    # than its share, a second march writes every ray's at its exact offset (an
    # exclusive prefix sum of the counts). Either way deterministic.
    width = dr.width(ray.o)
    share = max(1, min(MAX_LAYERS, CROSSING_SLOTS // width))
    out, count = _march_into(scene, ray, bundle, keep, dr.arange(mi.UInt32, width) * share,
                             share, width * share)
    if int(dr.max(count)[0]) > share:
        rays = dr.compress(count > 0)   # only the rays that keep something march again
        ray, bundle, count = (dr.gather(type(v), v, rays) for v in (ray, bundle, count))
        out, _ = _march_into(scene, ray, bundle, keep, dr.prefix_sum(count), MAX_LAYERS,
                             int(dr.sum(count)[0]))
        return out
    slot = dr.arange(mi.UInt32, width * share)
    of_ray = slot // share
    filled = dr.compress(slot - of_ray * share < dr.gather(mi.UInt32, count, of_ray))
    if dr.width(filled) == 0:
        return None
    return [dr.gather(type(v), v, filled) for v in out]


def _line_wins(p, n, pinhole, grid, frustum_scale, line_cell):
    """Which of two lattices places surfels at p: the lines' where their largest spacing
    is the smaller one, else the camera's. The camera's rays cross a surface at spacing
    1 / sqrt(rho_across) across and that over |cos| along the view (rho = rho_across |cos|
    crossings per unit area); the nearest bundle's lattice is nearly square, of
    density cos_line / line_cell. So the lines win where rho |cos| < cos_line / line_cell."""
    rho, cos = pinhole.ray_density(p, n, grid, frustum_scale)
    bundle, cos_line = _nearest_line(n)
    return rho * cos < cos_line / line_cell, rho, bundle, cos_line


def _camera_mode_surfels(scene, sensor, pinhole, grid, frustum_scale, line_rays,
                         line_cell=None):
    """The kept crossings of the camera's grid and of the line bundles, with areas
    ([p, n, uv, area, shape id, bundle] or None; bundle CAMERA for the camera's), in one
    march of both kinds of rays. The lines win against a lattice of cell line_cell
    (default: their own grid's)."""
    ray, bundle_of_ray, cell = line_rays
    line_cell = cell if line_cell is None else line_cell
    # Opaque: a new scene's grid and cells reuse the compiled march.
    grid_size = (dr.opaque(mi.Float, grid[0]), dr.opaque(mi.Float, grid[1]))
    scale, cell, line_cell = (dr.opaque(mi.Float, v) for v in (frustum_scale, cell, line_cell))

    def keep(p, n, bundle):
        lines_win, rho, nearest, cos_line = _line_wins(p, n, pinhole, grid_size, scale,
                                                       line_cell)
        camera = bundle == CAMERA
        return (dr.select(camera, ~lines_win, lines_win & (bundle == nearest)),
                dr.select(camera, 1.0 / rho, cell / cos_line))
    camera_ray = _camera_rays(sensor, grid, frustum_scale)
    both = mi.Ray3f(concat([camera_ray.o, ray.o]), concat([camera_ray.d, ray.d]))
    bundle = concat([dr.full(mi.UInt32, CAMERA, dr.width(camera_ray.o)), bundle_of_ray])
    return _crossings(scene, both, bundle, keep)


def _from_camera(crossings):
    """How many of the crossings came from the camera's rays and how many from the lines."""
    if crossings is None:
        return 0, 0
    camera = int(dr.count(crossings[5] == CAMERA)[0])
    return camera, dr.width(crossings[5]) - camera


def sample_camera(scene, count, frustum_scale, seed=0):
    """Surfels where rays through the enlarged frustum or bundles of parallel lines in
    every direction cross a surface (``camera`` mode).

    Why the lines: the frustum's rays alone cross a surface |cos| times as often as one
    facing the camera, and a surfel at a grazing hit stood as a round disc for a long
    thin strip, leaving gaps beside it (the tall box's top, at eye height, got one row
    of surfels: 20 % of the Cornell box's indirect light went through such gaps); and
    surfaces outside the frustum got none (a camera inside a closed cube saw a fifth of
    the furnace's light). Each surface point takes the surfels of one lattice only (two
    overlaid lattices would clump and leave gaps): the camera's where its spacing is the
    finer (near, facing surfaces: detail where the image looks), else the lattice of the
    bundle nearest to its normal (nearly square wherever it lies). A crossing stands
    for 1 / (its lattice's crossings per unit area): exact in expectation.
    """
    sensors = scene.sensors()
    if not sensors:
        raise ValueError("mi_pcb: surfel_mode='camera' needs a sensor in the scene")
    sensor = sensors[0]
    width, height = sensor.film().crop_size()
    pinhole = _Pinhole.of(sensor)

    # Pilot pass: the lines get the density the camera's rays have across at their
    # median hit; then both grids are scaled (keeping which lattice wins where) to `count`.
    pilot = (PILOT_RAYS, max(1, round(PILOT_RAYS * height / width)))
    pilot_lines = _line_rays(scene, PILOT_LINES, seed)
    median = _crossings(scene, _camera_rays(sensor, pilot, frustum_scale),
                        dr.zeros(mi.UInt32, pilot[0] * pilot[1]),
                        lambda p, n, _: (dr.full(mi.Bool, True, dr.width(p)),
                                           dr.ones(mi.Float, dr.width(p))))
    line_cell = pilot_lines[2]
    if median is not None:
        rho, cos = pinhole.ray_density(median[0], median[1], pilot, frustum_scale)
        line_cell = 1.0 / float(np.median((rho / dr.maximum(cos, 1e-6)).numpy()))
    camera, lines = _from_camera(_camera_mode_surfels(scene, sensor, pinhole, pilot,
                                                      frustum_scale, pilot_lines, line_cell))
    # The pilot's line rays are spaced at their own cell, the lattice they stand for at
    # line_cell.
    expected = camera + lines * pilot_lines[2] / line_cell
    if expected == 0:
        raise ValueError("mi_pcb: surfel_mode='camera' found no surface in the scene")
    scale = count / expected
    grid = (max(1, round(pilot[0] * scale ** 0.5)), max(1, round(pilot[1] * scale ** 0.5)))
    line_cell *= (pilot[0] * pilot[1]) / (grid[0] * grid[1])
    bbox = scene.bbox()
    diameter = float(dr.norm(bbox.max - bbox.min)) * 1.01 + 2e-6
    per_axis = max(2, int(np.ceil(diameter / line_cell ** 0.5)))
    p, n, uv, area, shape, _ = _camera_mode_surfels(scene, sensor, pinhole, grid, frustum_scale,
                                                    _line_rays(scene, per_axis, seed))
    # Camera-mode surfels come from ray hits: they carry no mesh edges to stop at.
    s = SurfelSamples(p=p, n=n, n_geo=n, uv=uv, area=area, shape=shape,
                      **{name: dr.zeros(mi.Vector3f, dr.width(area)) for name in CLIP_ARRAYS})
    return _with_back_twins(s)


def surfel_count(scene, surfels):
    """The surfels a bake of `scene` places: `surfels`, or where that is 0 (the
    default) the count chosen from the number of the scene's shapes
    (:func:`~mi_pcb.parameters.auto_surfel_count`)."""
    return surfels or auto_surfel_count(len(scene.shapes()))


def sample_surfels(scene, settings):
    """Surfels of `scene` by settings.surfel_mode (None where the scene has no area)."""
    count = surfel_count(scene, settings.surfels)
    if settings.surfel_mode == 'area':
        s = sample_area(scene, count)
    else:
        s = sample_camera(scene, count, settings.frustum_scale, settings.seed)
    if s is not None:
        # Every field in one kernel: each gather of a field left unevaluated traced its
        # whole computation again (the edge clips: nine kernels, one per component).
        dr.eval(*(getattr(s, field.name) for field in dataclasses.fields(s)))
    return s
