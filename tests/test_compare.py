"""``mi-pcb compare`` end to end on one small scene, and the metrics it reports."""

import csv
import os
import re
import subprocess
import sys

import mitsuba as mi
import numpy as np
import pytest

from mi_pcb import denoise
from mi_pcb.compare import (CSV_COLUMNS, evaluate, load_scene, path_reference, read_csv,
                            reference_path, run_compare)
from mi_pcb.images import HALF_MAX, read_exr, read_metadata
from mi_pcb.metrics import all_metrics, mae, psnr, reference_noise, relmse, smape

from paths import REFERENCES, SCENES


def test01_metrics_by_hand():
    ref = np.array([[[0.0, 0.5, 1.0]]])
    x = np.array([[[0.1, 0.5, 2.0]]])
    assert relmse(x, ref) == pytest.approx((0.01 / 0.01 + 0 + 1 / 1.01) / 3)
    assert mae(x, ref) == pytest.approx(1.1 / 3)
    assert smape(x, ref) == pytest.approx((0.2 / 0.11 + 0 + 2 / 3.01) / 3)
    # PSNR on [0, 1]-clipped images: only the first channel differs, by 0.1.
    assert psnr(x, ref) == pytest.approx(10 * np.log10(1 / (0.01 / 3)))
    assert psnr(ref, ref) == float('inf')


