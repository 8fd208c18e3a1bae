"""Scenes that tests, benchmarks and demos share."""

import drjit as dr
import mitsuba as mi
import numpy as np


def cornell_box(resolution, rfilter=None):
    """``mi.cornell_box()`` at resolution x resolution, loaded; `rfilter` names another
    pixel filter (``'box'``: the one OIDN needs)."""
    d = mi.cornell_box()
    d['sensor']['film']['width'] = d['sensor']['film']['height'] = resolution
    if rfilter is not None:
        d['sensor']['film']['rfilter'] = {'type': rfilter}
    return mi.load_dict(d)


def icosphere(level):
    """Unit-sphere vertices (V, 3) and faces (F, 3) of an icosahedron subdivided `level`
    times, faces wound outwards."""
    t = (1 + 5 ** 0.5) / 2
    v = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t),
         (0, 1, -t), (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    f = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4),
         (11, 10, 2), (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8),
         (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    vertices = [np.array(p, float) / np.linalg.norm(p) for p in v]
    faces = f
    for _ in range(level):
        cache, new_faces = {}, []

        def mid(a, b):
            key = (min(a, b), max(a, b))
            if key not in cache:
                m = vertices[a] + vertices[b]
                vertices.append(m / np.linalg.norm(m))
                cache[key] = len(vertices) - 1
            return cache[key]
        for a, b, c in faces:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            new_faces += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        faces = new_faces
    return np.array(vertices), np.array(faces)


def icosphere_shell(bsdf, radius=2.0, subdivisions=3, emitter=None):
    """A closed icosphere mesh of `radius` about the origin, wound inwards (its normals
    face the centre), of `bsdf` and `emitter` (dicts or None): a furnace of triangles.
    Any closed enclosure of albedo rho emitting Le uniformly holds radiance
    Le / (1 - rho) inside, whatever its shape."""
    vertices, faces = icosphere(subdivisions)
    faces = faces[:, ::-1]
    props = mi.Properties()
    props['bsdf'] = mi.load_dict(bsdf)
    if emitter is not None:
        props['emitter'] = mi.load_dict(emitter)
    mesh = mi.Mesh('icosphere_shell', len(vertices), len(faces), props)
    params = mi.traverse(mesh)
    params['vertex_positions'] = dr.ravel(mi.Point3f((vertices * radius).T.astype(np.float32)))
    params['faces'] = dr.ravel(mi.Vector3u(faces.T.astype(np.uint32)))
    params.update()
    return mesh
