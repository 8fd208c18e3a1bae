"""The pcb integrator: furnace (stiff case), references, AOVs, parameters."""

import os

import drjit as dr
import mitsuba as mi
import numpy as np
import pytest

from mi_pcb.images import read_exr
from mi_pcb.metrics import relmse
from mi_pcb.parameters import parameter
from mi_pcb.scenes import cornell_box

import enclosure
from paths import REFERENCES, SCENES


def furnace(rho):
    """Camera at the centre of a closed diffuse enclosure of albedo rho emitting 1
    inwards (tests/enclosure.py)."""
    return enclosure.furnace({'type': 'diffuse', 'reflectance': rho})


@pytest.mark.parametrize('rho, tolerance', [(0.5, 0.01), (0.9, 0.02), (0.99, 0.05)])
def test01_furnace_converged(variants_ad_rgb, rho, tolerance):
    # Radiance Le / (1 - rho) everywhere; energy lost between discs is multiplied by
    # 1 / (1 - rho) here, and the bounces need the closed-form tail to finish.
    integrator = mi.load_dict({'type': 'pcb', 'surfels': 5000, 'light_samples': 4})
    image = np.array(mi.render(furnace(rho), integrator=integrator, spp=4))
    assert np.all(np.isfinite(image))
    assert image.mean() == pytest.approx(1.0 / (1.0 - rho), rel=tolerance)
    assert image.min() > 0
    solution = integrator.bounce_solution()
    assert solution.tail and solution.bounces < 20


@pytest.mark.parametrize('max_depth', [1, 2, 3, 5])
def test02_furnace_at_fixed_depth_matches_path(variants_ad_rgb, max_depth):
    # Le * sum(rho^k for k < max_depth), as path gives.
    rho = 0.9
    expected = sum(rho ** k for k in range(max_depth))
    scene = furnace(rho)
    image = np.array(mi.render(scene, integrator=mi.load_dict(
        {'type': 'pcb', 'max_depth': max_depth, 'surfels': 5000, 'light_samples': 4}), spp=4))
    assert image.mean() == pytest.approx(expected, rel=0.01)
    path = np.array(mi.render(scene, integrator=mi.load_dict(
        {'type': 'path', 'max_depth': max_depth}), spp=64))
    assert path.mean() == pytest.approx(expected, rel=0.01)


@pytest.mark.slow
@pytest.mark.parametrize('scene_name', ['cornell_box', 'bleeding_room'])
@pytest.mark.parametrize('max_depth, tag', [(3, 'depth3'), (-1, 'full')])
def test03_matches_path_references(variants_ad_rgb, scene_name, max_depth, tag):
    # References: path, 16384 spp, 64x64 (scripts/make_references.py). Tolerances:
    # relMSE <= 0.005 and every channel's mean within 3 %, at the default settings
    # (64 spp clean the direct light; one of them gathers).
    ref = read_exr(os.path.join(REFERENCES, f'{scene_name}_{tag}_64.exr'))
    scene = mi.load_file(os.path.join(SCENES, f'{scene_name}.xml'), res=64)
    integrator = mi.load_dict({'type': 'pcb', 'max_depth': max_depth})
    image = np.array(mi.render(scene, integrator=integrator, spp=64))
    assert np.all(np.isfinite(image))
    assert relmse(image, ref) <= 0.005
    assert image.mean(axis=(0, 1)) == pytest.approx(ref.mean(axis=(0, 1)), rel=0.03)


def test04_aovs_split_the_image(variants_ad_rgb):
    scene = mi.load_file(os.path.join(SCENES, 'cornell_box.xml'), res=24)
    integrator = mi.load_dict({'type': 'pcb', 'max_depth': 3, 'surfels': 8000,
                               'hide_emitters': True, 'aovs': 'direct,indirect,ao,cost'})
    out = np.array(mi.render(scene, integrator=integrator, spp=4))
    assert out.shape == (24, 24, 3 + 3 + 3 + 1 + 1)
    rgb, direct, indirect, ao, cost = out[..., :3], out[..., 3:6], out[..., 6:9], \
        out[..., 9], out[..., 10]
    # With emitters hidden, the image is direct + indirect.
    assert np.allclose(rgb, direct + indirect, rtol=1e-4, atol=1e-6)
    assert np.all((ao >= 0) & (ao <= 1.0 + 1e-5)) and 0.05 < ao.mean() < 0.6
    assert cost.min() > 0 and np.all(indirect >= 0)


def test05_gather_samples_only_change_noise(variants_ad_rgb):
    scene = mi.load_file(os.path.join(SCENES, 'cornell_box.xml'), res=48)
    means = []
    for gather_samples in (1, 8):
        integrator = mi.load_dict({'type': 'pcb', 'max_depth': 3, 'surfels': 8000,
                                   'gather_samples': gather_samples, 'aovs': 'indirect'})
        means.append(np.array(mi.render(scene, integrator=integrator, spp=8))[..., 3:6].mean())
    # 2304 pixels: the mean of one gather per pixel is within 3 % of eight's.
    assert means[0] == pytest.approx(means[1], rel=0.03)


