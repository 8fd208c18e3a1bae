"""``mi-pcb diagnose``: numbers of the error budget that hold by construction."""

import argparse
import csv
import os

import mitsuba as mi
import numpy as np
import pytest

from mi_pcb import diagnose
from mi_pcb.images import write_exr
from mi_pcb.metrics import relmse

from paths import SCENES

CORNELL = os.path.join(SCENES, 'cornell_box.xml')


def path_reference(tmp_path, res, max_depth, spp):
    """A path render of the Cornell box, written as the EXR that --reference takes."""
    scene = mi.load_file(CORNELL, res=res)
    image = diagnose.render_passes(scene, mi.load_dict({'type': 'path', 'max_depth': max_depth}),
                                   spp, diagnose.REFERENCE_SEED)
    path = str(tmp_path / f'ref_{res}_{max_depth}.exr')
    write_exr(path, image)
    return path


def test01_camera_pass_is_pcb_without_its_gathered_light(variants_ad_rgb):
    # On the Cornell box every camera ray's first hit is diffuse (delta throughput 1),
    # so pcb's image minus its camera pass must be its `indirect` AOV. Both come from
    # float32 sums of terms up to the light's radiance (18.4): rounding ~1e-6.
    scene = mi.load_file(CORNELL, res=16, surfels=2000)
    props = diagnose.pcb_properties(scene.integrator(), 3)
    full = np.array(mi.render(scene, integrator=mi.load_dict(dict(props, aovs='indirect')),
                              spp=4, seed=0))
    camera = np.array(mi.render(scene, integrator=diagnose.camera_pass_integrator(props),
                                spp=4, seed=0))
    indirect = full[..., 3:6]
    assert indirect.max() > 0.05               # there is gathered light to account for
    assert np.abs(full[..., :3] - camera - indirect).max() < 1e-4


def test02_rows_split_the_error(variants_ad_rgb, tmp_path):
    # The direct row swaps the camera pass C for C_N, the indirect row pcb's indirect
    # light P - C for R - C_N: their two errors add up to the default's, pixel by pixel
    # (float64 sums of float32 images: rounding ~1e-6).
    ref = path_reference(tmp_path, 16, 3, 256)
    rows, images = diagnose.diagnose_scene(
        CORNELL, res=16, spp=4, max_depth=3, defines={'surfels': '1000'}, reference=ref,
        direct_spp=256, out_dir=str(tmp_path), log=print)
    r = images['reference']
    split = (images['direct'] - r) + (images['indirect'] - r)
    assert np.abs(split - (images['default'] - r)).max() < 1e-5
    by_source = {row['source']: row for row in rows}
    assert list(by_source) == list(diagnose.SOURCES)
    assert by_source['direct']['relmse_before'] == pytest.approx(relmse(images['default'], r))
    # The indirect row keeps only the camera pass's noise: C_s - C_N.
    noise = images['camera_pass'] - images['camera_pass_converged']
    assert by_source['indirect']['relmse_after'] == pytest.approx(
        float(np.mean(noise ** 2 / (r ** 2 + 0.01))), rel=1e-6)
    # Every cloud row draws the default's camera samples, so what it adds to the camera
    # pass is gathered light alone: never negative (diffuse box), where other samples
    # would leave the direct light's noise, of either sign (up to ~1 here).
    for source in diagnose.CLOUD_SOURCES + ('cloud',):
        assert (images[source] - images['camera_pass']).min() > -1e-4, source
    # Transport starts where the converged cloud ends.
    assert by_source['transport']['relmse_before'] == by_source['cloud']['relmse_after']


