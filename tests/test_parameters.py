"""The parameter table is the one source: README, docstrings and to_string() follow it,
and every value is checked by it with one error style naming the parameter."""

import os
import sys

import mitsuba as mi
import pytest

from mi_pcb import BakeSettings
from mi_pcb.parameters import PARAMETERS, parameters

from paths import ROOT

sys.path.insert(0, os.path.join(ROOT, 'scripts'))
from make_parameter_docs import generated  # noqa: E402


def test01_readme_tables_are_generated_from_the_table():
    with open(os.path.join(ROOT, 'README.md')) as f:
        text = f.read()
    assert text.count('<!-- parameters:') == 3
    assert generated(text) == text, 'run python scripts/make_parameter_docs.py'


@pytest.mark.parametrize('plugin', ['pcb', 'pcb_surfels'])
def test02_docstring_and_to_string_list_every_parameter(variants_ad_rgb, plugin):
    integrator = mi.load_dict({'type': plugin})
    doc, text = type(integrator).__doc__, str(integrator)
    for p in parameters(plugin):
        assert f' * - {p.name}\n' in doc
        assert f'  {p.name} = ' in text
    assert ':monospace:' not in doc and ':monosp:' in doc


def test03_every_default_passes_its_own_check():
    for p in PARAMETERS:
        if p.default is not None:
            assert p.check(p.default) == p.default


@pytest.mark.parametrize('props, message', [
    ({'max_depth': 2.5}, 'must be an integer'),
    ({'raster_res': 8.7}, 'must be an integer'),
    ({'max_depth': '3'}, 'must be an integer'),
    ({'surfels': True}, 'must be an integer'),
    ({'max_solid_angle': 'big'}, 'must be a finite number'),
    ({'raster_res': 64}, 'in [2, 32]'),
    ({'max_depth': 0}, '-1 or at least 1'),
    ({'surfel_mode': 'x'}, 'one of'),
])
def test04_bad_values_are_refused_naming_the_parameter(variants_ad_rgb, props, message):
    name = next(iter(props))
    with pytest.raises(RuntimeError) as error:
        mi.load_dict(dict({'type': 'pcb'}, **props))
    assert f"parameter '{name}'" in str(error.value) and message in str(error.value)


def test05_integral_floats_are_integers():
    assert BakeSettings(surfels=2000.0).surfels == 2000
    assert isinstance(BakeSettings(surfels=2000.0).surfels, int)
    with pytest.raises(ValueError, match="'surfels' must be an integer"):
        BakeSettings(surfels=2000.5)
