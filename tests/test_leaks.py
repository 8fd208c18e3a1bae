"""No light through walls: a sealed room of thin walls under a bright sky is black
inside, and surfels inside solids (where walls overlap) are left out of the bake."""

import os

import drjit as dr
import mitsuba as mi
import numpy as np
import pytest

from paths import SCENES

from mi_pcb.bake import bake
from mi_pcb.settings import BakeSettings
from mi_pcb.surfels import sample_surfels


def box(centre, half, bsdf):
    return {'type': 'cube', 'bsdf': bsdf,
            'to_world': mi.ScalarTransform4f().translate(centre).scale(half)}


def sealed_room(thickness, wall_bsdf, width=24):
    """A room [-1, 1]^3 of six walls, boxes `thickness` thick that overlap at the edges,
    under a constant sky of radiance 10; the camera inside."""
    t = thickness / 2
    scene = {'type': 'scene',
             'sensor': {'type': 'perspective', 'fov': 80,
                        'to_world': mi.ScalarTransform4f().look_at([0, 0, 0.8], [0, -0.3, -1],
                                                                   [0, 1, 0]),
                        'film': {'type': 'hdrfilm', 'width': width, 'height': width,
                                 'rfilter': {'type': 'box'}}},
             'sky': {'type': 'constant', 'radiance': 10.0}}
    for k, axis in enumerate(np.eye(3)):
        for side in (-1, 1):
            half = np.where(axis > 0, t, 1 + 2 * t)
            scene[f'wall{k}{side}'] = box(side * (1 + t) * axis, half, wall_bsdf)
    return mi.load_dict(scene)


@pytest.mark.parametrize('thickness', [0.02, 0.1])
def test01_sealed_room_is_black_inside(variants_ad_rgb, thickness):
    # Nothing reaches the inside: no path carries the sky's light in, so every pixel is 0
    # (up to round-off). Outside, the walls send about 8. Nodes that held both faces of a
    # wall (one lobe sum for both) showed 0.14-0.15 inside, and flat nodes of the outer
    # faces seen near their own plane (the cone test's band) 0.007.
    scene = sealed_room(thickness, {'type': 'diffuse', 'reflectance': 0.8})
    pcb = mi.load_dict({'type': 'pcb', 'surfels': 20000, 'max_depth': -1})
    image = np.array(mi.render(scene, integrator=pcb, spp=2))
    assert np.all(np.isfinite(image))
    assert np.abs(image).max() <= 1e-5


def overlapping_cubes(bsdf_b=None):
    """Cube A = [-1, 1]^3 and cube B = [0.2, 1.8] x [-0.3, 1.3]^2, which holds a corner
    of A (and A one of B)."""
    diffuse = {'type': 'diffuse'}
    return mi.load_dict({'type': 'scene', 'a': box([0, 0, 0], [1, 1, 1], diffuse),
                         'b': box([1, 0.5, 0.5], [0.8, 0.8, 0.8], bsdf_b or diffuse)})


A_BOX, B_BOX = ([-1.0] * 3, [1.0] * 3), ([0.2, -0.3, -0.3], [1.8, 1.3, 1.3])


def _inside(p, box, margin):
    """Whether points (N, 3) lie inside the box (lo, hi) by more than `margin`."""
    lo, hi = np.array(box[0]), np.array(box[1])
    return np.all((p > lo + margin) & (p < hi - margin), axis=1)


def _inside_other(p, margin):
    """Whether surfels at p (N, 3) lie inside the other cube than their own (A's lie on
    A's boundary, |p|_max = 1) by more than `margin`."""
    on_a = np.abs(np.abs(p).max(axis=1) - 1.0) < 1e-4
    return np.where(on_a, _inside(p, B_BOX, margin), _inside(p, A_BOX, margin))


def test02_surfels_inside_solids_are_left_out(variants_ad_rgb):
    # Brute force: a surfel is inside the other cube when its position lies in that box.
    # All of those go (a margin of 1e-3 for the rays' offset off the faces), and no
    # other: at most those within 1e-3 of the other's boundary may go too.
    scene = overlapping_cubes()
    settings = BakeSettings(surfels=6000)
    placed = np.array(sample_surfels(scene, settings).p).T
    kept = np.array(bake(scene, settings).device().positions).T
    inside = _inside_other(placed, 1e-3)
    near = _inside_other(placed, -1e-3) & ~inside
    assert inside.sum() > 300                       # a real share of the cloud
    assert not np.any(_inside_other(kept, 1e-3))
    assert len(kept) >= len(placed) - inside.sum() - near.sum()


