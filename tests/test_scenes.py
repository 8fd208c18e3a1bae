"""The scene suite: every scene matches its stored path reference, and has its references."""

import json
import os
import re

import mitsuba as mi
import numpy as np
import pytest

from mi_pcb.images import read_exr

from paths import REFERENCES, SCENES

SUITE = ('cornell_box', 'bleeding_room', 'glossy', 'mirror_glass', 'env_constant', 'env_map',
         'many_lights', 'large_scene', 'thin_blind')


# pcb's systematic error, as the error budget measured it (docs/RESULTS.md, "Error
# budget": every suite scene at its defaults, 64x64, max_depth -1): the relMSE left once
# the camera pass's noise is removed (its `direct` column, an upper bound of the squared
# bias: the gathers' own noise is still in it) is at most 3.23e-3 outside mirror_glass
# (many_lights), and the worst channel's mean bias at most 1.0 % (cornell_box).
# mirror_glass misses light that the cloud does not carry (caustics); the budget there
# predates commit b68eabf (gathers see through glass and follow mirrors), which measured
# relMSE 1.03e-2 (a total: it bounds the squared bias) and -5.5 % at 64x64. Averaging
# 64x64 down to 32x32 does not raise a squared bias (Jensen; up to the weights' change
# with the averaged reference), so these bound it here. Measured here (seeds 0, 1; 2, 3
# alike): up to 1.3e-3 (thin_blind; many_lights -1.2e-3 +- 1.2e-3, its noise),
# mirror_glass 9.5e-3; channel biases up to 0.55 % (cornell_box), mirror_glass -6.0 %
# (seeds 2, 3: -6.5 %; noise 0.34 %). Stopping at two indirect bounces (max_depth 4)
# gave 9.3e-3 and -10.8 % in cornell_box, 8.2e-2 in thin_blind: the test fails there.
# Since the camera pass follows BSDF samples through mirrors and glass to the lights
# (caustics: the floor under the glass sphere had lost 69 % of its light), mirror_glass
# measures 4.7e-4 +- 1.3e-3 and 1.7e-3 +- 1.9e-3, channel means -2.1 % and -3.3 % (seeds
# 0, 1 and 2, 3; noise 0.6 %): its old limits stand until a new budget for it.
BIAS_RELMSE = 3.3e-3
MEAN_BIAS = 0.01
KNOWN_LIMITS = {'mirror_glass': (1.03e-2, 0.055)}


def box_average(image, res):
    """`image` (n x n, float64) averaged over blocks of (n / res)^2 pixels."""
    k = image.shape[0] // res
    return np.asarray(image, np.float64).reshape(res, k, res, k, 3).mean(axis=(1, 3))


def bias_and_noise(first, second, ref):
    """The squared bias part of relMSE against `ref`, and its standard error, from two
    independent renders: E[(a - r)(b - r)] is the squared bias, their noise cancels."""
    per_pixel = ((first - ref) * (second - ref) / (ref ** 2 + 0.01)).mean(axis=-1).ravel()
    return per_pixel.mean(), per_pixel.std() / np.sqrt(per_pixel.size)


def mean_bias_and_noise(first, second, ref):
    """Each channel's relative bias of the two renders' mean image, and its standard
    error (from their difference: the noise of each pixel's mean)."""
    ref_mean = ref.mean(axis=(0, 1))
    bias = (first + second).mean(axis=(0, 1)) / (2 * ref_mean) - 1
    noise = (first - second).reshape(-1, 3).std(axis=0) / 2 / np.sqrt(first[..., 0].size)
    return bias, noise / ref_mean


@pytest.mark.slow
@pytest.mark.parametrize('name', SUITE)
def test01_scene_matches_its_reference(variants_ad_rgb, name):
    # The scene at its defaults (pcb, 30 000 surfels, converged light) against the stored
    # path reference, at the reference's own 256x256 and pixel filter so that both
    # estimate the same pixels: 1 spp, twice (seeds 0 and 1: the same cloud, independent
    # camera samples), every image box-averaged 8x8 to 32x32 (64 samples a pixel). Bias
    # bounds above; the noise allowance is 4 standard errors of the estimates. Path's
    # renders check the reference itself: their bias is 0 (the reference's own noise
    # adds its variance, 4 / 32 768 of path's at 4 spp: at most 4e-6, in many_lights).
    # large_scene, missing from the budget (too slow there), takes the same bounds.
    res = 32
    ref = box_average(read_exr(os.path.join(REFERENCES, f'{name}_full_256.exr')), res)
    scene = mi.load_file(os.path.join(SCENES, f'{name}.xml'), res=256)
    relmse_bound, mean_bound = KNOWN_LIMITS.get(name, (BIAS_RELMSE, MEAN_BIAS))
    path = mi.load_dict({'type': 'path'})
    for integrator, spp, bound in ((scene.integrator(), 1, relmse_bound), (path, 4, 0.0)):
        first, second = (box_average(mi.render(scene, integrator=integrator, spp=spp,
                                                seed=seed), res) for seed in (0, 1))
        assert np.all(np.isfinite(first)) and first.min() >= 0
        bias, noise = bias_and_noise(first, second, ref)
        assert bias <= bound + 4 * noise, (type(integrator).__name__, bias, noise)
        if integrator is path:
            assert bias >= -4 * noise
        else:
            channel_bias, channel_noise = mean_bias_and_noise(first, second, ref)
            assert np.all(np.abs(channel_bias) <= mean_bound + 4 * channel_noise), \
                (channel_bias, channel_noise)


