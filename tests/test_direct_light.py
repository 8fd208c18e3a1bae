"""The surfels' direct light: through see-through surfaces, by way of mirrors and glass."""

import drjit as dr
import mitsuba as mi
import numpy as np
import pytest

import mi_pcb
from meshes import quad_mesh, triangle_mesh
from surfel_discs import disc_spread



#: The test rig: a diffuse floor [-1, 1]^2 at z = 0 under a square light of half-side
#: LIGHT_HALF at height LIGHT_HEIGHT facing down, radiance LIGHT_RADIANCE.
FLOOR_ALBEDO, LIGHT_RADIANCE, LIGHT_HALF, LIGHT_HEIGHT = 0.5, 2.0, 0.5, 1.0


def floor_and_light(floor_albedo=FLOOR_ALBEDO):
    """The dict of a floor under a square area light facing it."""
    T = mi.ScalarTransform4f
    return {'type': 'scene',
            'floor': {'type': 'rectangle',
                      'bsdf': {'type': 'diffuse', 'reflectance': floor_albedo}},
            'light': {'type': 'rectangle',
                      'to_world': T().translate([0, 0, LIGHT_HEIGHT]).scale(LIGHT_HALF)
                      .rotate([1, 0, 0], 180),
                      'emitter': {'type': 'area', 'radiance': LIGHT_RADIANCE}}}


def rig(pane_bsdf=None, pane_height=0.5):
    """The floor and the light, with a 1.6 x 1.6 pane of `pane_bsdf` between them."""
    scene = floor_and_light()
    if pane_bsdf is not None:
        # Every line from the light to the floor crosses z = 0.5 within |x|, |y| < 0.75.
        scene['pane'] = {'type': 'rectangle', 'bsdf': pane_bsdf,
                         'to_world': mi.ScalarTransform4f().translate([0, 0, pane_height])
                         .scale(0.8)}
    return mi.load_dict(scene)


def corner_form_factor(a, b, h):
    """Point-to-rectangle form factor, rectangle [0, a] x [0, b] parallel at height h
    above the point (signed: odd in a and in b)."""
    A, B = a / h, b / h
    sa, sb = np.sqrt(1 + A * A), np.sqrt(1 + B * B)
    return (A / sa * np.arctan(B / sa) + B / sb * np.arctan(A / sb)) / (2 * np.pi)


def rectangle_form_factor(xy, x0, x1, y0, y1, h):
    """Form factor from floor points `xy` (N, 2) to the parallel rectangle
    [x0, x1] x [y0, y1] at height h (inclusion-exclusion of corner rectangles)."""
    x, y = xy[:, 0], xy[:, 1]
    return (corner_form_factor(x1 - x, y1 - y, h) - corner_form_factor(x0 - x, y1 - y, h)
            - corner_form_factor(x1 - x, y0 - y, h) + corner_form_factor(x0 - x, y0 - y, h))


def on_floor(cloud, height=0.0):
    """The cloud's floor surfels (z = `height`, facing up)."""
    return (np.abs(cloud.positions[:, 2] - height) < 1e-4 + 1e-6 * abs(height)) & \
        (cloud.normals[:, 2] > 0)


def floor_radiance(cloud):
    """Floor surfels (z = 0, facing up): positions (N, 3) and radiance (N, 3)."""
    floor = on_floor(cloud)
    return cloud.positions[floor], cloud.radiance[floor]


def light_quadrature(xy, transmittance=None, grid=200):
    """Brute force over the light (midpoint rule, n = grid^2 points): for floor points
    `xy` (N, 2), the mean and the relative variance of one emitter sample's estimate of
    irradiance / radiance, w = A T(cos) cos^2 / r^2 (A the light's area; parallel planes,
    so both cosines are h / r), T = 1 or `transmittance(cos)`."""
    t = (np.arange(grid) + 0.5) / grid * 2 * LIGHT_HALF - LIGHT_HALF
    lx, ly = np.meshgrid(t, t)
    dx = xy[:, 0, None] - lx.ravel()[None]
    dy = xy[:, 1, None] - ly.ravel()[None]
    r2 = dx * dx + dy * dy + LIGHT_HEIGHT ** 2
    cos = LIGHT_HEIGHT / np.sqrt(r2)
    w = (2 * LIGHT_HALF) ** 2 * cos * cos / r2
    if transmittance is not None:
        w *= transmittance(cos)
    mean = w.mean(axis=1)
    return mean, (w * w).mean(axis=1) / (mean * mean) - 1