def test06_parameters_are_validated(variants_ad_rgb):
    for props, name in (({'max_depth': 0}, 'max_depth'), ({'raster_res': 1}, 'raster_res'),
                        ({'max_solid_angle': -0.1}, 'max_solid_angle'),
                        ({'gather_samples': 0}, 'gather_samples'),
                        ({'aovs': 'depth'}, 'aovs'),
                        ({'bounce_tolerance': 2.0}, 'bounce_tolerance'),
                        ({'max_bounces': 0}, 'max_bounces'), ({'surfel_mode': 'x'}, 'surfel_mode')):
        with pytest.raises(RuntimeError, match=f"'{name}'"):
            mi.load_dict(dict({'type': 'pcb'}, **props))
    text = str(mi.load_dict({'type': 'pcb', 'max_depth': 4}))
    assert 'max_depth = 4' in text and "raster_res = %d" % parameter('pcb', 'raster_res').default in text


def open_scene(**shapes):
    """A camera looking at `shapes` under a constant environment of radiance 1."""
    return mi.load_dict(dict({
        'type': 'scene',
        'sensor': {'type': 'perspective', 'fov': 45,
                   'to_world': mi.ScalarTransform4f().look_at([0, 0, 4], [0, 0, 0], [0, 1, 0]),
                   'film': {'type': 'hdrfilm', 'width': 16, 'height': 16}},
        'sky': {'type': 'constant', 'radiance': 1.0}}, **shapes))


def test07_scenes_with_nothing_to_gather(variants_ad_rgb):
    # No shapes: the environment alone, exactly, and no point cloud is baked.
    integrator = mi.load_dict({'type': 'pcb', 'surfels': 2000})
    image = np.array(mi.render(open_scene(), integrator=integrator, spp=4))
    assert np.allclose(image, 1.0, atol=1e-6) and integrator.cloud() is None
    # A glass sphere: no surface sends the cloud's light (glass has no smooth lobe), so no
    # cloud is baked and no gather runs; the camera rays follow the glass to the
    # environment (no absorption: radiance 1).
    integrator = mi.load_dict({'type': 'pcb', 'surfels': 2000})
    glass = {'type': 'sphere', 'bsdf': {'type': 'dielectric'}}
    image = np.array(mi.render(open_scene(ball=glass), integrator=integrator, spp=16))
    assert integrator.cloud() is None and integrator.bounce_solution() is None
    assert image.mean() == pytest.approx(1.0, rel=0.01) and np.all(np.isfinite(image))
    # A black sphere: as path renders it (a black disc on the sky), within pixel noise.
    black = {'type': 'sphere', 'bsdf': {'type': 'diffuse', 'reflectance': 0.0}}
    scene = open_scene(ball=black)
    pcb = np.array(mi.render(scene, integrator=integrator, spp=64))
    path = np.array(mi.render(scene, integrator=mi.load_dict({'type': 'path'}), spp=64))
    assert np.abs(pcb - path).mean() < 0.01
    # max_depth 2 (direct light only): no bake.
    integrator = mi.load_dict({'type': 'pcb', 'max_depth': 2})
    mi.render(scene, integrator=integrator, spp=4)
    assert integrator.cloud() is None


@pytest.mark.parametrize('gather_spacing', [1, 4])
def test08_pass_split_renders_the_same_image(variants_ad_rgb, gather_spacing):
    # Mitsuba splits a render into passes (`samples_per_pass`, or by itself past 2^32
    # samples); each pass's wavefront holds spp_pass samples per pixel, and pcb must
    # share a pixel's gather among the samples of that pixel (and find its grid pixels
    # in sparse mode) in the wavefront actually traced, not the total spp's.
    d = mi.cornell_box()
    d['sensor']['film'].update(width=24, height=24, rfilter={'type': 'box'})
    scene = mi.load_dict(d)
    images = []
    for samples_per_pass in (None, 2):
        props = {'type': 'pcb', 'surfels': 4000, 'aovs': 'indirect', 'max_depth': 3,
                 'gather_spacing': gather_spacing}
        if samples_per_pass:
            props['samples_per_pass'] = samples_per_pass
        images.append(np.array(mi.render(scene, integrator=mi.load_dict(props), spp=8))[..., 3:6])
    if gather_spacing == 1:
        for indirect in images:
            # Two horizontal neighbours share a value only by taking one pixel's gather
            # (the wrong pixel's, when the pass's spp is taken for the total's).
            lit = indirect[:, 1:].sum(-1) > 0
            same = np.all(indirect[:, 1:] == indirect[:, :-1], axis=-1) & lit
            assert same.mean() < 0.02
    # Both are unbiased estimates of each pixel's indirect light (one gather point per
    # pixel against four): their image means agree within 4 standard errors of the
    # per-pixel difference.
    diff = (images[1] - images[0]).sum(-1)
    assert abs(diff.mean()) <= 4 * diff.std() / np.sqrt(diff.size)


