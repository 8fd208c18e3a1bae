"""Scenes that tests, benchmarks and demos share."""

import mitsuba as mi


def cornell_box(resolution, rfilter=None):
    """``mi.cornell_box()`` at resolution x resolution, loaded; `rfilter` names another
    pixel filter (``'box'``: the one OIDN needs)."""
    d = mi.cornell_box()
    d['sensor']['film']['width'] = d['sensor']['film']['height'] = resolution
    if rfilter is not None:
        d['sensor']['film']['rfilter'] = {'type': rfilter}
    return mi.load_dict(d)