def assert_unbiased(estimate, exact, relvar, samples):
    """Per-surfel ratio estimate / exact (one channel: all three are alike). The
    estimator is unbiased, so the ratio's mean lies within 4 standard errors of 1 (the
    spread measured on the surfels themselves; 1e-4 for float32 sums). Its RMS stays
    within that of `samples` independent emitter samples (sqrt(mean relvar / samples),
    relvar from the quadrature): the stratified set is never worse."""
    ratio = estimate[:, 0] / exact
    standard_error = ratio.std() / np.sqrt(ratio.size)
    assert abs(ratio.mean() - 1) < 4 * standard_error + 1e-4, (ratio.mean(), standard_error)
    assert np.sqrt(np.mean((ratio - 1) ** 2)) < np.sqrt(np.mean(relvar) / samples)


def test01_analytic_floor_under_a_square_light(variants_ad_rgb):
    # The rig without a pane against the closed-form form factor.
    cloud = mi_pcb.bake(rig(), surfels=8000, light_samples=16)
    p, radiance = floor_radiance(cloud)
    exact = FLOOR_ALBEDO * LIGHT_RADIANCE * rectangle_form_factor(
        p, -LIGHT_HALF, LIGHT_HALF, -LIGHT_HALF, LIGHT_HALF, LIGHT_HEIGHT)
    quadrature, relvar = light_quadrature(p[::16])
    # The quadrature agrees with the closed form (midpoint rule, smooth integrand).
    assert quadrature * FLOOR_ALBEDO * LIGHT_RADIANCE / np.pi == \
        pytest.approx(exact[::16], rel=1e-4)
    assert_unbiased(radiance, exact, relvar, 16)


@pytest.mark.parametrize('pane', [{'type': 'null'},
                                  {'type': 'mask', 'opacity': 0.0,
                                   'bsdf': {'type': 'diffuse', 'reflectance': 0.9}}],
                         ids=['null', 'mask0'])
def test02_pane_that_transmits_all_light_changes_nothing(variants_ad_rgb, pane):
    # A null BSDF or a mask of opacity 0 passes all light: the floor's light is the
    # closed form of test01 (same bounds). Before the fix shadow rays stopped at the pane
    # (floor black) and the mask's surfels took albedo 0.9 from its see-through lobe.
    cloud = mi_pcb.bake(rig(pane), surfels=8000, light_samples=16)
    p, radiance = floor_radiance(cloud)
    exact = FLOOR_ALBEDO * LIGHT_RADIANCE * rectangle_form_factor(
        p, -LIGHT_HALF, LIGHT_HALF, -LIGHT_HALF, LIGHT_HALF, LIGHT_HEIGHT)
    assert_unbiased(radiance, exact, light_quadrature(p[::16])[1], 16)
    # A null pane gets no surfels (light passes it: see surfels.see_through_flags); the
    # mask's surfels (its BSDF has a diffuse lobe) neither reflect nor send light.
    on_pane = np.abs(cloud.positions[:, 2] - 0.5) < 1e-4
    if pane['type'] == 'null':
        assert on_pane.sum() == 0
    else:
        assert on_pane.sum() > 0
        assert np.all(cloud.albedo[on_pane] == 0) and np.all(cloud.radiance[on_pane] == 0)


def thin_dielectric_transmittance(cos, eta=1.5):
    """thindielectric's transmission, all orders of the slab's internal reflections:
    T = (1 - R) / (1 + R), R the interface's Fresnel reflectance."""
    fresnel = np.array(mi.fresnel(mi.Float(cos.ravel().astype(np.float32)), eta)[0])
    fresnel = fresnel.reshape(cos.shape)
    return (1 - fresnel) / (1 + fresnel)