@pytest.mark.parametrize('bsdf', [
    {'type': 'blendbsdf', 'weight': 0.5, 'bsdf_0': {'type': 'conductor'},
     'bsdf_1': {'type': 'diffuse', 'reflectance': 0.8}},
    {'type': 'plastic', 'diffuse_reflectance': 0.85}])
def test09_delta_lobe_of_a_mixed_bsdf_carries_the_clouds_light(variants_ad_rgb, bsdf):
    # A furnace whose BSDF mixes a delta lobe (a perfect mirror blended with a diffuse
    # lobe; plastic's coat) with a diffuse one: the delta lobe reflects the cloud's
    # light too. Without it pcb gave 4.69 for path's 8.41 (blend) and 6.95 for 7.36
    # (plastic) in the analytic sphere; with it, in the icosphere, 8.25 for 8.39 and
    # 7.18 for 7.33. Tolerance: the sphere furnace's energy loss at this albedo (about 0.88:
    # test01 allows 2 % at 0.9) plus path's noise at 256 spp (under 0.5 %): 3 %.
    scene = enclosure.furnace(bsdf)
    image = np.array(mi.render(scene, integrator=mi.load_dict(
        {'type': 'pcb', 'surfels': 5000, 'light_samples': 8}), spp=16))
    path = np.array(mi.render(scene, integrator=mi.load_dict(
        {'type': 'path', 'max_depth': 100}), spp=256))
    assert image.mean() == pytest.approx(path.mean(), rel=0.03)


@pytest.mark.parametrize('scene_name, spp, gather_samples, gather_spacing, lattice, '
                         'extra_kernels, extra_launches',
                         [('cornell', 4, 4, 1, False, 0, 0), ('cornell', 4, 1, 1, False, 5, 8),
                          ('cornell', 4, 1, 4, False, 5, 8), ('cornell', 1, 1, 4, False, 4, 7),
                          ('cornell', 4, 1, 4, True, 5, 8), ('cornell', 1, 1, 4, True, 5, 8),
                          ('env_map', 4, 1, 1, False, 5, 8), ('env_map', 4, 1, 4, False, 5, 8)])
def test10_kernel_launches(variants_ad_rgb, scene_name, spp, gather_samples, gather_spacing,
                           lattice, extra_kernels, extra_launches):
    # With its cloud in hand, a render compiles what path's does (one kernel for the
    # samples, one to develop the film) and, when not every sample gathers, a grid of
    # gathers (every pixel with gather_spacing 1): the per-lane state, the grid's
    # gathers, the interpolation (deciding which samples gather themselves) and their
    # own gathers. With several samples a pixel, one kernel more: it decides which of a
    # pixel's samples that gather themselves gather for the others (all of
    # ALONE_ROUNDS' rounds at once, from the samples' geometry), so that every own
    # gather of the render runs in one launch. Nothing is evaluated once per field of
    # an interaction.
    # Launches of every kind (memsets, vcall data 'Aggregate's, compactions, block
    # reductions), against path's own (its memsets, one Aggregate, the film's block
    # reduction): no memset of pcb's own (opaque sizes are made once, not per gather), and
    # an Aggregate only before kernels that call BSDFs (the BSDF facts that decide how a
    # lane gathers are evaluated with the per-lane state): the per-lane state
    # (Aggregate + JIT), the grid's gathers and the interpolation (JIT each), with spp > 1
    # the choice of gatherers (JIT), a Compress and the own gathers (Aggregate + JIT).
    # Before the choice was made at once (c3055f6's code, llvm) these were 10, 10, 4, 11
    # and 11 more kernels and 16, 16, 7, 18 and 18 more launches than path's 12 (a round
    # of gathers each of ALONE_ROUNDS, with a kernel to pick each round's gatherers and
    # one to hand their gathers out); at commit c066293, 3, 6, 17, 17, 25 and 20 more.
    # With gather_lattice the lattice points that lanes ask for are found with the choice
    # of gatherers (with one sample a pixel, in one kernel more) and gather with the own
    # gathers.
    if scene_name == 'cornell':
        scene = cornell_box(32)
    else:
        scene = mi.load_file(os.path.join(SCENES, 'env_map.xml'), res=16)
    pcb = mi.load_dict({'type': 'pcb', 'surfels': 2000, 'gather_samples': gather_samples,
                        'gather_spacing': gather_spacing, 'gather_lattice': lattice,
                        'max_depth': 3})
    kernels, launches = {}, {}
    for name, integrator in (('path', mi.load_dict({'type': 'path', 'max_depth': 3})),
                             ('pcb', pcb)):
        mi.render(scene, integrator=integrator, spp=spp)  # bake, compile
        dr.sync_thread()
        dr.set_flag(dr.JitFlag.KernelHistory, True)
        dr.kernel_history_clear()
        dr.eval(mi.render(scene, integrator=integrator, spp=spp))
        dr.sync_thread()
        history = dr.kernel_history()
        dr.set_flag(dr.JitFlag.KernelHistory, False)
        kernels[name] = sum(k['type'] == dr.KernelType.JIT for k in history)
        launches[name] = len(history)
    assert kernels['pcb'] == kernels['path'] + extra_kernels
    if mi.variant().startswith('llvm'):
        assert launches['pcb'] <= launches['path'] + extra_launches


