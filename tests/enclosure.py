"""A closed furnace of triangles for the tests: an icosphere wound inwards.

Any closed enclosure of albedo rho that emits Le uniformly holds radiance
Le / (1 - rho) inside (Le sum_{k < d} rho^k after d bounces), whatever its shape: the
furnace's closed forms hold for this mesh exactly. A mesh rather than Mitsuba's analytic
sphere, whose rays leaving its surface meet it again on the CUDA backend (path at
max_depth 2 gives 1.528 for 1.5 there on an H100; mitsuba-renderer/mitsuba3 issue 1236),
so that the tests measure pcb on both backends; the cube furnace (also a mesh) passed
there.
"""

import mitsuba as mi

from mi_pcb.scenes import icosphere_shell


def furnace(bsdf, radius=2.0, subdivisions=3, resolution=16):
    """A scene: a camera at the centre of a closed icosphere of `bsdf` (a dict) emitting
    radiance 1 inwards."""
    shell = icosphere_shell(bsdf, radius, subdivisions, {'type': 'area', 'radiance': 1.0})
    return mi.load_dict({
        'type': 'scene', 'enclosure': shell,
        'sensor': {'type': 'perspective', 'fov': 90,
                   'film': {'type': 'hdrfilm', 'width': resolution, 'height': resolution}}})