@pytest.mark.parametrize('name', SUITE)
def test02_scene_has_references(name):
    for max_depth, tag in ((3, 'depth3'), (-1, 'full')):
        path = os.path.join(REFERENCES, f'{name}_{tag}_256.exr')
        image = read_exr(path)
        assert image.shape == (256, 256, 3) and np.all(np.isfinite(image))
        with open(path + '.json') as f:
            meta = json.load(f)
        assert meta['spp'] >= 32768 and meta['max_depth'] == max_depth
        assert meta['integrator'] == 'path' and meta['parameters'] == {'res': 256}
        assert meta['variant'] and meta['device'] and meta['seconds'] > 0


def test03_references_fit_in_4_mb():
    total = sum(os.path.getsize(os.path.join(REFERENCES, f)) for f in os.listdir(REFERENCES))
    assert total <= 4 * 1024 * 1024


def _ply_faces(path):
    with open(path, 'rb') as f:
        header = f.read(400).split(b'end_header')[0].decode('ascii')
    return int(re.search(r'element face (\d+)', header).group(1))


def test04_large_scene_has_a_million_triangles():
    with open(os.path.join(SCENES, 'large_scene.xml')) as f:
        text = f.read()
    instances = text.count('type="instance"')
    triangles = _ply_faces(os.path.join(SCENES, 'meshes', 'terrain.ply')) + \
        instances * _ply_faces(os.path.join(SCENES, 'meshes', 'rock.ply'))
    assert instances == 50 and triangles >= 1_000_000


def test05_many_lights_has_64_emitters(variants_ad_rgb):
    scene = mi.load_file(os.path.join(SCENES, 'many_lights.xml'), res=8)
    assert len(scene.emitters()) >= 64


def assert_matches_64x64_reference(name):
    """scenes/NAME.xml at its defaults (64x64), 16 spp twice (seeds 0 and 1), against its
    16384-spp path reference NAME_full_64.exr, under the suite's bias bounds (above)."""
    ref = np.asarray(read_exr(os.path.join(REFERENCES, f'{name}_full_64.exr')), np.float64)
    scene = mi.load_file(os.path.join(SCENES, f'{name}.xml'))
    first, second = (np.asarray(mi.render(scene, spp=16, seed=seed), np.float64)
                     for seed in (0, 1))
    assert np.all(np.isfinite(first)) and first.min() >= 0
    bias, noise = bias_and_noise(first, second, ref)
    assert bias <= BIAS_RELMSE + 4 * noise, (bias, noise)
    channel_bias, channel_noise = mean_bias_and_noise(first, second, ref)
    assert np.all(np.abs(channel_bias) <= MEAN_BIAS + 4 * channel_noise), \
        (channel_bias, channel_noise)


def test06_sunroom_matches_its_reference(variants_ad_rgb):
    # A room lit by a sun patch through a window (scenes/sunroom.xml) at its defaults
    # (64x64, 20 000 surfels, max_depth -1), 16 spp twice (seeds 0 and 1) against its
    # 16384-spp path reference, under the suite's bias bounds (above). Its walls and
    # ceiling are lit by the patch's bounce: with each surfel lit at its centre alone, the
    # surfel lattice aliased the patch's straight edges (its power -4.2 % at 20 000
    # surfels) and the image's mean read -1.78 % +- 0.07 % in red.
    assert_matches_64x64_reference('sunroom')


def test08_canyon_matches_its_reference(variants_ad_rgb):
    # A street between a red house and a white one under a low sun (scenes/canyon.xml:
    # the sun lights only a strip at the top of the white wall; the street and the red
    # wall live on its bounces) at its defaults, 16 spp twice against its 16384-spp path
    # reference, under the suite's bias bounds. Two faults found there read -4.27 % in
    # red (squared bias 8.1e-4): the overlapping discs of a wall went to the first one
    # met, so the gathers across the street lost part of the strip's light (-2.40 % once
    # mended), and the bounces stopped on the whole cloud's update, which the sunlit field
    # around the street made small after 7 bounces (-0.64 %, 3.0e-4, once mended).
    assert_matches_64x64_reference('canyon')


#: The parameters mi_pcb's tools set on any scene of scenes/ (mi_pcb.stress: res, spp,
#: surfels; bench and make_references: res, max_depth): every scene file takes them.
TOOL_PARAMETERS = dict(res=4, spp=1, surfels=1000, max_depth=-1)


@pytest.mark.parametrize('name', sorted(f[:-4] for f in os.listdir(SCENES)
                                        if f.endswith('.xml')))
def test07_scene_takes_the_tools_parameters(variants_ad_rgb, name):
    # mi.load_file refuses a parameter the file does not use ("Found unused
    # parameters"): the stress report crashed on sunroom.xml, which lacked $surfels.
    scene = mi.load_file(os.path.join(SCENES, f'{name}.xml'), **TOOL_PARAMETERS)
    assert scene.sensors()[0].film().size()[0] == TOOL_PARAMETERS['res']