@pytest.mark.parametrize('bsdf_b', [{'type': 'twosided', 'bsdf': {'type': 'diffuse'}},
                                    {'type': 'dielectric'}])
def test03_two_sided_and_glass_solids_have_no_inside(variants_ad_rgb, bsdf_b):
    # Cube B two-sided or glass (what it holds is seen): A's surfels inside it stay, every
    # one (found again by position). For two-sided B, only a surfel all six of whose rays
    # meet an opaque surface from behind is inside (test04); of A's surfels in B, 575 of
    # 576 had five such rays and one had four (measured), so they stay.
    scene = overlapping_cubes(bsdf_b)
    settings = BakeSettings(surfels=6000)
    placed = np.array(sample_surfels(scene, settings).p).T
    kept = np.array(bake(scene, settings).device().positions).T
    on_a = np.abs(np.abs(placed).max(axis=1) - 1.0) < 1e-4
    a_in_b = placed[on_a & _inside(placed, B_BOX, 1e-3)]
    assert len(a_in_b) > 100
    distance = np.linalg.norm(a_in_b[:, None, :] - kept[None, :, :], axis=2).min(axis=1)
    assert distance.max() < 1e-6


def test04_closed_two_sided_solids_render_as_one_sided_ones(variants_ad_rgb):
    # thin_blind's slats are closed boxes 8 mm thick with a two-sided material: path
    # renders them exactly as one-sided ones (their inside is never seen). A two-sided
    # material's back twins face into such a box, unlit, and sat in the octree's nodes
    # beside the lit face of the slat's other side (one normal class): clusters of the
    # slats sent half their light, image mean -1.75 % against the one-sided slats at these
    # settings (0.5069 against 0.5159). Left out (every ray of six from them meets the box
    # from behind, and no sensor is inside one), the bake places the same surfels for
    # both: the images agree up to round-off, which 0.1 % bounds.
    with open(os.path.join(SCENES, 'thin_blind.xml')) as f:
        two_sided = f.read()
    one_sided = two_sided.replace(
        '<bsdf type="twosided" id="slat"><bsdf type="diffuse">', '<bsdf type="diffuse" id="slat">'
    ).replace('0.85, 0.8, 0.6"/></bsdf></bsdf>', '0.85, 0.8, 0.6"/></bsdf>')
    assert one_sided != two_sided and 'twosided' not in one_sided
    means = []
    for text in (two_sided, one_sided):
        scene = mi.load_string(text.replace('filename="include/',
                                            f'filename="{SCENES}/include/'),
                               res=32, spp=4, surfels=30000, max_depth=-1)
        means.append(np.array(mi.render(scene, seed=1))[..., :3].mean())
    assert means[0] == pytest.approx(means[1], rel=1e-3)


def test05_a_two_sided_room_seen_from_inside_keeps_its_inner_face(variants_ad_rgb):
    # A cube of a two-sided diffuse (normals out) around the camera and a point light:
    # its inner face is the back twins', which test04's rule would leave out but for
    # the sensor inside (their six rays meet the cube from behind, as the camera's do).
    # Without them pcb would show the direct light alone, 0.53 of path's image here.
    # With them it is pcb's own bias at 4000 surfels (+0.6 % measured); 3 % bounds it.
    T = mi.ScalarTransform4f
    scene = mi.load_dict({
        'type': 'scene', 'box': {'type': 'cube', 'bsdf': {'type': 'twosided',
                                                         'bsdf': {'type': 'diffuse'}}},
        'sensor': {'type': 'perspective',
                   'to_world': T().look_at([0, 0, 0.5], [0, 0, -5], [0, 1, 0]),
                   'film': {'type': 'hdrfilm', 'width': 16, 'height': 16}},
        'light': {'type': 'point', 'position': [0.2, 0.3, 0.1], 'intensity': 1.0}})
    pcb = mi.render(scene, integrator=mi.load_dict({'type': 'pcb', 'surfels': 4000}), spp=16)
    path = mi.render(scene, integrator=mi.load_dict({'type': 'path'}), spp=1024)
    assert np.array(pcb).mean() == pytest.approx(np.array(path).mean(), rel=0.03)