def test03_thindielectric_pane_passes_its_transmittance(variants_ad_rgb):
    # thindielectric (eta 1.5) transmits about 0.92 at normal incidence. Reference: the
    # brute-force quadrature over the light (its midpoint error is below 1e-4, test01).
    cloud = mi_pcb.bake(rig({'type': 'thindielectric'}), surfels=8000, light_samples=16)
    p, radiance = floor_radiance(cloud)
    p, radiance = p[::4], radiance[::4]
    irradiance, relvar = light_quadrature(p, thin_dielectric_transmittance)
    exact = FLOOR_ALBEDO / np.pi * LIGHT_RADIANCE * irradiance
    assert_unbiased(radiance, exact, relvar, 16)


def floor_beside_a_mirror():
    """A floor [0, 2] x [-1, 1] beside a vertical mirror (x = 0, facing +x, 3 wide, 2
    high) under the square light centred at x = 1 (a dict)."""
    T = mi.ScalarTransform4f
    return {
        'type': 'scene',
        'floor': {'type': 'rectangle', 'to_world': T().translate([1, 0, 0]),
                  'bsdf': {'type': 'diffuse', 'reflectance': FLOOR_ALBEDO}},
        'light': {'type': 'rectangle',
                  'to_world': T().translate([1, 0, LIGHT_HEIGHT]).scale(LIGHT_HALF)
                  .rotate([1, 0, 0], 180),
                  'emitter': {'type': 'area', 'radiance': LIGHT_RADIANCE}},
        'mirror': {'type': 'rectangle',
                   'to_world': T().translate([0, 0, 1]).rotate([0, 1, 0], 90).scale([1, 1.5, 1]),
                   'bsdf': {'type': 'conductor', 'material': 'none'}}}


def light_and_its_image(p):
    """Form factors from floor points `p` (N, 2 or 3) to the light of
    floor_beside_a_mirror and to its image in the mirror (centred at x = -1)."""
    return (rectangle_form_factor(p, 1 - LIGHT_HALF, 1 + LIGHT_HALF, -LIGHT_HALF, LIGHT_HALF,
                                  LIGHT_HEIGHT),
            rectangle_form_factor(p, -1 - LIGHT_HALF, -1 + LIGHT_HALF, -LIGHT_HALF, LIGHT_HALF,
                                  LIGHT_HEIGHT))


def test04_vertical_mirror_adds_the_lights_image(variants_ad_rgb):
    # A floor [0, 2] x [-1, 1] beside a vertical mirror (x = 0, facing +x, 3 wide, 2
    # high) under the square light centred at x = 1: the mirror adds the light's image
    # centred at x = -1, both in closed form (test01's form factor); at the mirror's foot
    # the irradiance doubles. Emitter sampling finds the light, the cosine rays its
    # image: one cosine sample is pi or 0 (a Bernoulli of p = the image's form factor).
    cloud = mi_pcb.bake(mi.load_dict(floor_beside_a_mirror()), surfels=12000, light_samples=16)
    p, radiance = floor_radiance(cloud)
    direct, image = light_and_its_image(p)
    relvar = np.interp(np.arange(len(p)), np.arange(0, len(p), 16),
                       light_quadrature(p[::16] - [1, 0, 0])[1])
    # Per-sample variance of irradiance / radiance: emitter sampling's plus the cosine
    # rays' Bernoulli, over the squared total (both pi x form factor).
    variance = relvar * (np.pi * direct) ** 2 + np.pi ** 2 * image * (1 - image)
    relvar_total = variance / (np.pi * (direct + image)) ** 2
    exact = FLOOR_ALBEDO * LIGHT_RADIANCE * (direct + image)
    assert_unbiased(radiance, exact, relvar_total, 16)


