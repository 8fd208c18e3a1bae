"""The gather raster: a Nusselt-analog grid over the hemisphere above a shading point.

A direction w = (x, y, z) of the local frame (z = normal) maps to the point (x, y) of
the unit disc; the grid covers [-1, 1]^2 with res x res pixels. Its key property:
``cos(theta) dw = dx dy``, so a pixel's cosine-weighted solid angle is exactly the area
of the pixel inside the unit disc. Both weights are precomputed on the host in float64
with exact inner integrals:

* cosine:       int_pixel cos dw = int_x [min(y1, c) - max(y0, -c)]_+ dx
* solid angle:  int_pixel dw     = int_x [asin(min(y1, c)/c) - asin(max(y0, -c)/c)]_+ dx,

with c = sqrt(1 - x^2), the outer integrals by tanh-sinh quadrature between the kinks. A
pixel's direction is its cosine-weighted centroid lifted onto the hemisphere (a turned
gather samples a jittered point of the pixel instead: ``mi_pcb.gather.pixel_sample``).
"""

from dataclasses import dataclass

import numpy as np

from .parameters import parameter

# Tanh-sinh (double exponential) nodes on [-1, 1]: exponential convergence even with
# the square-root endpoint singularities of these integrands.
_TAU = np.linspace(-3.5, 3.5, 141)
_NODES = np.tanh(0.5 * np.pi * np.sinh(_TAU))
_WEIGHTS = (_TAU[1] - _TAU[0]) * 0.5 * np.pi * np.cosh(_TAU) \
    / np.cosh(0.5 * np.pi * np.sinh(_TAU)) ** 2


def _integrate(f, a, b, breaks):
    """int_a^b f(x) dx by tanh-sinh quadrature on each piece between break points."""
    points = np.unique(np.clip(np.concatenate([[a, b], breaks]), a, b))
    total = 0.0
    for lo, hi in zip(points[:-1], points[1:]):
        if hi <= lo:
            continue
        x = 0.5 * (hi - lo) * _NODES + 0.5 * (hi + lo)
        total += 0.5 * (hi - lo) * np.sum(_WEIGHTS * f(x))
    return total


def _pixel_integrals(x0, x1, y0, y1):
    """(cosine weight, solid angle, x-moment, y-moment) of one pixel, in float64."""
    # Kinks of the integrands: where the circle crosses y0 or y1, and the disc's edge.
    breaks = [np.sqrt(max(0.0, 1 - y * y)) * s for y in (y0, y1) for s in (-1, 1)]
    breaks += [-1.0, 1.0]

    def span(x):
        c = np.sqrt(np.maximum(0.0, 1 - x * x))
        return c, np.minimum(y1, c), np.maximum(y0, -c)

    def cos_weight(x):
        c, hi, lo = span(x)
        return np.maximum(0.0, hi - lo)

    def solid_angle(x):
        c, hi, lo = span(x)
        safe = np.maximum(c, 1e-300)
        value = np.arcsin(np.clip(hi / safe, -1, 1)) - np.arcsin(np.clip(lo / safe, -1, 1))
        return np.where(hi > lo, value, 0.0)

    def x_moment(x):
        return x * cos_weight(x)

    def y_moment(x):
        c, hi, lo = span(x)
        return np.where(hi > lo, 0.5 * (hi * hi - lo * lo), 0.0)

    lo_x, hi_x = max(x0, -1.0), min(x1, 1.0)
    if hi_x <= lo_x:
        return 0.0, 0.0, 0.0, 0.0
    return tuple(_integrate(f, lo_x, hi_x, np.array(breaks))
                 for f in (cos_weight, solid_angle, x_moment, y_moment))


@dataclass
class Raster:
    """Pixel tables of a res x res gather raster (host arrays, row-major k = i * res + j,
    i along local x, j along local y)."""
    res: int
    cos_weight: np.ndarray    # (res^2,) float64: int cos dw over the pixel (sum: pi)
    solid_angle: np.ndarray   # (res^2,) float64: int dw over the pixel (sum: 2 pi)
    direction: np.ndarray     # (res^2, 3) float64: unit local direction of the pixel
    pixels: np.ndarray        # (K,) int: pixels with non-zero weight, in order

    @property
    def size(self):
        return self.res * self.res


def check_raster_res(res):
    """Raises ValueError naming 'raster_res' unless the parameter table accepts it."""
    parameter('pcb', 'raster_res').check(res)


def make_raster(res):
    """Builds the raster tables for `res` pixels per axis (res >= 2)."""
    check_raster_res(res)
    edges = np.linspace(-1.0, 1.0, res + 1)
    cos_w = np.zeros(res * res)
    omega = np.zeros(res * res)
    direction = np.zeros((res * res, 3))
    for i in range(res):
        for j in range(res):
            w, s, mx, my = _pixel_integrals(edges[i], edges[i + 1], edges[j], edges[j + 1])
            k = i * res + j
            cos_w[k], omega[k] = w, s
            if w > 0:
                x, y = mx / w, my / w
                direction[k] = x, y, np.sqrt(max(0.0, 1.0 - x * x - y * y))
    pixels = np.flatnonzero(cos_w > 1e-12)
    return Raster(res=res, cos_weight=cos_w, solid_angle=omega, direction=direction,
                  pixels=pixels)
