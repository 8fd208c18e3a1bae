"""What a surfel's light may differ by from its centre's, now that its light samples are
spread over its disc (mi_pcb.direct_light.spread_point)."""

import numpy as np


def rim_spread(f, centres, radii, rim_points=64):
    """The most a smooth function f of points (N, 2) -> (N,) differs from its value at
    each centre (N, 2) over the disc of radius `radii` (N,) around it in the plane: its
    extremes on the rim (for a function whose gradient barely turns over a small disc)."""
    angle = np.linspace(0, 2 * np.pi, rim_points, endpoint=False)
    rim = centres[:, None, :] + radii[:, None, None] * np.stack([np.cos(angle),
                                                                 np.sin(angle)], -1)
    at_rim = f(rim.reshape(-1, 2)).reshape(rim.shape[:2])
    return np.abs(at_rim - f(centres)[:, None]).max(axis=1)