@pytest.mark.parametrize('key, groups', [
    ('light.emitter.radiance.value', ['light']),
    ('white.reflectance.value', ['material']),
    ('vertex_positions', ['geometry']),
    ('light.to_world', ['geometry'])])
def test11_scene_edits_reach_the_next_render(variants_ad_rgb, key, groups):
    # An edit through mi.traverse reaches the next render through a new cloud: light
    # radiance x4 scales the whole image x4 (light is linear in it; same seed, same
    # samples); every white reflectance x0.5 at least halves the light bounced off the
    # white walls; shrinking a mesh or moving the light changes the indirect light.
    scene = mi.load_file(os.path.join(SCENES, 'cornell_box.xml'), res=16)
    pcb = mi.load_dict({'type': 'pcb', 'surfels': 3000, 'max_depth': 3, 'aovs': 'indirect',
                        'light_samples': 4})
    before = np.array(mi.render(scene, integrator=pcb, spp=4, seed=0))
    first_cloud = pcb.cloud()
    params = mi.traverse(scene)
    key = next(k for k in params.keys() if k.endswith(key))
    if key.endswith('to_world'):
        params[key] = mi.Transform4f().translate([0.0, -0.3, 0.0]) @ params[key]
    else:
        params[key] = params[key] * {'light': 4.0, 'material': 0.5, 'geometry': 0.8}[groups[0]]
    params.update()
    after = np.array(mi.render(scene, integrator=pcb, spp=4, seed=0))
    assert pcb.cloud() is not first_cloud and pcb.cloud_report()['changes'] == groups
    indirect_ratio = after[..., 3:6].sum() / before[..., 3:6].sum()
    if groups == ['light']:
        assert indirect_ratio == pytest.approx(4.0, rel=1e-3)
        assert after[..., :3].sum() / before[..., :3].sum() == pytest.approx(4.0, rel=1e-3)
    elif groups == ['material']:
        assert indirect_ratio < 0.75
    else:
        assert abs(indirect_ratio - 1.0) > 0.01
    # Materials and lights relight the surfels in place (no placement, no octree): the
    # image of a full bake of the edited scene, up to the order of float sums.
    relit = groups != ['geometry']
    assert ('sampling' in pcb.timings) != relit and ('octree' in pcb.timings) != relit
    fresh = mi.load_dict({'type': 'pcb', 'surfels': 3000, 'max_depth': 3, 'aovs': 'indirect',
                          'light_samples': 4})
    assert relmse(np.array(mi.render(scene, integrator=fresh, spp=4, seed=0)), after) < 1e-5
    # No edit: the cloud is kept.
    cloud = pcb.cloud()
    mi.render(scene, integrator=pcb, spp=4, seed=0)
    assert pcb.cloud() is cloud


def floor_and_box(to_world, res, sampler, box_to_world):
    """A box (cube under `box_to_world`, albedo 0.8) on a floor (albedo 0.5) under the sky,
    seen by an orthographic camera (`to_world`, res x res, a box filter, `sampler`)."""
    return mi.load_dict({
        'type': 'scene',
        'sensor': {'type': 'orthographic', 'to_world': to_world,
                   'film': {'type': 'hdrfilm', 'width': res, 'height': res,
                            'rfilter': {'type': 'box'}},
                   'sampler': sampler},
        'floor': {'type': 'rectangle', 'bsdf': {'type': 'diffuse', 'reflectance': 0.5},
                  'to_world': mi.ScalarTransform4f().rotate([1, 0, 0], -90).scale(3)},
        'box': {'type': 'cube', 'bsdf': {'type': 'diffuse', 'reflectance': 0.8},
                'to_world': box_to_world},
        'light': {'type': 'constant', 'radiance': 1.0}})


def floor_and_box_seen_from_above():
    """A box on a floor under an orthographic camera looking down (37x37, one sample at
    each pixel's centre): positions on a plane are linear in the pixel."""
    return floor_and_box(
        mi.ScalarTransform4f().look_at([0, 5, 0], [0, 0, 0], [0, 0, 1])
        @ mi.ScalarTransform4f().scale([2, 2, 1]), 37,
        # Pixel centres: positions exactly linear in the pixel.
        {'type': 'stratified', 'sample_count': 1, 'jitter': False},
        mi.ScalarTransform4f().translate([0.3, 0.5, -0.2]).scale(0.5))