def glass_slab(floor_albedo, patch=None):
    """The rig with a glass slab (eta 1.5, 1.2 x 1.2 x 0.1) at height 0.5 over the floor;
    `patch` (x, y, half-side): a black square just above the floor carrying an
    irradiance meter (the reference sees only light that reaches the floor)."""
    T = mi.ScalarTransform4f
    scene = floor_and_light(floor_albedo)
    scene['slab'] = {'type': 'cube', 'to_world': T().translate([0, 0, 0.5]).scale([0.6, 0.6, 0.05]),
                     'bsdf': {'type': 'dielectric', 'int_ior': 1.5}}
    if patch is not None:
        x, y, half = patch
        scene['patch'] = {
            'type': 'rectangle', 'to_world': T().translate([x, y, 1e-3]).scale(half),
            'bsdf': {'type': 'diffuse', 'reflectance': 0.0},
            'sensor': {'type': 'irradiancemeter',
                       'film': {'type': 'hdrfilm', 'width': 1, 'height': 1,
                                'rfilter': {'type': 'box'}, 'pixel_format': 'rgb'}}}
    return mi.load_dict(scene)


def test05_glass_slab_over_a_floor_against_path(variants_ad_rgb):
    # The light reaches the floor under the slab only through two refractions: emitter
    # sampling finds none of it. Reference: path (max_depth -1) through an irradiance
    # meter on a patch of the floor (the mean irradiance over the patch), 8 renders of
    # 32768 spp with different seeds, their spread giving its standard error. The
    # surfels' mean over the patch has its own standard error (spread / sqrt(count)).
    # Bound: 4 combined standard errors.
    cloud = mi_pcb.bake(glass_slab(FLOOR_ALBEDO), surfels=20000, light_samples=16)
    p, radiance = floor_radiance(cloud)
    for x, y, half in ((0.0, 0.0, 0.25), (0.45, 0.3, 0.15)):
        scene = glass_slab(0.0, (x, y, half))
        path = mi.load_dict({'type': 'path'})
        reference = np.array([np.array(mi.render(scene, integrator=path, spp=32768,
                                                 seed=seed)).ravel()[0] for seed in range(8)])
        inside = (np.abs(p[:, 0] - x) < half) & (np.abs(p[:, 1] - y) < half)
        irradiance = radiance[inside, 0] * np.pi / FLOOR_ALBEDO
        standard_error = np.hypot(reference.std(ddof=1) / np.sqrt(8),
                                  irradiance.std(ddof=1) / np.sqrt(inside.sum()))
        assert abs(irradiance.mean() - reference.mean()) < 4 * standard_error, \
            (x, y, irradiance.mean(), reference.mean(), standard_error)


def test06_camera_sees_the_light_a_mirror_throws_on_the_floor(variants_ad_rgb):
    # The camera's own view of test04's floor, beside the mirror: its direct light (the
    # `direct` AOV) is rho L (F_light + F_image), the image's part reachable only by a
    # BSDF sample that meets the mirror (emitter sampling's shadow ray stops there; it
    # was missing: 26 % of this patch's light). An orthographic camera below the light
    # sees the patch x in [0.1, 0.5], |y| < 0.2; exact values at 4 x 4 points per pixel.
    # Tolerance: 4 standard deviations of the mean over 16 x 16 pixels x 64 spp, each
    # sample one emitter sample (relative variance below 1, test01) and one cosine
    # sample of the image (rho L or 0: a Bernoulli of p = F_image), about 1.5 %.
    res, spp = 16, 64
    scene = floor_beside_a_mirror()
    scene['sensor'] = orthographic_view(0.2, res, centre=(0.3, 0.0))
    pcb = mi.load_dict({'type': 'pcb', 'surfels': 3000, 'aovs': 'direct'})
    image = np.array(mi.render(mi.load_dict(scene), integrator=pcb, spp=spp, seed=1))
    direct_aov = image[..., -3:].mean(axis=(0, 1))
    # The points the pixels cover (any orientation: the exact mean is over the patch).
    t = (np.arange(4 * res) + 0.5) / (4 * res) * 0.4 - 0.2
    x, y = np.meshgrid(0.3 + t, t)
    light, mirror_image = light_and_its_image(np.stack([x.ravel(), y.ravel()], 1))
    exact = FLOOR_ALBEDO * LIGHT_RADIANCE * (light + mirror_image).mean()
    n = res * res * spp
    sigma = FLOOR_ALBEDO * LIGHT_RADIANCE * np.sqrt(
        (light.mean() ** 2 + mirror_image.mean() * (1 - mirror_image.mean())) / n)
    assert mirror_image.mean() > 0.3 * light.mean()   # the mirror's part is large here
    assert np.all(np.abs(direct_aov - exact) < 4 * sigma), (direct_aov, exact, sigma)


