"""Which mesh edges stop discs (mi_pcb.edge_clips): open, creased and folded edges, by
brute force on meshes small enough to list their edges by hand."""

import numpy as np

import mitsuba as mi

from mi_pcb.edge_clips import (CREASE_COS, clip_vectors, edge_clips, edge_tables, min_distance,
                               open_edges)


def quad(z=0.0):
    """A unit square in the plane z of two triangles sharing the diagonal (0, 2)."""
    vertices = np.array([[0, 0, z], [1, 0, z], [1, 1, z], [0, 1, z]], np.float64)
    return vertices, np.array([[0, 1, 2], [0, 2, 3]])


def diagonal_open(vertices, faces):
    is_open, _ = open_edges(vertices, faces, np.zeros(len(faces), np.int64))
    # Triangle 0's edge opposite corner 1 is (2, 0), the diagonal.
    return bool(is_open[0, 1]), int(is_open.sum())


def test01_a_flat_quad_continues_across_its_diagonal():
    assert diagonal_open(*quad()) == (False, 4)           # only the four sides are open


def test02_split_vertices_weld_by_position_and_sign_of_zero():
    vertices, faces = quad()
    # The second triangle with its own copies of the diagonal's ends, one at -0.0.
    vertices = np.concatenate([vertices, [[-0.0, 0.0, 0.0], [1, 1, 0]]])
    faces = np.array([[0, 1, 2], [4, 5, 3]])
    assert diagonal_open(vertices, faces) == (False, 4)


def test03_a_fold_is_open_by_its_signed_angle():
    # The second triangle turned about the diagonal by an angle: at 10 degrees the two
    # continue (cos 0.98 >= CREASE_COS); folded back to 170 degrees (a fin, its normals
    # 10 degrees apart but facing away from each other) the diagonal is open, as at 90.
    axis = np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0)
    for angle, is_open in ((10, False), (90, True), (170, True)):
        a = np.radians(angle)
        corner = np.array([0.0, 1.0, 0.0])        # turned about the diagonal through 0
        along = np.dot(corner, axis) * axis
        turned = along + np.cos(a) * (corner - along) + np.sin(a) * np.cross(axis, corner)
        vertices, faces = quad()
        vertices[3] = turned
        assert np.cos(a) < CREASE_COS or not is_open
        assert diagonal_open(vertices, faces)[0] == is_open, angle


def test04_a_triangle_of_no_area_joins_nothing():
    # A sliver of no area on the diagonal (a T-junction's mend) makes it an edge of
    # three triangles; left out, the quad's halves still continue across it.
    vertices, faces = quad()
    vertices = np.concatenate([vertices, [[0.5, 0.5, 0.0]]])
    faces = np.array([[0, 1, 2], [0, 2, 3], [0, 4, 2]])
    assert diagonal_open(vertices, faces)[0] is False


def test05_clips_lie_on_the_edges_a_disc_reaches():
    # A strip 1 x 0.07 under one row of surfels (cells 0.05 long): each is clipped at both
    # long sides, 0.035 away (v / |v|^2 of length 1 / 0.035), the one at the end by the
    # end 0.025 away too, the middle one by an end 0.5 away (beyond any rim's reach).
    vertices = np.array([[0, 0, 0], [1, 0, 0], [1, 0.07, 0], [0, 0.07, 0]], np.float64)
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    triangle = np.array([0, 0])
    points = np.array([[0.975, 0.035, 0.0], [0.5, 0.035, 0.0]])
    corners = vertices[faces[triangle]]
    b = np.array([np.linalg.lstsq(np.stack([c[1] - c[0], c[2] - c[0]], axis=1), q - c[0],
                                  rcond=None)[0] for c, q in zip(corners, points)])
    area = np.full(2, 0.05 * 0.07)
    clips = edge_clips(vertices, faces, np.zeros(2, np.int64), triangle, b[:, 0], b[:, 1], area)
    lengths = np.sort(np.linalg.norm(clips, axis=2), axis=1)
    assert 0.025 >= min_distance() * np.sqrt(area[0] / np.pi)   # the end is near enough
    assert np.allclose(lengths[0], [1 / 0.035, 1 / 0.035, 1 / 0.025], rtol=1e-5)
    assert np.allclose(lengths[1], [1 / 0.5, 1 / 0.035, 1 / 0.035], rtol=1e-5)


def bumpy_mesh(rng):
    """A 6x6 grid of quads with random heights (folds beyond CREASE_COS among them), a
    fin standing on one row, and a triangle of no area: every kind of edge."""
    cells = 6
    i, j = np.meshgrid(np.arange(cells + 1), np.arange(cells + 1), indexing='ij')
    heights = rng.uniform(0.0, 0.12, i.shape)
    vertices = np.stack([i.ravel() / cells, j.ravel() / cells, heights.ravel()], axis=1)
    at = lambda a, b: a * (cells + 1) + b
    faces = [(at(a, b), at(a + 1, b), at(a + 1, b + 1)) for a in range(cells)
             for b in range(cells)] + [(at(a, b), at(a + 1, b + 1), at(a, b + 1))
                                       for a in range(cells) for b in range(cells)]
    fin = len(vertices)
    vertices = np.concatenate([vertices, [[0, 0.5, 0.1], [1, 0.5, 0.1], [1, 0.5, 0.4],
                                          [0.5, 0.5, 0.1]]])
    faces += [(fin, fin + 1, fin + 2), (fin, fin + 3, fin + 1)]
    return vertices.astype(np.float32), np.array(faces, np.int64)


def test06_the_device_kernel_agrees_with_its_host_twin(variants_ad_rgb):
    # clip_vectors (one kernel, float64) against edge_clips (numpy, float64) at random
    # points and areas of the strip of test05 and of a bumpy mesh: the same lines, so the
    # same vectors to float32's rounding of each (2^-24 of the vector's length a component;
    # the float64 sums of either, in their own order, add under 1e-12 of it): within 1e-6.
    rng = np.random.default_rng(5)
    strip = (np.array([[0, 0, 0], [1, 0, 0], [1, 0.07, 0], [0, 0.07, 0]], np.float32),
             np.array([[0, 1, 2], [0, 2, 3]]))
    for vertices, faces in (strip, bumpy_mesh(rng)):
        count = 4000
        mesh_of_face = np.zeros(len(faces), np.int64)
        triangle = rng.integers(0, len(faces), count)
        b1, b2 = rng.uniform(0, 1, (2, count))
        b1, b2 = np.where(b1 + b2 > 1, 1 - b1, b1), np.where(b1 + b2 > 1, 1 - b2, b2)
        b1, b2 = b1.astype(np.float32), b2.astype(np.float32)
        area = rng.uniform(1e-4, 1e-2, count).astype(np.float32)
        expected = edge_clips(vertices.astype(np.float64), faces, mesh_of_face, triangle,
                              b1.astype(np.float64), b2.astype(np.float64),
                              area.astype(np.float64))
        tables = edge_tables(vertices, faces, mesh_of_face)
        clips = clip_vectors(tables, mi.UInt32(triangle.astype(np.uint32)), mi.Float(b1),
                             mi.Float(b2), mi.Float(area))
        got = np.stack([clip.numpy().T for clip in clips], axis=1)
        assert (expected != 0).any(axis=2).sum() > count // 4      # edges do clip
        assert np.array_equal((got != 0).any(axis=2), (expected != 0).any(axis=2))
        error = np.linalg.norm(got - expected, axis=2)
        assert np.all(error <= 1e-6 * np.linalg.norm(expected, axis=2)), error.max()
