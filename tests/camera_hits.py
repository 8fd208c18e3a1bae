"""Gather points where camera rays first hit a scene."""

import drjit as dr
import mitsuba as mi
import numpy as np


def camera_hits(scene, count, seed=0):
    """The surface interactions (evaluated, mi.SurfaceInteraction3f) where `count` camera
    rays through uniformly random film positions first hit `scene`, misses left out."""
    rng = np.random.default_rng(seed)
    u = mi.Point2f(*rng.random((2, count)).astype(np.float32))
    ray, _ = scene.sensors()[0].sample_ray(0.0, 0.5, u, mi.Point2f(0.5))
    si = scene.ray_intersect(ray)
    hits = np.flatnonzero(si.is_valid().numpy()).astype(np.uint32)
    si = dr.gather(mi.SurfaceInteraction3f, si, mi.UInt32(hits))
    dr.eval(si.p, si.sh_frame.n)
    return si