def test07_the_mirrors_part_is_kept_apart_and_left_out_at_max_depth_3(variants_ad_rgb):
    # test04's floor: the caustic part of each surfel's light (by way of the mirror) is
    # rho L F_image, the rest rho L F_light (closed forms, unbiased within 4 standard
    # errors). A path by way of a surfel's caustic light is camera hit, surfel, mirror,
    # emitter: four vertices, so pcb at max_depth 3 leaves it out and keeps it at 4 and
    # -1 (path's own rule for the longest path).
    scene = mi.load_dict(floor_beside_a_mirror())
    cloud = mi_pcb.bake(scene, surfels=12000, light_samples=16)
    floor = on_floor(cloud)
    p, radiance, caustic = (a[floor] for a in (cloud.positions, cloud.radiance,
                                                   cloud.caustic))
    direct, image = light_and_its_image(p)
    relvar = np.interp(np.arange(len(p)), np.arange(0, len(p), 16),
                       light_quadrature(p[::16] - [1, 0, 0])[1])
    seen = image > 0.02   # where the image is in view (a Bernoulli's relvar (1 - F) / F)
    assert_unbiased(caustic[seen], FLOOR_ALBEDO * LIGHT_RADIANCE * image[seen],
                    (1 - image[seen]) / image[seen], 16)
    assert_unbiased(radiance - caustic, FLOOR_ALBEDO * LIGHT_RADIANCE * direct, relvar, 16)
    for max_depth, keeps in ((3, False), (4, True), (-1, True)):
        pcb = mi.load_dict({'type': 'pcb', 'surfels': 12000, 'max_depth': max_depth,
                            'cache': ''})
        cloud_of_pcb, solution = pcb.cloud_and_solution(scene)
        device = cloud_of_pcb.device()
        if max_depth == 3:   # no bounce at max_depth 3: the solution is the direct light
            expected = device.radiance - (0.0 if keeps else device.caustic)
            assert np.allclose(np.array(solution.radiance), np.array(expected), atol=1e-6)
        else:
            assert dr.all(dr.max(solution.radiance - device.radiance) >= -1e-6)


#: test08-test10: point lights (x, y, z, intensity) over test01's floor, and a camera
#: looking down on the patch |x|, |y| < POINT_PATCH of it.
POINT_LIGHTS = ((-0.6, -0.5, 0.7, 1.0), (0.5, -0.4, 1.1, 3.0), (0.2, 0.6, 0.5, 0.5),
                (-0.3, 0.3, 1.4, 6.0))
POINT_PATCH = 0.5


def floor_under_point_lights(lights=POINT_LIGHTS, res=None):
    """test01's floor under point lights, seen from above by an orthographic camera of
    res x res pixels (box filter) where `res` is given (a dict)."""
    scene = {'type': 'scene',
             'floor': {'type': 'rectangle', 'bsdf': {'type': 'diffuse',
                                                     'reflectance': FLOOR_ALBEDO}}}
    for i, (x, y, z, intensity) in enumerate(lights):
        scene[f'light{i}'] = {'type': 'point', 'position': [x, y, z], 'intensity': intensity}
    if res is not None:
        scene['sensor'] = orthographic_view(POINT_PATCH, res)
    return scene


def orthographic_view(half, res, centre=(0.0, 0.0)):
    """An orthographic camera looking down on the floor square of half-side `half`."""
    x, y = centre
    return {'type': 'orthographic',
            'to_world': mi.ScalarTransform4f().look_at([x, y, 0.5], [x, y, 0], [0, 1, 0])
            @ mi.ScalarTransform4f().scale([half, half, 1]),
            'sampler': {'type': 'independent'},
            'film': {'type': 'hdrfilm', 'width': res, 'height': res,
                     'rfilter': {'type': 'box'}}}