def covered_floor(height, surfels=6000, thickness=0.0, size=0.8):
    """A floor [-1, 1]^2 in y = 0 and a panel [-size, size]^2 `height` above it (both
    one-sided diffuse, albedo 0.5, facing up; the panel a box `thickness` thick if that
    is not 0), lit straight down by a directional light of irradiance 1: (scene, placed
    surfel positions, kept ones)."""
    T = mi.ScalarTransform4f
    diffuse = {'type': 'diffuse', 'reflectance': 0.5}
    panel = ({'type': 'rectangle', 'to_world': T().translate([0, height, 0])
              .rotate([1, 0, 0], -90).scale(size)} if thickness == 0 else
             {'type': 'cube', 'to_world': T().translate([0, height + thickness / 2, 0])
              .scale([size, thickness / 2, size])})
    scene = mi.load_dict({
        'type': 'scene',
        'floor': {'type': 'rectangle', 'bsdf': diffuse, 'to_world': T().rotate([1, 0, 0], -90)},
        'panel': dict(panel, bsdf=diffuse),
        'sun': {'type': 'directional', 'direction': [0, -1, 0], 'irradiance': 1.0}})
    settings = BakeSettings(surfels=surfels)
    placed = np.array(sample_surfels(scene, settings).p).T
    return scene, placed, bake(scene, settings)


def test06_surfels_under_a_near_cover_are_left_out(variants_ad_rgb):
    # Brute force by position: a floor surfel under the panel 1 mm above it (its disc's
    # radius is 3 cm here) goes, unless it lies within 2 mm of the panel's edge, where
    # a 45-degree ray may pass under the edge; every other surfel stays, and with the
    # panel 10 cm up (over three radii) every surfel stays.
    for height, covered in ((1e-3, True), (0.1, False)):
        scene, placed, host = covered_floor(height)
        kept = np.array(host.device().positions).T
        floor = np.abs(placed[:, 1]) < 1e-6
        under = floor & np.all(np.abs(placed[:, [0, 2]]) < 0.8 - 2 * height, axis=1)
        edge = floor & np.all(np.abs(placed[:, [0, 2]]) < 0.8 + 1e-6, axis=1) & ~under
        assert under.sum() > 1000
        if covered:
            distance = np.linalg.norm(placed[under][:, None] - kept[None], axis=2).min(axis=1)
            assert distance.min() > 1e-6                  # every one of them gone
            assert len(kept) >= len(placed) - under.sum() - edge.sum()
        else:
            assert len(kept) == len(placed)


def test07_a_covered_floor_leaves_the_cover_its_light(variants_ad_rgb):
    # The floor and the panel 1 mm above it, both lit alike (radiance rho E / pi), seen
    # from 2.5 m through clusters (the default max_solid_angle): every pixel sees a
    # surface of that radiance, so the gathered irradiance over pi times the covered
    # fraction is rho E / pi, up to the clusters' harmonics (order 2) and the discs'
    # light samples, exact here (a directional light): 2 % bounds it (measured: 1.0000).
    # The floor's surfels under the panel, unlit, shared the panel's nodes: its clusters
    # sent 0.66 of its light.
    from mi_pcb.gather import GatherSettings, gather
    scene, _, host = covered_floor(1e-3)
    cloud = host.device()
    p = mi.Point3f(0.0, 1.5, 2.0)
    g = gather(cloud, p, dr.normalize(mi.Vector3f(0.0, 0.0, 0.0) - mi.Vector3f(p)),
               GatherSettings())
    seen = np.array(g.radiance)[:, 0] / (np.pi * np.array(g.occlusion)[0])
    assert np.array(g.occlusion)[0] > 0.05
    assert seen == pytest.approx(0.5 / np.pi, rel=0.02)


