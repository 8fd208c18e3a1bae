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
