"""The surfels' recorded gather, split over several lanes a point where lanes are few.

The bounces gather once at every surfel and record what each raster pixel sees
(:func:`~mi_pcb.gather.gather` with ``record``). A cloud of 20 000 surfels gives a GPU
20 000 lanes, a small part of what it keeps in flight, each walking thousands of loop
steps: the gather's time is then one lane's latency, not the work. Here each point's
raster is cut into bands of rows, one lane a band (:class:`~mi_pcb.gather.RasterRows`):
a lane splats and resolves only its rows, and skips the nodes whose bounding sphere
misses them. The bands write disjoint pixels of one record, the same record an unsplit
gather makes (test_banded_record holds them together), which
:func:`~mi_pcb.gather.regather` then integrates.
"""

from dataclasses import dataclass

import drjit as dr
import mitsuba as mi

from .gather import RasterRows, gather

#: Lanes a GPU keeps in flight, about: an H100 holds 132 x 2048 threads resident. Bands are
#: added until the surfels' lanes reach this many (a CPU's few SIMD lanes are full
#: already: it gets one band).
GPU_LANES = 1 << 18


@dataclass
class Record:
    """What each raster pixel of each point saw (``lane * pixel count + q``), as
    :func:`~mi_pcb.gather.regather` takes it."""
    elements: object   # mi.UInt32
    tints: object      # mi.Color3f, or None (no mirrors or glass followed)
    arrivals: object   # mi.Vector3f, or None


def band_count(points, raster_res):
    """Bands of raster rows a point for a recorded gather at `points` points: enough for
    GPU_LANES lanes under a CUDA variant (at most one row a band), else 1."""
    if not mi.variant().startswith('cuda') or points <= 0:
        return 1
    return max(1, min(raster_res, -(-GPU_LANES // points)))


def record_gather(cloud, p, n, settings, rotation, mirror_tint=None, glass_ior=None,
                  bands=None):
    """The :class:`Record` of a gather at points p with normals n (as
    :func:`~mi_pcb.gather.gather` with ``record``, this `rotation` and these mirrors and
    glass), made by `bands` lanes a point (default: :func:`band_count`)."""
    width = dr.width(p)
    bands = band_count(width, settings.raster_res) if bands is None else bands
    if bands == 1:
        result = gather(cloud, p, n, settings, record=True, rotation=rotation,
                        mirror_tint=mirror_tint, glass_ior=glass_ior)
        return Record(result.elements, result.tints, result.arrivals)
    # Lane = point x bands + band; band b holds rows [b res / bands, (b + 1) res / bands).
    lane = dr.arange(mi.UInt32, width * bands)
    point, band = lane // bands, mi.Int32(lane % bands)
    res = settings.raster_res
    rows = RasterRows(first=band * res // bands, end=(band + 1) * res // bands,
                      slot=point, slots=width)
    result = gather(cloud, dr.gather(mi.Point3f, p, point), dr.gather(mi.Vector3f, n, point),
                    settings, record=True,
                    rotation=None if rotation is None else dr.gather(mi.Float, rotation, point),
                    mirror_tint=mirror_tint, glass_ior=glass_ior, rows=rows)
    return Record(result.elements, result.tints, result.arrivals)