def stand_in_result(radiance, active, nearness=None):
    """A GatherResult of a stand-in gather: `radiance` where `active`, no occlusion, no
    cost, and `nearness` (a number, or None: not said)."""
    from mi_pcb.gather import GatherResult
    width = dr.width(radiance)
    return GatherResult(radiance=dr.select(active, radiance, 0.0),
                        occlusion=dr.zeros(mi.Float, width), cost=dr.zeros(mi.UInt32, width),
                        nearness=None if nearness is None else dr.full(mi.Float, nearness,
                                                                       width))


def linear_light_gather(nearness, own):
    """A stand-in for PcbIntegrator.gather_at whose light is linear in the position
    (1 + 0.1 x, 1 + 0.05 z, 1 + 0.1 y, times the albedo unless unit), saying `nearness`;
    it appends to `own` the width of every gather not at the grid (unit_albedo not
    True: own gathers, and the lattice's)."""
    def linear_light(self, si, ctx, device, solution, active, unit_albedo=False, kind=None):
        if unit_albedo is not True:     # True: the grid's gathers
            own.append(dr.width(si.p))
        albedo = dr.select(unit_albedo, 1.0, si.bsdf().eval_diffuse_reflectance(si, active))
        light = mi.Color3f(1.0 + 0.1 * si.p.x, 1.0 + 0.05 * si.p.z, 1.0 + 0.1 * si.p.y)
        return stand_in_result(albedo * light, active, nearness)
    return linear_light


@pytest.mark.parametrize('nearness', [None, 1e3, 0.0])
def test12_sparse_gathers_interpolate_exactly_on_planes(variants_ad_rgb, monkeypatch,
                                                         nearness):
    # A stand-in gather whose light is linear in the position: under an orthographic
    # camera looking down, positions on a plane are linear in the pixel, so bilinear
    # interpolation between grid points of one plane is exact. Near the box's edges a
    # cell holds grid points of the other surface. Where the gathers say what they saw
    # lies near (nearness 1e3: 1 mm off), or do not say (None), its pixels gather
    # themselves (exact too): none extrapolates from the grid points of one side, which
    # errs by the light's gradient times the distance. Where it lies far (nearness 0),
    # Ward's bound lets the grid points of one side lend their light at any distance and
    # contrast: the error is then the gradient (0.1 per metre) times the distance (cells
    # of 0.43 m), below MAX_CONTRAST.
    from mi_pcb.sparse_gather import MAX_CONTRAST

    alone = []     # lanes that gathered for themselves (not at grid points)
    linear_light = linear_light_gather(nearness, alone)

    scene = floor_and_box_seen_from_above()
    images = {}
    for spacing in (1, 4):
        pcb = mi.load_dict({'type': 'pcb', 'surfels': 2000, 'max_depth': 3,
                            'gather_spacing': spacing, 'aovs': 'indirect'})
        monkeypatch.setattr(type(pcb), 'gather_at', linear_light)
        alone.clear()
        images[spacing] = np.array(mi.render(scene, integrator=pcb, spp=1))[..., 3:6]
    dense, sparse = images[1], images[4]
    # The rest interpolate: of the pixels, 8.8 % gather themselves here where the gathers
    # saw something near or say nothing (the cells at the box's edges), 1.7 % where they
    # saw nothing near. A sparse gather that interpolated nowhere would gather at all.
    assert sum(alone) < 0.15 * 37 * 37
    error = np.abs(sparse - dense) / np.maximum(dense, 1e-6)
    assert dense.min() > 0.3                        # every pixel sees the floor or the box
    if nearness == 0.0:
        assert np.mean(error < 1e-4) > 0.85
        assert 1e-3 < error.max() <= MAX_CONTRAST  # some pixels were lent light
    else:
        assert error.max() < 1e-4


@pytest.mark.parametrize('nearness', [1e-3, 1e3])
def test13_noise_far_from_what_a_gather_saw_is_interpolated(variants_ad_rgb, monkeypatch,
                                                            nearness):
    # A stand-in gather whose light is noise: 1 +- 0.3 hashed from the position, as a
    # raster's error is hashed from its turn. Neighbouring grid points then differ by more
    # than MAX_CONTRAST almost everywhere. Where what the gathers saw lies far (1 km:
    # nearness 1e-3), light cannot vary that fast (an irradiance cache's bound), so the
    # difference is noise and the pixels interpolate: only the box's edges gather alone
    # (under 15 % of the pixels, as in test12). Where it lies near (1 mm), the difference
    # may be light and most pixels gather for themselves.
    from mi_pcb.gather import point_rotation

    alone = []

    def noisy_light(self, si, ctx, device, solution, active, unit_albedo=False, kind=None):
        if unit_albedo is not True:     # True: the grid's gathers
            alone.append(dr.width(si.p))
        level = 1.0 + 0.6 * (point_rotation(si.p) - 0.5)
        return stand_in_result(mi.Color3f(level), active, nearness)

    pcb = mi.load_dict({'type': 'pcb', 'surfels': 2000, 'max_depth': 3, 'gather_spacing': 4,
                        'aovs': 'indirect'})
    monkeypatch.setattr(type(pcb), 'gather_at', noisy_light)
    mi.render(floor_and_box_seen_from_above(), integrator=pcb, spp=1)
    if nearness < 1:
        assert sum(alone) < 0.15 * 37 * 37
    else:
        assert sum(alone) > 0.5 * 37 * 37