def point_light_radiance(xy, lights=POINT_LIGHTS):
    """Exact direct radiance of the floor at points `xy` (N, 2): rho / pi sum I cos / r^2."""
    total = 0.0
    for x, y, z, intensity in lights:
        r2 = (xy[:, 0] - x) ** 2 + (xy[:, 1] - y) ** 2 + z * z
        total = total + intensity * z / r2 ** 1.5
    return FLOOR_ALBEDO / np.pi * total


def pixel_points(res, half, sub=8, centre=(0.0, 0.0)):
    """sub x sub points in each pixel of an orthographic view (res x res over the square
    of half-side `half`), shaped (res, res, sub * sub, 2), rows from the top (+y)."""
    t = (np.arange(res * sub) + 0.5) / (res * sub) * 2 * half - half
    x, y = np.meshgrid(centre[0] + t, centre[1] - t)
    points = np.stack([x, y], -1).reshape(res, sub, res, sub, 2)
    return points.transpose(0, 2, 1, 3, 4).reshape(res, res, sub * sub, 2)


def test08_every_surfel_samples_every_emitter(variants_ad_rgb):
    # 20 point lights and light_samples 16: the count is raised to 20, so the stratified
    # set picks each light once and every floor surfel's light is exact up to where on
    # its disc each light was sampled (spread_point): rho / pi sum I cos / r^2, each
    # light's term within the most it varies over the disc (read on a polar grid of the
    # disc: the terms are smooth and the disc small). With 16 samples four lights went
    # unsampled per surfel (many_lights' 64 lights: its surfels' light 2.3x RMS off).
    rng = np.random.default_rng(3)
    lights = [(x, y, z, i) for x, y, z, i in zip(rng.uniform(-1, 1, 20), rng.uniform(-1, 1, 20),
                                                 rng.uniform(0.5, 1.5, 20),
                                                 rng.uniform(0.5, 4, 20))]
    scene = mi.load_dict(floor_under_point_lights(lights))
    assert mi_pcb.direct_light.light_sample_count(scene, 16) == 20
    cloud = mi_pcb.bake(scene, surfels=4000, light_samples=16)
    floor = on_floor(cloud)
    p, radiance = cloud.positions[floor], cloud.radiance[floor]
    radius = np.sqrt(np.asarray(cloud.areas)[floor] / np.pi)
    exact = point_light_radiance(p[:, :2], lights)
    spread = sum(disc_spread(lambda xy: point_light_radiance(xy, [light]), p[:, :2], radius)
                 for light in lights)
    assert np.all(np.abs(radiance[:, 0] - exact) <= spread + 1e-4 * exact), \
        (np.abs(radiance[:, 0] - exact) / spread).max()


def test09_emitter_samples_stratify_over_the_emitters(variants_ad_rgb):
    # The camera's view of the floor under four point lights: with emitter_samples 0 (one
    # per emitter: four) each camera sample's direct light is exact at its point, so a
    # pixel's `direct` AOV is the exact radiance averaged over the pixel's samples:
    # within 5 standard errors of the exact radiance's spread over the pixel (8 x 8 points
    # each), 1 / sqrt(spp) of it. With one emitter sample a sample picks one light (the
    # estimate unbiased, but 50 % noisy), far outside that and right in the mean.
    res, spp = 16, 64
    exact = point_light_radiance(pixel_points(res, POINT_PATCH).reshape(-1, 2)) \
        .reshape(res, res, -1)
    tolerance = 5 * exact.std(axis=2) / np.sqrt(spp) + 1e-5 * exact.mean(axis=2)
    scene = mi.load_dict(floor_under_point_lights(res=res))
    for count in (0, 1):
        pcb = mi.load_dict({'type': 'pcb', 'surfels': 2000, 'aovs': 'direct',
                            'emitter_samples': count})
        image = np.array(mi.render(scene, integrator=pcb, spp=spp, seed=1))[..., -3]
        error = np.abs(image - exact.mean(axis=2))
        if count == 0:
            assert np.all(error < tolerance), (error / tolerance).max()
        else:
            assert np.mean(error > tolerance) > 0.9
            ratio = image / exact.mean(axis=2)
            assert abs(ratio.mean() - 1) < 4 * ratio.std() / res, ratio.mean()