def test02_compare_end_to_end(variants_ad_rgb, tmp_path):
    out = tmp_path / 'cmp'
    cmd = [sys.executable, '-m', 'mi_pcb.cli', 'compare', os.path.join(SCENES, 'cornell_box.xml'),
           '-m', variants_ad_rgb, '-o', str(out), '--res', '16', '--references', str(tmp_path),
           '--pcb-ladder', 'surfels=2000;surfels=4000,raster_res=6,spp=2', '--path-spp', '1,4',
           '--pcb-spp', '4', '--ref-spp', '64']
    # With a cloud cache set, every timed pcb run still bakes: the cache stays empty.
    cache = tmp_path / 'cache'
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=600,
                         env=dict(os.environ, MI_PCB_CACHE=str(cache)))
    assert run.returncode == 0, run.stderr
    assert not cache.exists() or not os.listdir(cache)
    assert '[1/1]' in run.stdout             # progress
    assert not [f for f in os.listdir(out) if f.startswith('.')]  # no staging folder left
    with open(out / 'compare.csv', newline='') as f:
        reader = csv.DictReader(f)
        assert tuple(reader.fieldnames) == CSV_COLUMNS
        rows = list(reader)
    if denoise.available():
        assert [r['method'] for r in rows] == ['pcb', 'pcb+oidn'] * 2 + ['path', 'path+oidn'] * 2
        for row in rows:
            denoised = row['method'].endswith('+oidn')
            assert (float(row['denoise_seconds']) > 0) == denoised
            assert float(row['seconds']) == pytest.approx(
                float(row['bake_seconds']) + float(row['render_seconds'])
                + float(row['denoise_seconds']))
    else:
        assert [r['method'] for r in rows] == ['pcb', 'pcb', 'path', 'path']
    assert {r['filter'] for r in rows} == {'box'}
    # A rung's own spp= replaces --pcb-spp for it alone.
    assert [int(r['spp']) for r in rows if r['method'] == 'pcb'] == [4, 2]
    ref = read_exr(str(out / 'images' / 'cornell_box_reference.exr'))
    for row in rows:
        # The saved images are half-float copies of the float renders the metrics are
        # of (test05): they agree up to half rounding.
        image = read_exr(str(out / row['image']))
        assert float(row['relmse']) == pytest.approx(relmse(image, ref), rel=1e-2)
        assert float(row['mae']) == pytest.approx(mae(image, ref), rel=1e-2)
        assert float(row['smape']) == pytest.approx(smape(image, ref), rel=1e-2)
        assert float(row['psnr']) == pytest.approx(psnr(image, ref), rel=1e-2)
        assert float(row['seconds']) > 0 and float(row['first_seconds']) > 0
        if row['method'] == 'pcb':
            assert 0 < float(row['bake_seconds']) < float(row['seconds'])
    summary = (out / 'summary.md').read_text()
    assert '## cornell_box' in summary and '| 0.01 |' in summary
    # The reference was rendered here: its own noise is in every row and the summary.
    noise = {float(r['reference_noise']) for r in rows}
    assert len(noise) == 1 and noise.pop() > 0
    assert "The reference's own noise adds relMSE" in summary
    assert (out / 'cornell_box.png').stat().st_size > 1000
    # mi-pcb plot redraws both from the CSV.
    os.remove(out / 'summary.md')
    run = subprocess.run([sys.executable, '-m', 'mi_pcb.cli', 'plot', str(out / 'compare.csv')],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert (out / 'summary.md').read_text() == summary


def test03_compare_goes_on_without_oidn(variants_ad_rgb, tmp_path, monkeypatch):
    monkeypatch.setattr(denoise, 'available', lambda: False)
    lines = []
    rows = run_compare([os.path.join(SCENES, 'cornell_box.xml')], str(tmp_path), str(tmp_path),
                       res=8, max_depth=3, pcb_spp=2, pcb_ladder=['surfels=1000'],
                       path_spp=[1], ref_spp=16, log=lines.append)
    assert [r['method'] for r in rows] == ['pcb', 'path']
    assert any('pyoidn is not installed' in line for line in lines)


@pytest.mark.skipif(not denoise.available(), reason='pyoidn is not installed')
def test04_denoiser_guides(variants_ad_rgb):
    # OIDN with albedo and normal guides removes most of path's noise at 4 spp on the
    # converged Cornell box (measured at 64x64: relMSE 0.079 -> 0.024; at 48x48 it did
    # not help); guides that did not match the image (wrong channels, another filter)
    # leave most of it.
    import mitsuba as mi
    from mi_pcb.compare import load_scene
    scene, used = load_scene(os.path.join(SCENES, 'cornell_box.xml'), 64, 'box')
    assert used == 'box'
    path = mi.load_dict({'type': 'path'})
    ref = np.array(mi.render(scene, integrator=path, spp=1024))
    noisy = mi.render(scene, integrator=path, spp=4)
    clean = denoise.Denoiser()(scene, noisy, 4)
    assert relmse(np.array(clean), ref) < 0.5 * relmse(np.array(noisy), ref)


def test05_metrics_of_the_float_image_not_its_half_copy(variants_ad_rgb, tmp_path):
    # A path firefly on the cube furnace (max 4e5 at 8192 spp) is inf in a half float:
    # its relMSE was inf. The metrics are of the float image; the half copy is clipped.
    ref = np.full((4, 4, 3), 100.0, np.float32)
    image = ref.copy()
    image[1, 2] = 4e5
    path = str(tmp_path / 'firefly.exr')
    errors = evaluate(path, image, ref)
    assert np.isfinite(errors['relmse']) and errors['relmse'] == relmse(image, ref)
    assert errors == all_metrics(image, ref)
    saved = read_exr(path)
    assert np.isfinite(saved).all() and saved[1, 2].tolist() == [HALF_MAX] * 3
    assert saved[0, 0].tolist() == [100.0] * 3


def furnace_closed_form(max_depth):
    """The cube furnace's radiance from its albedo default: 1 + a + ... + a^(d-1)
    (Mitsuba's max_depth d: d = 1 sees the emitter only), 1 / (1 - a) at d = -1."""
    with open(os.path.join(SCENES, 'cube_furnace.xml')) as f:
        albedo = float(re.search(r'<default name="albedo" value="([^"]+)"/>', f.read())[1])
    return 1 / (1 - albedo) if max_depth == -1 else sum(albedo ** k for k in range(max_depth))


@pytest.mark.parametrize('res', (256, 512))
@pytest.mark.parametrize('max_depth', (3, -1))
def test06_cube_furnace_reference_is_its_closed_form(variant_llvm_ad_rgb, res, max_depth):
    # A path reference at 8192 spp was not converged on it (median 86, max 4e5 where 100
    # is exact): compare must find the analytic one, under the filter it uses.
    expected = furnace_closed_form(max_depth)
    for pixel_filter in ('box', 'scene'):
        _, used = load_scene(os.path.join(SCENES, 'cube_furnace.xml'), 8, pixel_filter)
        ref_file = reference_path(REFERENCES, 'cube_furnace', max_depth, res, used)
        assert os.path.exists(ref_file), ref_file
    image = read_exr(ref_file)
    assert image.shape == (res, res, 3)
    assert np.all(image == np.float32(expected))
    meta = read_metadata(ref_file)
    assert meta['integrator'] == 'analytic' and meta['max_depth'] == max_depth
    assert meta['radiance'] == pytest.approx([expected] * 3, rel=1e-12) and meta['reason']


def test07_reference_noise_of_known_variance():
    # Two halves with Gaussian noise of variance s^2 about t: their mean has variance
    # s^2 / 2 per value, and each term ((a - b) / 2)^2 / (r^2 + 0.01) a variance of about
    # 2 (s^2 / 2)^2 / (t^2 + 0.01)^2 (a squared Gaussian's). The estimate lies within 5
    # standard errors of their mean of the exact value.
    rng = np.random.default_rng(7)
    truth = rng.uniform(0.0, 2.0, (64, 64, 3))
    sigma = 0.05
    a, b = (truth + rng.normal(0.0, sigma, truth.shape) for _ in range(2))
    weight = 1 / (truth ** 2 + 0.01)
    exact = np.mean(sigma ** 2 / 2 * weight)
    error = np.sqrt(np.sum(2 * (sigma ** 2 / 2 * weight) ** 2)) / truth.size
    assert reference_noise(a, b) == pytest.approx(exact, abs=5 * error)
    assert reference_noise(truth, truth) == 0.0


def test08_path_reference_noise_predicts_two_references_apart(variants_ad_rgb):
    # Two independent references of the same spp differ by the noise of both:
    # E[mean((r1 - r2)^2 / (((r1 + r2) / 2)^2 + 0.01))] = noise1 + noise2 (each
    # reference's noise measured against its own mean). Path's heavy tails put the
    # standard error of each mean of 64x64x3 terms at 3-6 % (measured over 6 seed pairs:
    # the ratio within 0.95-1.09); 25 % is above 4 standard errors of the ratio.
    scene, _ = load_scene(os.path.join(SCENES, 'cornell_box.xml'), 64, 'box')
    (r1, noise1), (r2, noise2) = (path_reference(scene, 3, 64, seed=s) for s in (10, 60))
    r1, r2 = np.array(r1, np.float64), np.array(r2, np.float64)
    apart = np.mean((r1 - r2) ** 2 / (((r1 + r2) / 2) ** 2 + 0.01))
    assert noise1 > 0 and noise2 > 0
    assert apart == pytest.approx(noise1 + noise2, rel=0.25)


def test09_csv_of_an_older_compare_reads(tmp_path):
    # A CSV written before the reference_noise column: `mi-pcb plot` still reads it.
    path = tmp_path / 'compare.csv'
    columns = [c for c in CSV_COLUMNS if c != 'reference_noise']
    with open(path, 'w', newline='') as f:
        writer = csv.DictWriter(f, columns)
        writer.writeheader()
        writer.writerow({c: '1' for c in columns})
    (row,) = read_csv(str(path))
    assert row['reference_noise'] is None and row['relmse'] == 1.0


@pytest.mark.parametrize('spp, per_pass', [(5, 2), (7, 1024), (2048, 1024)])
def test10_path_reference_renders_at_least_the_samples_asked(variants_ad_rgb, monkeypatch,
                                                              spp, per_pass):
    # An even number of passes of at most per_pass spp each, together at least spp
    # (5 over 4 passes of 1 each rendered 4) and less than one more per pass.
    rendered = []
    monkeypatch.setattr(mi, 'render', lambda scene, integrator, spp, seed:
                        rendered.append(spp) or mi.TensorXf(np.ones((2, 2, 3), np.float32)))
    image, noise = path_reference(None, 3, spp, per_pass=per_pass)
    assert len(rendered) % 2 == 0 and max(rendered) <= per_pass
    assert spp <= sum(rendered) < spp + len(rendered)
    assert np.all(image == 1.0) and noise == 0.0


def test11_bench_peer_error_at_a_time_is_its_lower_envelope():
    # mi_pcb.bench.at_time: the error path + OIDN reaches within a time. Runs (seconds,
    # relMSE) (1, 1e-2), (2, 2e-2) (slower and worse: off the envelope), (4, 1e-3): at 2 s
    # the envelope runs log-log from 1e-2 at 1 s to 1e-3 at 4 s, halfway in log time:
    # sqrt(1e-2 * 1e-3); at 5 s, past the last envelope run but within the runs: 1e-3
    # (with a slower, worse run at 6 s); before the fastest run or past the slowest, none.
    from mi_pcb.bench import at_time
    curve = [(1.0, 1e-2), (2.0, 2e-2), (4.0, 1e-3), (6.0, 5e-3)]
    assert at_time(curve, 2.0) == pytest.approx(np.sqrt(1e-2 * 1e-3), rel=1e-9)
    assert at_time(curve, 1.0) == pytest.approx(1e-2) and at_time(curve, 4.0) == pytest.approx(1e-3)
    assert at_time(curve, 5.0) == pytest.approx(1e-3)
    assert at_time(curve, 0.5) is None and at_time(curve, 7.0) is None


def test12_bench_lists_are_checked_where_they_are_read(capsys):
    # bench pcb's comma-separated lists: read into values (an empty list is the
    # parameter's default, None), and a bad entry is argparse's one-line error naming the
    # argument, before any rendering.
    from mi_pcb import bench
    assert bench._listed(int, 'integers')('4,8') == [4, 8]
    assert bench._listed(int, 'integers')('') == [None]
    assert bench._listed(bench._flag, '0 or 1')('0,1') == [False, True]
    for argument, value in (('--gather-lattice', '2'), ('--gather-spacing', '4,y'),
                            ('--max-spread-solid-angle', 'x'), ('--spp', '1.5')):
        with pytest.raises(SystemExit):
            bench.main(['pcb', argument, value])
        error = capsys.readouterr().err.strip().splitlines()[-1]
        assert error == (f'python -m mi_pcb.bench pcb: error: argument {argument}: '
                         f"'{value}' is not a comma-separated list of "
                         + ('0 or 1' if argument == '--gather-lattice' else
                            'numbers' if argument == '--max-spread-solid-angle' else
                            'integers'))
