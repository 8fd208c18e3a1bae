"""Scenes that tests, benchmarks and demos share."""

import mitsuba as mi


def cornell_box(resolution):
    """``mi.cornell_box()`` at resolution x resolution, loaded."""
    d = mi.cornell_box()
    d['sensor']['film']['width'] = d['sensor']['film']['height'] = resolution
    return mi.load_dict(d)
