"""Mesh shapes made in Python for tests."""

import mitsuba as mi
import numpy as np


def triangle_mesh(vertices, faces):
    """A mesh shape of the given triangles."""
    mesh = mi.Mesh('mesh', len(vertices), len(faces))
    params = mi.traverse(mesh)
    params['vertex_positions'] = np.ravel(np.asarray(vertices, np.float32))
    params['faces'] = np.ravel(np.asarray(faces, np.uint32))
    params.update()
    return mesh


def quad_mesh(x0, x1, y0, y1, z):
    """A mesh quad over [x0, x1] x [y0, y1] at height z, facing +z."""
    return triangle_mesh([[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]],
                         [[0, 1, 2], [0, 2, 3]])