@pytest.mark.parametrize('gather_spacing', [1, 4])
def test14_samples_of_a_pixel_share_only_their_own_surfaces_gather(variants_ad_rgb, monkeypatch,
                                                                   gather_spacing):
    # A stand-in gather whose light is constant on each face of a box on a floor and
    # differs between them (it depends on the face's plane), seen at an angle with 16
    # jittered samples a pixel: pixels at the box's edges hold two or three faces. With
    # one gather per pixel (the grid's, or the pixel's own), each sample must take the
    # light of its own face, as when every sample gathers: a sample's indirect light
    # comes from its own surface. A pixel that lent its first sample's gather to all
    # of them gave the floor's samples there the box's light (the error is the light's
    # step, up to 0.7, times the share of the pixel).
    gathered = []

    def face_light(self, si, ctx, device, solution, active, unit_albedo=False, kind=None):
        gathered.append(dr.width(si.p))
        albedo = dr.select(unit_albedo, 1.0, si.bsdf().eval_diffuse_reflectance(si, active))
        n = si.n * dr.sign(si.wi.z)
        level = 1.0 + 0.5 * dr.dot(si.p, n) + 0.3 * n.x + 0.2 * n.z
        return stand_in_result(albedo * mi.Color3f(level), active, 1e3)

    scene = floor_and_box(
        mi.ScalarTransform4f().look_at([2, 4, 1.5], [0, 0, 0], [0, 1, 0])
        @ mi.ScalarTransform4f().scale([1.5, 1.5, 1]), 24,
        {'type': 'independent', 'sample_count': 16},
        mi.ScalarTransform4f().translate([0.1, 0.5, -0.2]).rotate([0, 1, 0], 30).scale(0.5))
    images = {}
    for samples, spacing in ((16, 1), (1, gather_spacing)):
        pcb = mi.load_dict({'type': 'pcb', 'surfels': 2000, 'max_depth': 3,
                            'gather_spacing': spacing, 'gather_samples': samples,
                            'aovs': 'indirect'})
        monkeypatch.setattr(type(pcb), 'gather_at', face_light)
        gathered.clear()
        images[samples] = np.array(mi.render(scene, integrator=pcb, spp=16))[..., 3:6]
    # The pixels share gathers: far fewer than one a sample.
    assert sum(gathered) < 0.3 * 24 * 24 * 16
    error = np.abs(images[1] - images[16])
    assert images[16].min() > 0.4 and error.max() < 1e-4


def test15_gather_samples_average_at_the_grid(variants_ad_rgb, monkeypatch):
    # A stand-in gather whose light is noise, 1 +- 0.3 hashed from the position (as a
    # raster's error is hashed from its turn; sd 0.6 / sqrt(12) = 0.173), far from what it
    # saw (the pixels interpolate), on a floor of albedo 0.5. A grid pixel that gathers at
    # its 9 samples (the stratified sampler's 3 x 3) keeps their mean: its noise falls to
    # 1/3, and the interpolation, linear and the same in both renders, passes that on
    # to the pixels (bound 0.5: the ratio's own sampling error over the 30 grid points
    # that the first 8 rows interpolate, about 1 / sqrt(60) relative, is 0.04). Its mean
    # stays 0.5: within 4 sd of the mean of 15 independent grid points (fewer than 30,
    # for the interpolation's weights), 4 x 0.5 x 0.173 / 3 / sqrt(15) = 0.03.
    from mi_pcb.gather import point_rotation

    def noisy_light(self, si, ctx, device, solution, active, unit_albedo=False, kind=None):
        level = 1.0 + 0.6 * (point_rotation(si.p) - 0.5)
        return stand_in_result(mi.Color3f(level), active, 1e-3)

    scene = floor_and_box_seen_from_above()
    floors = {}
    for samples in (1, 9):
        pcb = mi.load_dict({'type': 'pcb', 'surfels': 2000, 'max_depth': 3, 'gather_spacing': 4,
                            'gather_samples': samples, 'aovs': 'indirect'})
        monkeypatch.setattr(type(pcb), 'gather_at', noisy_light)
        image = np.array(mi.render(scene, integrator=pcb, spp=9))[..., 3]
        floors[samples] = image[:8, :]        # the rows of floor beside the box
    assert floors[9].mean() == pytest.approx(0.5, abs=0.03)
    assert floors[9].std() < 0.5 * floors[1].std()


