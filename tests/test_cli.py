"""``mi-pcb`` end to end: a render in a subprocess as a user would run it, and every way
found to make a command destroy or half-write a file (each must leave the files as they
were and print one line naming the option or file)."""

import os
import shutil
import subprocess
import sys

import mitsuba as mi
import numpy as np
import pytest

from mi_pcb.atomic_write import atomic_path
from mi_pcb.cli import main
from mi_pcb.images import read_exr
from mi_pcb.metrics import relmse

from paths import SCENES


def test01_render_writes_exr_png_and_timings(variants_ad_rgb, tmp_path):
    out = tmp_path / 'box.exr'
    cmd = [sys.executable, '-m', 'mi_pcb.cli', 'render', os.path.join(SCENES, 'cornell_box.xml'),
           '-o', str(out), '-m', variants_ad_rgb, '-D', 'res=32', '-D', 'surfels=8000',
           '--spp', '16']
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    for stage in ('sampling', 'direct light', 'octree', 'SH', 'upload', 'bounces', 'render',
                  'total'):
        assert stage in run.stdout
    image = read_exr(str(out))
    assert image.shape == (32, 32, 3) and np.all(np.isfinite(image))
    assert (tmp_path / 'box.png').stat().st_size > 0
    assert sorted(os.listdir(tmp_path)) == ['box.exr', 'box.png']  # no temporary left
    # The command renders what mi.render renders of the scene with those defines (its
    # own pcb integrator, seed 0), up to the order of parallel float additions on LLVM
    # threads (relMSE 1e-9 to 5e-7 between runs, test_frames): 1e-5.
    scene = mi.load_file(os.path.join(SCENES, 'cornell_box.xml'), res=32, surfels=8000)
    assert relmse(image, np.array(mi.render(scene, spp=16))) < 1e-5


