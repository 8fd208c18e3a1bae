"""Means of small renders of a furnace scene file, by pcb and by Mitsuba's path."""

import re

import mitsuba as mi
import numpy as np


def with_path(text, max_depth=None):
    """A scene's XML `text` with its pcb integrator replaced by path (at `max_depth`, or
    path's default)."""
    depth = '' if max_depth is None else f'<integer name="max_depth" value="{max_depth}"/>'
    return re.sub(r'<integrator type="pcb">.*?</integrator>',
                  f'<integrator type="path">{depth}</integrator>', text, flags=re.S)


def pcb_mean(text, max_depth=-1):
    """Mean of pcb's 16x16 render of the scene XML `text`, 16 spp, 20 000 surfels."""
    scene = mi.load_string(text, res=16, spp=16, surfels=20000, max_depth=max_depth)
    return float(np.array(mi.render(scene)).mean())


def path_mean(text, max_depth=None, spp=4096):
    """Mean of path's 16x16 render of the scene XML `text`."""
    scene = mi.load_string(with_path(text, max_depth), res=16)
    return float(np.array(mi.render(scene, spp=spp)).mean())
