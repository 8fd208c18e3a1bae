"""``mi-pcb compare`` end to end on one small scene, and the metrics it reports."""

import csv
import os
import subprocess
import sys

import numpy as np
import pytest

from mi_pcb.compare import CSV_COLUMNS
from mi_pcb.images import read_exr
from mi_pcb.metrics import mae, psnr, relmse, smape

from conftest import SCENES


def test01_metrics_by_hand():
    ref = np.array([[[0.0, 0.5, 1.0]]])
    x = np.array([[[0.1, 0.5, 2.0]]])
    assert relmse(x, ref) == pytest.approx((0.01 / 0.01 + 0 + 1 / 1.01) / 3)
    assert mae(x, ref) == pytest.approx(1.1 / 3)
    assert smape(x, ref) == pytest.approx((0.2 / 0.11 + 0 + 2 / 3.01) / 3)
    # PSNR on [0, 1]-clipped images: only the first channel differs, by 0.1.
    assert psnr(x, ref) == pytest.approx(10 * np.log10(1 / (0.01 / 3)))
    assert psnr(ref, ref) == float('inf')


def test02_compare_end_to_end(variant_llvm_ad_rgb, tmp_path):
    out = tmp_path / 'cmp'
    cmd = [sys.executable, '-m', 'mi_pcb.cli', 'compare', os.path.join(SCENES, 'cornell_box.xml'),
           '-m', 'llvm_ad_rgb', '-o', str(out), '--res', '16', '--references', str(tmp_path),
           '--pcb-ladder', 'surfels=2000;surfels=4000,raster_res=6', '--path-spp', '1,4',
           '--pcb-spp', '4', '--ref-spp', '64']
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    assert '[1/1]' in run.stdout             # progress
    assert not [f for f in os.listdir(out) if f.startswith('.')]  # no staging folder left
    with open(out / 'compare.csv', newline='') as f:
        reader = csv.DictReader(f)
        assert tuple(reader.fieldnames) == CSV_COLUMNS
        rows = list(reader)
    assert [r['method'] for r in rows] == ['pcb', 'pcb', 'path', 'path']
    ref = read_exr(str(out / 'images' / 'cornell_box_reference.exr'))
    for row in rows:
        image = read_exr(str(out / row['image']))
        assert float(row['relmse']) == pytest.approx(relmse(image, ref), rel=1e-9)
        assert float(row['mae']) == pytest.approx(mae(image, ref), rel=1e-9)
        assert float(row['smape']) == pytest.approx(smape(image, ref), rel=1e-9)
        assert float(row['psnr']) == pytest.approx(psnr(image, ref), rel=1e-9)
        assert float(row['seconds']) > 0 and float(row['first_seconds']) > 0
        if row['method'] == 'pcb':
            assert 0 < float(row['bake_seconds']) < float(row['seconds'])
    summary = (out / 'summary.md').read_text()
    assert '## cornell_box' in summary and '| 0.01 |' in summary
    assert (out / 'cornell_box.png').stat().st_size > 1000
    # mi-pcb plot redraws both from the CSV.
    os.remove(out / 'summary.md')
    run = subprocess.run([sys.executable, '-m', 'mi_pcb.cli', 'plot', str(out / 'compare.csv')],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert (out / 'summary.md').read_text() == summary