def test03_direct_row_removes_the_direct_noise(variants_ad_rgb, tmp_path):
    # At max_depth 2 pcb is its camera pass, an unbiased estimator of variance V/s per
    # pixel at s spp. Swapping it for the pass at N spp lowers relMSE in expectation
    # by mean(V (1/s - 1/N) / (R^2 + 0.01)). Brute force: V/s from K independent
    # renders at s spp. Tolerance: 4 standard errors of the budget's one realisation
    # and of the brute-force mean, both estimated from the same K renders.
    res, s, n, k = 32, 4, 4096, 16
    ref_file = path_reference(tmp_path, res, 2, 4096)
    rows, images = diagnose.diagnose_scene(
        CORNELL, res=res, spp=s, max_depth=2, reference=ref_file, direct_spp=n,
        sources=('direct',), out_dir=str(tmp_path), log=print)
    weight = 1.0 / (images['reference'] ** 2 + 0.01)
    scene = mi.load_file(CORNELL, res=res)
    pcb = mi.load_dict({'type': 'pcb', 'max_depth': 2})
    renders = np.array([np.array(mi.render(scene, integrator=pcb, spp=s, seed=100 + j))
                        for j in range(k)], np.float64)
    deviation = renders - renders.mean(axis=0)
    # Per pixel, each render's weighted squared deviation (channels summed: they are
    # correlated); its mean over renders estimates V/s (k - 1 degrees of freedom).
    per_pixel = np.sum(deviation ** 2 * weight, axis=-1) / 3
    variance = per_pixel.sum(axis=0) / (k - 1)
    expected = float(np.mean(variance)) * (1 - s / n)
    spread = np.sqrt(np.sum(np.var(per_pixel, axis=0)) * (1 + 1 / k)) / variance.size
    measured = rows[0]['reduction']
    assert measured > 0
    assert abs(measured - expected) < 4 * spread, (measured, expected, spread)
    # What is left is the converged pass's error: the reference's noise and N's.
    assert rows[0]['relmse_after'] < 0.05 * rows[0]['relmse_before']


def test04_command_writes_the_csv(variants_ad_rgb, tmp_path, capsys):
    ref = path_reference(tmp_path, 8, 2, 64)
    parser = argparse.ArgumentParser()
    diagnose.add_parser(parser.add_subparsers(dest='command'))
    out = tmp_path / 'budget' / 'cornell.csv'
    args = parser.parse_args(['diagnose', CORNELL, '-m', variants_ad_rgb, '--res', '8',
                              '--spp', '2', '--max-depth', '2', '--reference', ref,
                              '--direct-spp', '64', '-o', str(out)])
    assert diagnose.command(args) == 0
    printed = capsys.readouterr().out
    assert '[1/1]' in printed and '| cornell_box | direct |' in printed
    with open(out, newline='') as f:
        reader = csv.DictReader(f)
        assert tuple(reader.fieldnames) == diagnose.CSV_COLUMNS
        rows = list(reader)
    assert [r['source'] for r in rows] == ['direct', 'indirect']
    assert not [f for f in os.listdir(out.parent) if f.startswith('.diagnose-')]
    # A reference given by --reference has no known noise of its own.
    assert [r['reference_noise'] for r in diagnose.read_csv(str(out))] == [None, None]


def test05_density_row_of_a_scene_naming_no_count(variants_ad_rgb):
    # A scene whose pcb names no surfel count bakes the count chosen from the scene;
    # the density row must bake SURFELS_FACTOR times that, not times the 0 that stands
    # for it (which baked the default again and measured nothing).
    from mi_pcb.diagnose import SURFELS_FACTOR, exact_settings, pcb_properties
    from mi_pcb.parameters import auto_surfel_count
    scene = mi.load_file(os.path.join(SCENES, 'cornell_box.xml'), res=8)
    props = pcb_properties(mi.load_dict({'type': 'pcb'}), -1)
    expected = SURFELS_FACTOR * auto_surfel_count(len(scene.shapes()))
    assert exact_settings(props, scene)['density']['surfels'] == expected > 0
    named = dict(props, surfels=30000)
    assert exact_settings(named, scene)['density']['surfels'] == SURFELS_FACTOR * 30000


def test06_rendered_reference_says_its_own_noise(variants_ad_rgb, tmp_path):
    # No stored reference at 12x12: diagnose renders path in passes and estimates the
    # noise that reference adds to every error (compare.path_reference, whose estimate
    # test_compare test07-08 check); it is in every row and in the EXR's metadata.
    from mi_pcb.images import read_metadata
    rows, _ = diagnose.diagnose_scene(CORNELL, res=12, spp=2, max_depth=2, ref_spp=64,
                                      direct_spp=8, sources=['direct'],
                                      out_dir=str(tmp_path), log=lambda line: None)
    noise = rows[0]['reference_noise']
    assert noise > 0 and np.isfinite(noise)
    # The noise of a 64-spp render against its own error: below that of a 2-spp pcb.
    assert noise < rows[0]['relmse_before']
    written = [f for f in os.listdir(tmp_path) if f.endswith('.exr')]
    assert read_metadata(str(tmp_path / written[0]))['noise'] == pytest.approx(noise)
