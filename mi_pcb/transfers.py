"""Copies between host (numpy) and device (Dr.Jit) of the point cloud's arrays.

Every copy of a bake goes through :func:`to_host` or :func:`to_device`, which name the
array: inside :func:`counted` they are tallied, so that a test can check that a bake
copies each array across once (surfels down for the octree build, the octree up, the
rest made and kept on the device).
"""

import collections
import contextlib

import numpy as np

_tally = None


@contextlib.contextmanager
def counted():
    """Tallies the copies made inside the block: yields a Counter of
    (direction, name) -> copies, direction 'down' (to the host) or 'up'."""
    global _tally
    outer, _tally = _tally, collections.Counter()
    try:
        yield _tally
    finally:
        _tally = outer


def _count(direction, name):
    if _tally is not None:
        _tally[direction, name] += 1


def to_host(array, name):
    """numpy copy of a Dr.Jit array: (N, k) float32 of a k-vector array (component-major
    on the device), (N,) of a scalar one, in the array's own dtype."""
    _count('down', name)
    host = np.asarray(array.numpy())
    return np.ascontiguousarray(host.T) if host.ndim == 2 else host


def _aligned(values):
    """A 64-byte aligned copy of a contiguous array. Dr.Jit reads numpy memory in place,
    and a kernel's code (so its cache key) records whether its inputs are aligned: an
    input that happened to lie elsewhere compiled the kernel anew."""
    storage = np.empty(values.nbytes + 64, np.uint8)
    offset = -storage.ctypes.data % 64
    aligned = storage[offset:offset + values.nbytes].view(values.dtype).reshape(values.shape)
    aligned[...] = values
    return aligned


def to_device(array_type, host, name):
    """Device copy (`array_type`, e.g. mi.Point3f) of a host array: (N, k) rows of a
    k-vector, or (N,), of the dtype `array_type` holds."""
    _count('up', name)
    host = np.asarray(host)
    return array_type(_aligned(np.ascontiguousarray(host.T if host.ndim == 2 else host)))
