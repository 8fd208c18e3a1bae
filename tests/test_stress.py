"""The stability report (mi_pcb.stress): its quick cases and its handling of failures."""

import math
import os

import mitsuba as mi
import numpy as np
import pytest

from mi_pcb import stress


def by_name(name):
    (case,) = stress.select(stress.cases(), quick=True, only=[name])
    return case


def test01_sphere_furnace_through_the_report(variants_ad_rgb):
    # Radiance 1 / (1 - 0.5) = 2 exactly; 1 %: the report's noise budget (surfel direct
    # light of 5000 surfels x 4 light samples), float round-off being 1e-5 of that. The
    # icosphere mesh: Mitsuba's analytic sphere is biased on CUDA (see tests/enclosure.py).
    row = stress.run_case(by_name('furnace_icosphere_rho0.5'))
    assert row.verdict == 'pass' and row.note.startswith('leak ')  # and no warning
    assert np.all(np.abs(row.pcb - 2.0) <= 0.01 * 2.0)
    assert row.error == pytest.approx(np.max(np.abs(row.pcb - 2.0)) / 2.0)
    assert 0.01 <= row.tolerance < 0.02


def test02_environment_only_is_exact(variants_ad_rgb):
    # No shapes under a constant sky of radiance 1: every pixel sees it, 1 up to round-off.
    row = stress.run_case(by_name('environment_only'))
    assert row.verdict == 'pass' and np.allclose(row.pcb, 1.0, rtol=1e-6)


def test03_a_crash_is_a_fail_row(variants_ad_rgb):
    def broken_scene():
        raise IndexError('list index out of range\nsecond line')
    row = stress.run_case(stress.Case('broken', broken_scene, 1.0, 0.01, 'furnace'))
    assert row.verdict == 'FAIL'
    # One line, as the CLI prints errors: the message's lines joined.
    assert row.note == 'crash: IndexError: list index out of range second line'


def test04_an_error_inside_render_names_its_cause(variants_ad_rgb):
    # Mitsuba wraps it as "drjit.custom(...) ... (see above)"; the row keeps the cause.
    class Failing(mi.SamplingIntegrator):
        def sample(self, scene, sampler, ray, medium=None, active=True):
            raise ZeroDivisionError('from inside the render')
    mi.register_integrator('stress_failing', Failing)
    row = stress.run_case(stress.Case('inside', stress.open_scene, 1.0, 0.01, 'exact',
                                      integrator={'type': 'stress_failing'}))
    assert row.verdict == 'FAIL'
    assert row.note == 'crash: ZeroDivisionError: from inside the render'


def test05_nan_is_a_fail(variants_ad_rgb):
    # A diffuse surface of albedo NaN: the image holds NaN, and the row must say so.
    nan_plane = {'type': 'rectangle', 'bsdf': {'type': 'diffuse', 'reflectance': math.nan},
                 'to_world': mi.ScalarTransform4f().rotate([1, 0, 0], -90)
                 @ mi.ScalarTransform4f().scale(10.0)}
    row = stress.run_case(stress.Case('nan', lambda: stress.open_scene(plane=nan_plane), 0.5,
                                      1.0, 'exact', integrator={'type': 'path'}))
    assert row.verdict == 'FAIL' and 'NaN/Inf' in row.note


def test06_report_is_written_atomically(tmp_path):
    target = tmp_path / 'STABILITY.md'
    target.write_text('old report\n')
    rows = [stress.Row('a', np.ones(3), np.ones(3), np.ones(3), 0.0, 0.01, 'pass', 1.0),
            stress.Row('b', verdict='FAIL', note='crash: IndexError: x')]
    stress.write_atomically(str(target), stress.markdown(rows, 'cmd', 'llvm_ad_rgb', 1.0))
    text = target.read_text()
    assert '1 of 2 cases pass' in text and '| b | - | - | - | - | - | FAIL |' in text
    assert os.listdir(tmp_path) == ['STABILITY.md']  # no temporary file left behind


def test07_command_line_writes_the_report(variants_ad_rgb, tmp_path, capsys):
    # No shapes, no emitters: black, exactly 0 (nothing can send light).
    out = tmp_path / 'report.md'
    assert stress.main(['-m', variants_ad_rgb, '--only', 'no_sh*', '-o', str(out)]) == 0
    assert '[1/1] no_shapes ...' in capsys.readouterr().out
    text = out.read_text()
    assert '| no_shapes | 0 | 0 | 0 | 0 % | 0 % | pass |' in text and '1 of 1 cases pass' in text
    with pytest.raises(SystemExit, match='no case matches nothing_like_this'):
        stress.main(['-m', variants_ad_rgb, '--only', 'nothing_like_this', '-o', str(out)])
