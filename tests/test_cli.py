"""``mi-pcb render`` end to end, in a subprocess as a user would run it."""

import os
import subprocess
import sys

import mitsuba as mi
import numpy as np
import pytest

from mi_pcb.images import read_exr

from mi_pcb.scenes import cornell_box

from conftest import SCENES


def test01_render_writes_exr_png_and_timings(variant_llvm_ad_rgb, tmp_path):
    out = tmp_path / 'box.exr'
    cmd = [sys.executable, '-m', 'mi_pcb.cli', 'render', os.path.join(SCENES, 'cornell_box.xml'),
           '-o', str(out), '-m', 'llvm_ad_rgb', '-D', 'res=32', '-D', 'surfels=8000',
           '--spp', '16']
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    for stage in ('sampling', 'direct light', 'octree', 'SH', 'upload', 'bounces', 'render',
                  'total'):
        assert stage in run.stdout
    image = read_exr(str(out))
    assert image.shape == (32, 32, 3) and np.all(np.isfinite(image))
    assert (tmp_path / 'box.png').stat().st_size > 0
    # The default scene's integrator is pcb, converged: as path at max_depth -1.
    ref = np.array(mi.render(cornell_box(32), integrator=mi.load_dict(
        {'type': 'path', 'max_depth': -1}), spp=256))
    assert image.mean(axis=(0, 1)) == pytest.approx(ref.mean(axis=(0, 1)), rel=0.1)


def test02_bad_define_is_reported(tmp_path):
    run = subprocess.run([sys.executable, '-m', 'mi_pcb.cli', 'render',
                          os.path.join(SCENES, 'cornell_box.xml'), '-D', 'res'],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode != 0 and 'key=value' in run.stderr
