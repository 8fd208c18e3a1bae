"""A closed furnace of triangles for the tests: an icosphere wound inwards.

Any closed enclosure of albedo rho that emits Le uniformly holds radiance
Le / (1 - rho) inside (Le sum_{k < d} rho^k after d bounces), whatever its shape: the
furnace's closed forms hold for this mesh exactly. A mesh rather than Mitsuba's analytic
sphere, whose rays leaving its surface meet it again on the CUDA backend (path at
max_depth 2 gives 1.528 for 1.5 there on an H100; mitsuba-renderer/mitsuba3 issue 1236),
so that the tests measure pcb on both backends; the cube furnace (also a mesh) passed
there.
"""

import drjit as dr
import mitsuba as mi
import numpy as np


def _icosphere(subdivisions):
    """Unit-sphere vertices and faces of a subdivided icosahedron, faces wound inwards."""
    golden = (1 + 5 ** 0.5) / 2
    vertices = [np.array(v, float) for v in (
        [-1, golden, 0], [1, golden, 0], [-1, -golden, 0], [1, -golden, 0], [0, -1, golden],
        [0, 1, golden], [0, -1, -golden], [0, 1, -golden], [golden, 0, -1], [golden, 0, 1],
        [-golden, 0, -1], [-golden, 0, 1])]
    vertices = [v / np.linalg.norm(v) for v in vertices]
    faces = [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
             [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
             [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]]
    for _ in range(subdivisions):
        midpoints, finer = {}, []

        def midpoint(a, b):
            edge = (min(a, b), max(a, b))
            if edge not in midpoints:
                m = vertices[a] + vertices[b]
                vertices.append(m / np.linalg.norm(m))
                midpoints[edge] = len(vertices) - 1
            return midpoints[edge]
        for a, b, c in faces:
            ab, bc, ca = midpoint(a, b), midpoint(b, c), midpoint(c, a)
            finer += [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
        faces = finer
    return np.array(vertices), np.array(faces)[:, ::-1]


def furnace(bsdf, radius=2.0, subdivisions=3, resolution=16):
    """A scene: a camera at the centre of a closed icosphere of `bsdf` (a dict) emitting
    radiance 1 inwards."""
    vertices, faces = _icosphere(subdivisions)
    props = mi.Properties()
    props['bsdf'] = mi.load_dict(bsdf)
    props['emitter'] = mi.load_dict({'type': 'area', 'radiance': 1.0})
    mesh = mi.Mesh('furnace', len(vertices), len(faces), props)
    params = mi.traverse(mesh)
    params['vertex_positions'] = dr.ravel(mi.Point3f((vertices * radius).T.astype(np.float32)))
    params['faces'] = dr.ravel(mi.Vector3u(faces.T.astype(np.uint32)))
    params.update()
    return mi.load_dict({
        'type': 'scene', 'enclosure': mesh,
        'sensor': {'type': 'perspective', 'fov': 90,
                   'film': {'type': 'hdrfilm', 'width': resolution, 'height': resolution}}})