def test10_emitter_samples_weighted_against_the_bsdf_sample(variants_ad_rgb):
    # The camera's view of test01's floor under its square light, emitter_samples 4: MIS
    # weights the four emitter samples against the one BSDF sample with the counts (the
    # weights sum to 1); without the count the BSDF sample's weight is too large (+8 % at
    # this patch). Per pixel, the `direct` AOV over rho L F (closed form, 8 x 8 points a
    # pixel): the ratios' mean within 4 standard errors of 1.
    res, spp = 16, 16
    scene = mi.load_dict(dict(floor_and_light(), sensor=orthographic_view(0.4, res)))
    pcb = mi.load_dict({'type': 'pcb', 'surfels': 2000, 'aovs': 'direct',
                        'emitter_samples': 4})
    image = np.array(mi.render(scene, integrator=pcb, spp=spp, seed=2))[..., -3]
    points = pixel_points(res, 0.4).reshape(-1, 2)
    exact = FLOOR_ALBEDO * LIGHT_RADIANCE * rectangle_form_factor(
        points, -LIGHT_HALF, LIGHT_HALF, -LIGHT_HALF, LIGHT_HALF, LIGHT_HEIGHT)
    ratio = image / exact.reshape(res, res, -1).mean(axis=2)
    assert abs(ratio.mean() - 1) < 4 * ratio.std() / res + 1e-4, (ratio.mean(), ratio.std())


def floor_irradiance(cloud, height=0.0):
    """Floor surfels (z = `height`, facing up): positions, irradiance (pi radiance /
    albedo) and areas."""
    floor = on_floor(cloud, height)
    return (cloud.positions[floor], np.pi * cloud.radiance[floor, 0] / cloud.albedo[floor, 0],
            np.asarray(cloud.areas)[floor])


@pytest.mark.parametrize('far', [0.0, 2e4])
def test11_a_shadow_edge_along_the_lattice_keeps_its_lit_area(variants_ad_rgb, far):
    # A floor quad (2 x 2) under a sun straight down, shaded by a cover 5 m above it over
    # x < 0.1 whose edge runs along the floor lattice's rows: the lit area is 1.8 exactly.
    # Lit at their centres alone, the surfels of the edge's row are lit or not as a
    # whole, and the area the cloud captures is off by up to half a row of cells (0.5 h L / 1.8,
    # 7.8-13 % at 68-205 floor surfels; measured +11, -6.2, -7.4, -4.8 %). Spread over
    # each surfel's disc (spread_point), a surfel's light is the mean over its disc: the
    # disc passes 7 % of the lattice's first harmonic (2 J1(x) / x at x = 2 sqrt(pi)),
    # under 0.9 %, and 64 samples a surfel over the edge's ~10 cells add about 0.2 %.
    # `far`: the whole scene moved 2e4 m up, where the surfels' rays start 0.15 m off
    # their surface (float32's spacing), more than a disc's radius (0.08-0.14 m): the
    # spread must still find the floor under its points. (Mitsuba's shadow rays start
    # 1.8 m past their origin there: the cover lies farther.)
    scene = mi.load_dict({'type': 'scene', 'floor': quad_mesh(-1, 1, -1, 1, far),
                          'cover': quad_mesh(-1.5, 0.1, -1.5, 1.5, far + 5),
                          'sun': {'type': 'directional', 'direction': [0, 0, -1],
                                  'irradiance': 1.0}})
    for count in (150, 200, 300, 450):
        _, irradiance, areas = floor_irradiance(mi_pcb.bake(scene, surfels=count,
                                                            light_samples=64), far)
        assert np.sum(irradiance * areas) == pytest.approx(1.8, rel=0.015), (count, far)


