"""Light by way of mirrors and through see-through surfaces in the gather: a null pane
changes nothing, a mirror beside a lit floor adds its image of the room."""

import mitsuba as mi
import numpy as np
import pytest


def yard(**extra):
    """A floor and a white wall under a constant sky (radiance 1), seen from above."""
    return mi.load_dict(dict({
        'type': 'scene',
        'sensor': {'type': 'perspective', 'fov': 50,
                   'to_world': mi.ScalarTransform4f().look_at([0, 3, 2.5], [0, 0, 0], [0, 1, 0]),
                   'film': {'type': 'hdrfilm', 'width': 24, 'height': 24,
                            'rfilter': {'type': 'box'}}},
        'sky': {'type': 'constant', 'radiance': 1.0},
        'floor': {'type': 'rectangle', 'bsdf': {'type': 'diffuse', 'reflectance': 0.5},
                  'to_world': mi.ScalarTransform4f().rotate([1, 0, 0], -90).scale(2)},
        'wall': {'type': 'rectangle', 'bsdf': {'type': 'diffuse', 'reflectance': 0.8},
                 'to_world': mi.ScalarTransform4f().translate([0, 1, -1]).scale(2)}},
        **extra))


def _indirect(scene):
    # The sky sampled in every render: its light then stays out of the indirect output
    # (env_light 'auto' takes it through the raster without a pane, samples it with one).
    pcb = mi.load_dict({'type': 'pcb', 'surfels': 6000, 'max_depth': -1, 'aovs': 'indirect',
                        'light_samples': 8, 'env_light': 'sample'})
    return np.array(mi.render(scene, integrator=pcb, spp=4))[..., 3:6]


@pytest.mark.parametrize('pane', ['null', 'masked glass', 'dielectric'])
def test01_panes_light_passes_do_not_block_the_gather(variants_ad_rgb, pane):
    # A vertical pane between the wall and the camera's part of the floor: a null BSDF
    # passes all light, and so does a mask of glass as far as the cloud is concerned (no
    # surfels: seen through, like null), so the floor's indirect light stays as without
    # it (mean within 3 %, the surfel light's sampling noise at 8 samples); a thick glass
    # pane (a slab 4 cm thick: refracted in and out, a ray leaves parallel to itself)
    # passes most of it (92 % at normal incidence per face pair): at least 80 % stays.
    # With black surfels on the pane the floor lost the wall's light behind it.
    place = mi.ScalarTransform4f().translate([0, 0.5, -0.6])
    pane_bsdf = {'null': {'type': 'null'},
                 'masked glass': {'type': 'mask', 'opacity': 0.5,
                                  'material': {'type': 'dielectric'}}}
    pane_shape = {'type': 'rectangle', 'bsdf': pane_bsdf[pane],
                  'to_world': place.scale([2, 0.5, 1])} if pane in pane_bsdf else \
        {'type': 'cube', 'bsdf': {'type': 'dielectric'}, 'to_world': place.scale([2, 0.5, 0.02])}
    without = _indirect(yard())
    with_pane = _indirect(yard(pane=pane_shape))
    ratio = with_pane.sum() / without.sum()
    if pane in pane_bsdf:
        assert ratio == pytest.approx(1.0, abs=0.03)
    else:
        assert 0.8 < ratio < 1.03