def test02_bad_define_is_reported(tmp_path):
    run = subprocess.run([sys.executable, '-m', 'mi_pcb.cli', 'render',
                          os.path.join(SCENES, 'cornell_box.xml'), '-D', 'res'],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode != 0 and 'key=value' in run.stderr
    assert len(run.stderr.strip().splitlines()) == 1


@pytest.fixture
def victim(tmp_path):
    """A copy of the Cornell box scene and its bytes, and a scene that reads a mesh."""
    scene = tmp_path / 'victim.xml'
    shutil.copy(os.path.join(SCENES, 'cornell_box.xml'), scene)
    return scene, scene.read_bytes()


def _one_line_error(capsys, argv):
    assert main(argv) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


def test03_output_that_is_the_scene_is_refused(variants_ad_rgb, victim, capsys):
    scene, original = victim
    err = _one_line_error(capsys, ['render', str(scene), '-o', str(scene), '-m', variants_ad_rgb])
    assert "-o" in err and 'victim.xml' in err
    assert scene.read_bytes() == original
    err = _one_line_error(capsys, ['render', str(scene), '-o', str(scene.parent / 'out.exr'),
                                   '--ply', str(scene)])
    assert '--ply' in err and scene.read_bytes() == original
    assert sorted(os.listdir(scene.parent)) == ['victim.xml']


def test04_unknown_output_extensions_are_refused_before_work(variants_ad_rgb, victim,
                                                             capsys):
    scene, original = victim
    for name in ('out.txt', 'noext', 'out.png'):
        err = _one_line_error(capsys, ['render', str(scene), '-o', str(scene.parent / name)])
        assert name in err and '.exr' in err
    err = _one_line_error(capsys, ['render', str(scene), '-o', str(scene.parent / 'a.exr'),
                                   '--ply', str(scene.parent / 'cloud.txt')])
    assert '--ply' in err
    assert sorted(os.listdir(scene.parent)) == ['victim.xml'] and scene.read_bytes() == original


def test05_meshes_textures_and_includes_are_inputs(variants_ad_rgb, tmp_path, capsys):
    # Every file a scene reads through an include, a mesh or a texture is refused.
    scenes = tmp_path / 'scenes'
    shutil.copytree(SCENES, scenes)
    for scene, target in (('large_scene.xml', 'meshes/rock.ply'),
                          ('env_map.xml', 'textures/sky.exr'),
                          ('glossy.xml', 'include/room.xml')):
        path = scenes / target
        original = path.read_bytes()
        option = '--ply' if target.endswith('.ply') else '-o'
        argv = ['render', str(scenes / scene), option, str(path)]
        if option == '--ply':
            argv += ['-o', str(tmp_path / 'x.exr')]
        err = _one_line_error(capsys, argv)
        if target.endswith(('.exr', '.ply')):
            assert 'input of the scene' in err
        assert path.read_bytes() == original


def test06_failed_render_keeps_the_old_output(variants_ad_rgb, victim, capsys):
    scene, _ = victim
    out = scene.parent / 'out.exr'
    out.write_bytes(b'an earlier render')
    # max_depth 0 is refused when the integrator loads: after the output checks passed.
    err = _one_line_error(capsys, ['render', str(scene), '-o', str(out), '-D', 'max_depth=0',
                                   '-D', 'res=8'])
    assert 'max_depth' in err and 'Traceback' not in err
    assert out.read_bytes() == b'an earlier render'
    assert sorted(os.listdir(scene.parent)) == ['out.exr', 'victim.xml']


def test07_missing_point_cloud_names_the_parameter_and_file(variants_ad_rgb, victim,
                                                            capsys):
    scene, original = victim
    text = original.decode().replace(
        '<integer name="max_depth" value="$max_depth"/>',
        '<integer name="max_depth" value="$max_depth"/>'
        '<string name="point_cloud" value="missing.npz"/>')
    scene.write_text(text)
    err = _one_line_error(capsys, ['render', str(scene), '-o', str(scene.parent / 'o.exr'),
                                   '-D', 'res=8'])
    assert "'point_cloud'" in err and 'missing.npz' in err and str(scene.parent) in err


def test08_compare_checks_its_whole_command_before_rendering(variants_ad_rgb, tmp_path,
                                                             capsys):
    out = tmp_path / 'run'
    (out / 'images').mkdir(parents=True)
    (out / 'compare.csv').write_text('the earlier run\n')
    (out / 'images' / 'cornell_box_pcb_00.exr').write_bytes(b'earlier image')
    scene = os.path.join(SCENES, 'cornell_box.xml')
    base = ['compare', scene, '-o', str(out), '-m', variants_ad_rgb, '--res', '8']
    for extra, word in ((['--pcb-ladder', 'surfels=1000;surfels=abc'], 'surfels'),
                        (['--pcb-ladder', 'surfels=1000;raster_res=1'], 'raster_res'),
                        (['--pcb-ladder', 'surfels=1000;surfels'], 'key=value'),
                        (['--pcb-ladder', 'surfels=1000;spp=0'], 'spp=0'),
                        (['--path-spp', '1,0'], '--path-spp'),
                        (['--ref-spp', '0'], '--ref-spp'),
                        (['--pcb-spp', '0'], '--pcb-spp')):
        err = _one_line_error(capsys, base + extra)
        assert word in err, err
    assert (out / 'compare.csv').read_text() == 'the earlier run\n'
    assert (out / 'images' / 'cornell_box_pcb_00.exr').read_bytes() == b'earlier image'
    assert sorted(os.listdir(out)) == ['compare.csv', 'images']


def test09_plot_of_an_empty_csv_writes_nothing(tmp_path, capsys):
    from mi_pcb.compare import CSV_COLUMNS
    (tmp_path / 'summary.md').write_text('earlier summary')
    for text in ('', ','.join(CSV_COLUMNS) + '\n'):
        (tmp_path / 'compare.csv').write_text(text)
        err = _one_line_error(capsys, ['plot', str(tmp_path / 'compare.csv')])
        assert 'compare.csv' in err and 'matplotlib' not in err
    assert (tmp_path / 'summary.md').read_text() == 'earlier summary'
    err = _one_line_error(capsys, ['plot', str(tmp_path / 'nope.csv')])
    assert 'nope.csv' in err


def test10_atomic_path_keeps_the_old_file_on_failure(tmp_path):
    target = tmp_path / 'a.exr'
    target.write_bytes(b'old')
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            assert tmp.endswith('.exr') and os.path.dirname(tmp) == str(tmp_path)
            with open(tmp, 'wb') as f:
                f.write(b'half')
            raise RuntimeError('the writer failed')
    # A writer that leaves the temporary empty fails too: no 0-byte output.
    with pytest.raises(OSError):
        with atomic_path(target) as tmp:
            pass
    assert target.read_bytes() == b'old' and os.listdir(tmp_path) == ['a.exr']
    with atomic_path(target) as tmp:
        with open(tmp, 'wb') as f:
            f.write(b'new')
    assert target.read_bytes() == b'new' and os.listdir(tmp_path) == ['a.exr']


def test11_atomic_files_get_the_permissions_of_a_plain_open(tmp_path):
    # mkstemp makes its temporary readable by its owner only; the renamed file has what
    # open() would have given it under the process's umask (0644 under umask 022).
    mask = os.umask(0o022)
    try:
        with atomic_path(tmp_path / 'a.exr') as tmp:
            with open(tmp, 'wb') as f:
                f.write(b'new')
        with open(tmp_path / 'plain.exr', 'wb') as f:
            f.write(b'new')
    finally:
        os.umask(mask)
    mode = os.stat(tmp_path / 'a.exr').st_mode & 0o777
    assert mode == 0o644 == os.stat(tmp_path / 'plain.exr').st_mode & 0o777


def test12_two_budgets_of_one_scene_are_refused(tmp_path, capsys):
    # Each scene's verdict names the leads of one error budget: two files that hold the
    # same scene (two resolutions, say) would mix their sources into one list.
    # One file given twice is one budget.
    from mi_pcb import compare, diagnose
    row = {c: '1' for c in diagnose.CSV_COLUMNS}
    for name, scene in (('a.csv', 'cornell_box'), ('b.csv', 'glossy'), ('c.csv', 'cornell_box')):
        diagnose.write_csv(str(tmp_path / name), [dict(row, scene=scene)])
    # pcb behind path: the verdict names the budget's leads.
    runs = [dict({c: '1' for c in compare.CSV_COLUMNS}, scene='cornell_box', method=method,
                 relmse=relmse, seconds='0.05')
            for method, relmse in (('pcb', '2'), ('path', '1'))]
    compare.write_csv(str(tmp_path / 'compare.csv'), runs)
    (tmp_path / 'summary.md').write_text('earlier summary')
    plot = ['plot', str(tmp_path / 'compare.csv')]
    budgets = [arg for name in ('a.csv', 'b.csv', 'c.csv')
               for arg in ('--budget', str(tmp_path / name))]
    err = _one_line_error(capsys, plot + budgets)
    assert 'cornell_box' in err and 'a.csv' in err and 'c.csv' in err and 'b.csv' not in err
    assert (tmp_path / 'summary.md').read_text() == 'earlier summary'
    assert main(plot + budgets[:4] + budgets[:2]) == 0
    summary = (tmp_path / 'summary.md').read_text()
    assert summary != 'earlier summary' and summary.count('Error budget') == 1
