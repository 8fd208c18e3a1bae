"""Checks of a point cloud file's arrays before they are used: every fault is named with
the file, so a truncated, mismatched or corrupted file never renders silently wrong."""

import numpy as np

from .edge_clips import CLIP_ARRAYS

#: Shape of each array: 'N' surfels, 'M' nodes.
SHAPES = {'positions': ('N', 3), 'normals': ('N', 3), 'radii': ('N',), 'albedo': ('N', 3),
          'emission': ('N', 3), 'radiance': ('N', 3), 'mirror': ('N', 3), 'caustic': ('N', 3),
          'ior': ('N',), **{name: ('N', 3) for name in CLIP_ARRAYS},
          'octree_order': ('N',), 'octree_start': ('M',), 'octree_count': ('M',),
          'octree_skip': ('M',), 'octree_parent': ('M',), 'octree_depth': ('M',),
          'octree_is_leaf': ('M',), 'octree_bbox_min': ('M', 3), 'octree_bbox_max': ('M', 3),
          'octree_area': ('M',), 'octree_radius_max': ('M',), 'octree_normal': ('M', 3),
          'octree_cone_angle': ('M',), 'octree_sh_area': ('M', 9),
          'octree_sh_power': ('M', 3, 9)}


def check_cloud_arrays(path, arrays):
    """Raises ValueError naming `path` and the first fault of `arrays` (name -> array)."""
    def fail(what):
        raise ValueError(f"mi_pcb: point cloud file '{path}' {what}")

    for name in SHAPES:
        if name not in arrays:
            fail(f"has no array '{name}'")
    sizes = {'N': len(arrays['radii']), 'M': len(arrays['octree_start'])}
    # Every array has its expected shape.
    for name, shape in SHAPES.items():
        expected = tuple(sizes.get(d, d) for d in shape)
        if arrays[name].shape != expected:
            fail(f"has array '{name}' of shape {arrays[name].shape}, expected {expected} "
                 f"({sizes['N']} surfels, {sizes['M']} nodes)")
    # Values a render would turn into NaN or light out of nothing.
    for name, array in arrays.items():
        if array.dtype.kind == 'f' and not np.all(np.isfinite(array)):
            fail(f"has non-finite values (NaN or Inf) in '{name}'")
    if np.any(arrays['radii'] < 0) or np.any(arrays['radiance'] < 0) \
            or np.any(arrays['albedo'] < 0) or np.any(arrays['emission'] < 0):
        fail('has negative radii, albedo, emission or radiance')
    # The depth-first node order with skip indices that every traversal relies on.
    n, m = sizes['N'], sizes['M']
    start, count, skip = (arrays[f'octree_{k}'].astype(np.int64)
                          for k in ('start', 'count', 'skip'))
    leaf = arrays['octree_is_leaf'].astype(bool)
    nodes = np.arange(m)
    if m == 0 or start[0] != 0 or count[0] != n or skip[0] != m:
        fail('has an octree whose root does not hold every surfel')
    # (A node is a leaf exactly where its skip is the next node: the traversals read it so.)
    if np.any(skip <= nodes) or np.any(skip > m) or np.any(leaf != (skip == nodes + 1)):
        fail('has a corrupted octree: a skip index does not lie past its node')
    if np.any(start < 0) or np.any(count < 0) or np.any(start + count > n):
        fail('has a corrupted octree: a node holds surfels outside the cloud')
    if count[leaf].sum() != n:
        fail('has a corrupted octree: its leaves do not hold every surfel once')