def test16_samples_that_gather_alone_share_within_their_surface_and_group(variants_ad_rgb):
    # One pixel of six samples that gather alone: on planes A, B, C, A (again), D, all
    # diffuse, and a glossy one on a plane of its own. A stand-in gather marks what it
    # returns: 1 + x of the gatherer for irradiance (diffuse), 0.1 + x for a glossy
    # gather. The gatherers, as in rounds: A's first and the glossy sample (round 1), B
    # (round 2) and C (round 3, the last), for C and for D, which is left: ALONE_ROUNDS
    # is 3. The second sample on A shares A's gather; the glossy sample takes its own
    # whatever the round (a glossy sample took a diffuse neighbour's irradiance in the
    # last round before 658c035). All four gather in one launch.
    from mi_pcb import sparse_gather
    assert sparse_gather.ALONE_ROUNDS == 3
    x = [0.0, 0.1, 0.2, 0.03, 0.4, 0.5]
    normals = [[0, 0, 1], [1, 0, 0], [0, 1, 0], [0, 0, 1], [0.6, 0, 0.8], [0.7071, 0.7071, 0]]
    diffuse = mi.Bool([True, True, True, True, True, False])
    si = dr.zeros(mi.SurfaceInteraction3f, 6)
    si.p = mi.Point3f(x, [0.0] * 6, [0.0] * 6)
    si.sh_frame = mi.Frame3f(mi.Vector3f(*(list(c) for c in zip(*normals))))
    si.wi = mi.Vector3f(0, 0, 1)
    group = mi.UInt32(diffuse)
    n = mi.Vector3f(si.sh_frame.n)
    alone = mi.Bool([True] * 6)
    dr.eval(si, diffuse, group, n, alone)
    widths = []

    def gather_at(s, active, unit, kind):
        widths.append(dr.width(s.p))
        level = dr.select(unit, 1.0, 0.1) + s.p.x
        return stand_in_result(mi.Color3f(level), True)

    light, _, _ = sparse_gather.alone_gathers(si, n, alone, 6, diffuse, group, None,
                                              gather_at)
    assert widths == [4]       # every gather in one launch
    assert np.allclose(np.array(light)[0], [1.0, 1.1, 1.2, 1.0, 1.2, 0.6], atol=1e-6)