def test12_light_samples_stay_out_of_a_box_standing_on_the_floor(variants_ad_rgb):
    # A box (0.6 m) standing on a floor under a sun straight down: every floor surfel
    # whose centre lies outside the box's foot is fully lit (irradiance 1). Their discs
    # reach under the box; a light sample spread there (spread_point) is in the box's
    # shade, so the way to it, along the floor, is tested and a blocked one keeps the
    # centre. Without that test the surfels beside the box read up to half dark.
    scene = mi.load_dict({'type': 'scene', 'floor': quad_mesh(-1, 1, -1, 1, 0),
                          'box': {'type': 'cube', 'to_world': mi.ScalarTransform4f()
                                  .translate([0.1, -0.05, 0.3]).scale(0.3)},
                          'sun': {'type': 'directional', 'direction': [0, 0, -1],
                                  'irradiance': 1.0}})
    p, irradiance, _ = floor_irradiance(mi_pcb.bake(scene, surfels=4000, light_samples=16))
    outside = (np.abs(p[:, 0] - 0.1) > 0.3) | (np.abs(p[:, 1] + 0.05) > 0.3)
    assert outside.sum() > 0.8 * len(p)
    assert irradiance[outside] == pytest.approx(1.0, rel=1e-4), irradiance[outside].min()


def annulus(inner, outer, z, segments=256):
    """A mesh ring between radii `inner` and `outer` (its polygon's corners on the circles)
    at height z, facing +z."""
    angle = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    ring = np.stack([np.cos(angle), np.sin(angle), np.zeros(segments)], -1)
    vertices = np.concatenate([ring * [inner, inner, 0], ring * [outer, outer, 0]]) + [0, 0, z]
    k = np.arange(segments)
    k1 = (k + 1) % segments
    faces = np.concatenate([np.stack([k, k + segments, k1 + segments], -1),
                            np.stack([k, k1 + segments, k1], -1)])
    return triangle_mesh(vertices, faces)


def test13_light_samples_stay_on_their_shape(variants_ad_rgb):
    # A floor disk (Mitsuba's shape: no edge lines) fully lit by a sun straight down, with
    # a ring over the plane just past its rim and a ground 1 mm under it: every floor
    # surfel's irradiance is 1. The discs of its rim reach past it, where the ring shades
    # the plane; a light sample spread there (spread_point) finds the ground, not the
    # floor, under it and keeps the centre. Sampled past the rim (no test of what lies
    # under the point, or only that something does), the rim's surfels read 0.44.
    scene = mi.load_dict({'type': 'scene',
                          'floor': {'type': 'disk',
                                    'bsdf': {'type': 'diffuse', 'reflectance': 0.5}},
                          'ring': annulus(1.0001, 3, 0.5),
                          'ground': quad_mesh(-3, 3, -3, 3, -0.001),
                          'sun': {'type': 'directional', 'direction': [0, 0, -1],
                                  'irradiance': 1.0}})
    _, irradiance, _ = floor_irradiance(mi_pcb.bake(scene, surfels=12000, light_samples=16))
    assert len(irradiance) > 500
    assert irradiance == pytest.approx(1.0, rel=1e-4), irradiance.min()


@pytest.mark.parametrize('checks', [31, 64])
def test14_a_texture_as_fine_as_the_lattice_keeps_its_mean_albedo(variants_ad_rgb, checks):
    # A checkerboard floor (0.1 and 0.9, mean 0.5) of 31 or 64 checks a side over 2 m,
    # with 1000 surfels: checks as wide as the surfels' spacing (6.3 cm) or half of it.
    # Coloured at their centres alone, the surfels read one texel each and the mean
    # albedo aliased to +18.9 % and -22.4 %. Each BSDF sample at its own point of the disc
    # (spread_point), the mean albedo is the texture's within the disc's residual (7 % of
    # the lattice's first harmonic: 1.6 %) and the 16 samples' noise over 1000 surfels
    # (about 0.3 %).
    scene = mi.load_dict({'type': 'scene',
                          'floor': {'type': 'rectangle', 'bsdf': {
                              'type': 'diffuse', 'reflectance': {
                                  'type': 'checkerboard', 'color0': 0.1, 'color1': 0.9,
                                  'to_uv': mi.ScalarTransform4f().scale([checks, checks, 1])}}},
                          'sun': {'type': 'directional', 'direction': [0, 0, -1],
                                  'irradiance': 1.0}})
    cloud = mi_pcb.bake(scene, surfels=1000, light_samples=16)
    assert np.mean(cloud.albedo[:, 0]) == pytest.approx(0.5, rel=0.025)