@pytest.mark.parametrize('thickness', [0.0, 0.04])
def test08_a_cover_farther_than_a_disc_keeps_its_light(variants_ad_rgb, thickness):
    # The panel 10 cm above the floor (over three disc radii; a sheet, or a box 4 cm
    # thick): the unlit floor under it stays, under a cover of its own facing (the
    # sheet, met from behind; the box's top, which the ray along the floor's normal
    # crosses after its bottom). Seen from 2.5 m (the default max_solid_angle:
    # clusters), the gather must send what the exact cast against every disc sends
    # (reference_gather): within 5 %, the clusters' harmonics' bound of test_gather
    # test01 (measured: -1.6 % and -0.5 %). The floor under the panel shared the panel's
    # nodes, whose caps sent the mean of the lit panel and the dark floor (-35 % and
    # -34 %). Kept apart, but with every pixel of a cap at its centroid's distance, the
    # floor's caps behind took some of the panel caps' pixels (-4.8 % for the sheet).
    from mi_pcb.gather import GatherSettings, gather, reference_gather
    scene, placed, host = covered_floor(0.1, thickness=thickness)
    cloud = host.device()
    kept = np.array(cloud.positions).T                     # in octree order
    assert len(kept) == len(placed)
    # No node below the classes (depth 2 on) holds both the floor under the panel and the
    # panel's top (brute force by position).
    under = (np.abs(kept[:, 1]) < 1e-6) & np.all(np.abs(kept[:, [0, 2]]) < 0.8, axis=1)
    panel = np.abs(kept[:, 1] - 0.1 - thickness) < 1e-6
    tree = host.octree
    for start, count in zip(tree.start[tree.depth >= 2], tree.count[tree.depth >= 2]):
        assert not (under[start:start + count].any() and panel[start:start + count].any())
    assert under.sum() > 1000 and panel.sum() > 1000
    rng = np.random.default_rng(5)
    up = rng.uniform(0.5, 1.0, 64)                       # elevations 30-90 degrees
    phi = rng.uniform(0, 2 * np.pi, 64)
    eye = 2.5 * np.column_stack([np.sqrt(1 - up * up) * np.cos(phi), up,
                                 np.sqrt(1 - up * up) * np.sin(phi)])
    p = mi.Point3f(*eye.T.astype(np.float32))
    n = dr.normalize(-mi.Vector3f(p))
    g = gather(cloud, p, n, GatherSettings())
    ref = reference_gather(cloud, p, n, GatherSettings())
    assert np.array(ref.radiance).mean() > 0.01
    assert np.array(g.radiance).mean() == pytest.approx(np.array(ref.radiance).mean(), rel=0.05)


@pytest.mark.parametrize('size, thickness', [(0.8, 0.0), (0.8, 0.04), (0.04, 0.0), (0.04, 0.04)])
def test09_layers_mark_covers_not_small_objects(variants_ad_rgb, size, thickness):
    # Brute force by position, the panel (a sheet, or a box) 10 cm up. Sixteen times as
    # wide as its height, it hides most of the floor's view under it: the floor there is
    # in layer 1 (but within 2 mm of the panel's edge, where the ray along the normal may
    # pass it), the rest of the floor and the panel in 0. Narrower than its height (0.8
    # of it), no two of the rays tilted 45 degrees from the floor under it meet it: the
    # floor there is lit and seen from the side, and stays in layer 0.
    from mi_pcb.solids import hidden_surfels
    scene, _, _ = covered_floor(0.1, thickness=thickness, size=size)
    samples = sample_surfels(scene, BakeSettings(surfels=6000 if size > 0.1 else 40000))
    hidden, layers = hidden_surfels(scene, samples)
    p, layers = np.array(samples.p).T, np.array(layers)
    assert not np.array(hidden).any()
    floor = np.abs(p[:, 1]) < 1e-6
    under = floor & np.all(np.abs(p[:, [0, 2]]) < size - 2e-3, axis=1)
    beside = floor & np.any(np.abs(p[:, [0, 2]]) > size + 2e-3, axis=1)
    assert under.sum() > 20 and beside.sum() > 100
    assert np.all(layers[under] == (1 if size > 0.1 else 0))
    assert np.all(layers[beside | ~floor] == 0)