@pytest.mark.parametrize('spp', [3, 5, 16])
def test17_gatherers_match_their_slow_twin(variants_ad_rgb, spp):
    # The choice of the samples that gather for a pixel's others (sparse_gather._gatherers,
    # one kernel) equals gatherers_reference (numpy, one sample at a time) exactly, on
    # random pixels: samples alone or not, in two groups, on four planes through one
    # point (normals 0, 10, 60 and 90 degrees apart: some stand in for each other, some
    # not) with offsets on and off their planes. Every alone sample takes a gatherer of
    # its own pixel and group, alone itself and gathering for itself; some share one; at
    # most ALONE_ROUNDS gather per pixel and group, and a sample takes a gatherer that
    # does not stand in for it only where it is the last of them (16 samples hold more
    # surfaces than ALONE_ROUNDS gatherers: there some do).
    from mi_pcb import sparse_gather
    from mi_pcb.sparse_gather import ALONE_ROUNDS, NO_LANE, stands_in_reference
    rng = np.random.default_rng(spp)
    lanes = 64 * spp
    angle = np.radians(rng.choice([0.0, 10.0, 60.0, 90.0], lanes))
    n = np.stack([np.sin(angle), np.zeros(lanes), np.cos(angle)])
    p = rng.normal(size=(3, lanes)) * rng.choice([0.0, 1.0], (3, lanes))
    alone = rng.random(lanes) < 0.7
    group = rng.integers(0, 2, lanes).astype(np.uint32)
    args = (mi.Bool(alone), mi.UInt32(group), mi.Point3f(p), mi.Vector3f(n))
    source = np.array(sparse_gather._gatherers(*args, spp))
    assert np.array_equal(source, sparse_gather.gatherers_reference(*args, spp))
    lane = np.flatnonzero(alone)
    assert np.all(source[~alone] == NO_LANE)
    assert np.all(source[lane] // spp == lane // spp)
    assert np.all(alone[source[lane]]) and np.all(group[source[lane]] == group[lane])
    assert np.all(source[source[lane]] == source[lane])
    assert np.any(source[lane] != lane)
    gatherers = {}
    for j in lane:
        slot = gatherers.setdefault((j // spp, group[j]), [])
        if source[j] not in slot:
            slot.append(source[j])
    assert max(len(slot) for slot in gatherers.values()) <= ALONE_ROUNDS
    across = [j for j in lane
              if not stands_in_reference(p[:, source[j]], n[:, source[j]], p[:, j], n[:, j])]
    assert all(gatherers[(j // spp, group[j])].index(source[j]) == ALONE_ROUNDS - 1
               for j in across)
    assert across or spp < 16


@pytest.mark.parametrize('width, height, spp', [(9, 7, 1), (10, 6, 3), (1, 5, 2)])
def test18_lattice_points_asked_match_their_slow_twin(variants_ad_rgb, width, height, spp):
    # The lattice points a refined lane may take light from (sparse_gather._asked: each
    # lattice point asks the samples of the pixels around it) against the slow twin, where
    # each refined lane tells the corners of its cell: random refined lanes and lattice
    # points on films of odd and even sizes (a last row or column one pixel from the one
    # before it) and a film one pixel wide.
    from mi_pcb import sparse_gather
    rng = np.random.default_rng(width * height * spp)
    lanes = width * height * spp
    refined, able = mi.Bool(rng.random(lanes) < 0.3), mi.Bool(rng.random(lanes) < 0.9)
    dr.eval(refined, able)
    asked = np.array(sparse_gather._asked(refined, able, (width, height), spp))
    reference = sparse_gather.asked_reference(refined, able, (width, height), spp)
    assert reference.any()
    assert np.array_equal(asked, reference)


@pytest.mark.parametrize('nearness', [None, 1e3])
def test19_lattice_interpolates_exactly_on_planes_with_fewer_gathers(variants_ad_rgb,
                                                                    monkeypatch, nearness):
    # test12's linear light, gather_spacing 8, with gather_lattice: the samples the grid
    # cannot serve (cells at the box's edges, whose gathers saw something near or say
    # nothing) interpolate the 2-pixel lattice where their lattice cell lies on their
    # plane, which is exact for light linear on a plane; those at the edges still gather
    # themselves. The image equals every pixel gathering to float rounding (1e-4, as
    # test12), with fewer own and lattice gathers than own gathers without the lattice.
    own = []       # gathers not at the grid: own gathers (and the lattice's)
    linear_light = linear_light_gather(nearness, own)

    scene = floor_and_box_seen_from_above()
    images, gathers = {}, {}
    for spacing, lattice in ((1, False), (8, False), (8, True)):
        pcb = mi.load_dict({'type': 'pcb', 'surfels': 2000, 'max_depth': 3,
                            'gather_spacing': spacing, 'gather_lattice': lattice,
                            'aovs': 'indirect'})
        monkeypatch.setattr(type(pcb), 'gather_at', linear_light)
        own.clear()
        images[spacing, lattice] = np.array(mi.render(scene, integrator=pcb, spp=1))[..., 3:6]
        gathers[spacing, lattice] = sum(own)
    dense = images[1, False]
    for key in ((8, False), (8, True)):
        assert np.abs(images[key] - dense).max() / dense.min() < 1e-4
    assert 0 < gathers[8, True] < 0.8 * gathers[8, False]


@pytest.mark.parametrize('scene_name, spp, gather_spacing', [('cornell', 1, 8), ('cornell', 3, 3),
                                                             ('env_map', 2, 4)])
def test20_lattice_reads_only_gathers_that_ran(variants_ad_rgb, monkeypatch, scene_name, spp,
                                               gather_spacing):
    # The own gathers' index (sparse_gather.OwnGathers.index) is set only at the lanes
    # that gathered; the refined lanes read it at their lattice corners. Filled with a
    # sentinel instead of left unset, no read of a corner finds the sentinel: every corner
    # the final kernel interpolates was asked for (and gathered), with one and several
    # samples a pixel, a spacing of 3 (a grid cell of one lattice cell and a half) and the
    # environment's two kinds of gathers (env_map). The images are finite.
    from mi_pcb import sparse_gather
    sentinel = 0xFFFFFFF0

    class Filled:     # drjit, with empty arrays filled with the sentinel
        def __getattr__(self, name):
            return getattr(dr, name)

        @staticmethod
        def empty(dtype, size):
            return dr.full(dtype, sentinel, size)
    monkeypatch.setattr(sparse_gather, 'dr', Filled())
    reads, unset = [], []
    at = sparse_gather.OwnGathers.at

    def checked(self, lane, active):
        j = dr.gather(mi.UInt32, self.index, lane, active)
        reads.append(dr.count(active)[0])
        unset.append(dr.count(active & (j == sentinel))[0])
        return at(self, lane, active)
    monkeypatch.setattr(sparse_gather.OwnGathers, 'at', checked)
    scene = cornell_box(17) if scene_name == 'cornell' else \
        mi.load_file(os.path.join(SCENES, 'env_map.xml'), res=18)
    pcb = mi.load_dict({'type': 'pcb', 'surfels': 1500, 'max_depth': 3,
                        'gather_spacing': gather_spacing, 'gather_lattice': True})
    image = np.array(mi.render(scene, integrator=pcb, spp=spp))
    assert np.isfinite(image).all()
    assert len(reads) == 5 and sum(reads[1:]) > 0     # own gathers, then the 4 corners
    assert sum(unset) == 0
