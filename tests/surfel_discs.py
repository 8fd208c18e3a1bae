"""What a surfel's light may differ by from its centre's, now that its light samples are
spread over its disc (mi_pcb.direct_light.spread_point)."""

import numpy as np


def disc_spread(f, centres, radii, rings=16, angles=64):
    """The most a smooth function f of points (N, 2) -> (N,) differs from its value at
    each centre (N, 2) over the disc of radius `radii` (N,) around it in the plane, read
    on a polar grid of the disc (`rings` circles out to the rim, `angles` points each)."""
    radius = np.arange(1, rings + 1) / rings
    angle = np.linspace(0, 2 * np.pi, angles, endpoint=False)
    grid = (radius[:, None, None] * np.stack([np.cos(angle), np.sin(angle)], -1)).reshape(-1, 2)
    points = centres[:, None, :] + radii[:, None, None] * grid[None]
    values = f(points.reshape(-1, 2)).reshape(points.shape[:2])
    return np.abs(values - f(centres)[:, None]).max(axis=1)
