"""``mi-pcb frames``: one bake, an orbit of frames, in one process and on Ray workers."""

import os
import subprocess
import sys

import numpy as np
import pytest

from mi_pcb.frames import orbit_matrices, run_frames
from mi_pcb.images import read_exr
from mi_pcb.metrics import relmse

from paths import SCENES


def test01_orbit_keeps_the_target_and_distance():
    # Camera at (0, 0, 4) looking at the origin (Mitsuba looks along +z of its frame).
    m = np.eye(4)
    m[:3, 2] = [0, 0, -1]
    m[:3, 0] = [-1, 0, 0]
    m[:3, 3] = [0, 0, 4]
    views = orbit_matrices(m, centre=[0, 0, 0], count=4)
    assert np.allclose(views[0], m)
    for v in views:
        assert np.linalg.norm(v[:3, 3]) == pytest.approx(4.0)
        assert np.allclose(v[:3, 3] + 4 * v[:3, 2], 0, atol=1e-12)   # still aims at the target
        assert np.allclose(v[:3, 1], [0, 1, 0])                      # same up
    assert np.allclose(views[1][:3, 3], [4, 0, 0], atol=1e-12)       # 90 degrees about +y


def test02_ray_workers_render_the_frames_of_one_process(variants_ad_rgb, tmp_path):
    pytest.importorskip('ray')
    scene = os.path.join(SCENES, 'cornell_box.xml')
    out = tmp_path / 'ray'
    run = subprocess.run([sys.executable, '-m', 'mi_pcb.cli', 'frames', scene, '--orbit', '3',
                          '--workers', '2', '-m', variants_ad_rgb, '-D', 'res=32', '-D', 'spp=4',
                          '-o', str(out)], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    assert 'on 2 Ray workers' in run.stdout
    assert sorted(os.listdir(out)) == [f'frame_{k:04d}.exr' for k in range(3)]
    local = run_frames(scene, {'res': '32', 'spp': '4'}, str(tmp_path / 'local'), orbit=3)
    for path in local:
        one, many = read_exr(path), read_exr(str(out / os.path.basename(path)))
        # The same scene, camera and seed: equal up to the order of the parallel float
        # additions (scatter-adds of the bake, the bounces and the film on LLVM threads),
        # which measured relMSE 1e-9 to 5e-7 between runs; 1e-5 is far below any error
        # the comparisons care about (1e-3) and far above that rounding.
        assert relmse(many, one) < 1e-5
    assert read_exr(local[0]).mean() > 0.05      # the first frame is the scene's own view
