"""``python -m mi_pcb.stress``: stiff, extreme and degenerate scenes, each against its answer.

    python -m mi_pcb.stress [-m VARIANT] [--quick] [--only NAME ...] [-o docs/STABILITY.md]
                            [--debug]   (prints each crash's traceback as well)

Every case is a small scene, the pcb settings it is rendered with, and its expected
answer: analytic where one exists (a closed furnace: 1 / (1 - rho)), else Mitsuba's
``path`` on the same scene (or the stored reference of a suite scene). Each row gives
the expected channel means, pcb's, path's, pcb's error, the tolerance and verdict, and
the time. A NaN or Inf in the image, a crash (one line: its type and message) and an
error above the tolerance are fails. The table goes to stdout and, written atomically,
to the Markdown report (``docs/STABILITY.md`` by default).

Tolerances (derived in :data:`TOLERANCES`, printed into the report):

* closed furnace: ``NOISE + ROUNDOFF / (1 - rho)``: the Monte Carlo noise of the
  surfels' direct light (common to all pixels), plus float32 round-off of one gather
  amplified by the bounce series (a closed scene loses no energy in exact arithmetic:
  the gather's pixel weights sum to pi exactly and every pixel sees a surfel), plus
  three standard errors of the image mean from its pixel spread (camera noise);
* furnace moved to x = X: the issue's acceptance, 5 % up to 1e5 and 10 % at 1e6;
* path reference: the accuracy pcb is held to on the suite's rooms (3 % of each
  channel mean, tests/test_pcb.py::test03) plus three standard errors of the
  reference's own mean, estimated from its independent passes;
* nothing to light (no emitters, no shapes): exactly 0; environment seen directly:
  exactly its radiance, up to float32 round-off.
"""

import argparse
import fnmatch
import glob
import math
import os
import sys
import tempfile
import time
import traceback
import warnings
from dataclasses import dataclass, field

import numpy as np

import mi_pcb  # noqa: F401  (picks libLLVM before drjit loads it)
import drjit as dr
import mitsuba as mi

from . import scenes
from .cli import REFERENCE_DIR, SCENE_DIR, select_variant
from .device_info import device_label
from .errors import error_line, innermost
from .images import read_exr
from .timing import timed

_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEFAULT_OUTPUT = os.path.join(_ROOT, 'docs', 'STABILITY.md')

#: Relative Monte Carlo noise budget of an image mean (surfel and camera direct light).
NOISE = 0.01
#: Relative float32 round-off of one gather: ~50 raster pixels summed at 2^-24 each.
ROUNDOFF = 50 * 2.0 ** -24
#: pcb against a path render: the suite's channel-mean accuracy (tests/test_pcb.py).
PATH_ACCURACY = 0.03
#: Independent passes of a path reference (their spread gives its standard error).
PATH_PASSES = 4

TOLERANCES = {
    'furnace': 'NOISE + ROUNDOFF / (1 - rho) + 3 standard errors of the pcb image mean '
               '(from its pixel spread: the answer is the same in every pixel); NOISE = 1 %, '
               'ROUNDOFF = 50 x 2^-24',
    'offset': "5 % up to x = 1e5, 10 % at x = 1e6 (issue 11's acceptance)",
    'path': '3 % of each channel mean (test_pcb test03) + 3 standard errors of the '
            f'path mean over {PATH_PASSES} passes',
    'exact': 'exactly the answer (absolute 0 for black, 1e-6 relative otherwise)',
}

#: pcb settings of the small cases (the furnace test's: 5000 surfels, 4 light samples);
#: its ``ao`` output, the unoccluded fraction, is how much a closed furnace's gather sees out.
FURNACE_PCB = {'type': 'pcb', 'surfels': 5000, 'light_samples': 4, 'aovs': 'ao'}
ROOM_PCB = {'type': 'pcb', 'surfels': 10000}


@dataclass
class Case:
    """One row: a scene, how pcb renders it, and what it must give."""
    name: str
    scene: object                 # () -> mi.Scene
    expected: object              # float/3 floats (analytic), 'path', or a reference EXR path
    tolerance: float              # relative (absolute where the expected value is 0)
    kind: str                     # key of TOLERANCES: how the tolerance was derived
    integrator: dict = field(default_factory=lambda: dict(FURNACE_PCB))
    spp: int = 4
    path_spp: int = 16            # the path column (and PATH_PASSES x this for 'path')
    quick: bool = False
    must_warn: bool = False       # a stiff case: passes only if pcb warns about it
    rho: float = None             # a closed furnace's albedo (the report gives its leak)
    known: str = ''               # the measured or documented cause, should it fail


@dataclass
class Row:
    name: str
    expected: object = None       # 3 channel means, or None
    pcb: object = None
    path: object = None
    error: float = math.nan
    tolerance: float = math.nan
    verdict: str = 'FAIL'
    seconds: float = 0.0
    note: str = ''
    known: str = ''


# -- scenes -----------------------------------------------------------------------------------

def _sensor(res, fov, to_world, near=0.01, far=1e4):
    return {'type': 'perspective', 'fov': fov, 'near_clip': near, 'far_clip': far,
            'to_world': to_world,
            'film': {'type': 'hdrfilm', 'width': res, 'height': res,
                     'rfilter': {'type': 'box'}}}


def furnace(rho, shape='sphere', scale=1.0, offset=0.0, res=16):
    """Camera at the centre of a closed diffuse `shape` (half-size 2 x scale, at x = offset)
    of albedo rho emitting 1 inwards: radiance 1 / (1 - rho) everywhere. `shape` is a
    Mitsuba shape type or 'icosphere' (a mesh about the origin: offset 0 only)."""
    centre = mi.ScalarTransform4f().translate([offset, 0.0, 0.0])
    bsdf, emitter = {'type': 'diffuse', 'reflectance': rho}, {'type': 'area', 'radiance': 1.0}
    if shape == 'icosphere':
        if offset != 0.0:
            raise ValueError('mi_pcb: the icosphere furnace lies about the origin')
        shell = scenes.icosphere_shell(bsdf, 2.0 * scale, emitter=emitter)
    else:
        shell = {'type': shape, 'flip_normals': True, 'bsdf': bsdf, 'emitter': emitter,
                 'to_world': centre @ mi.ScalarTransform4f().scale(2.0 * scale)}
    return mi.load_dict({
        'type': 'scene',
        'sensor': _sensor(res, 90, centre, near=1e-2 * scale, far=1e4 * scale),
        'shell': shell})


def room(res=32, light_radiance=1.0, light_size=None, emitter=True, **extra):
    """``mi.cornell_box()`` at res x res with its light scaled (radiance, or size at equal
    power), optionally without it, plus `extra` shapes."""
    d = mi.cornell_box()
    del d['integrator']
    d['sensor']['film'].update(width=res, height=res)
    light = d['light']
    radiance = np.array(light['emitter']['radiance']['value']) * light_radiance
    if light_size is not None:
        # The light is 0.46 x 0.38; shrink it to light_size x light_size, same power.
        radiance *= 0.46 * 0.38 / light_size ** 2
        light['to_world'] = mi.ScalarTransform4f().translate([0, 0.99, 0.01]) @ \
            mi.ScalarTransform4f().rotate([1, 0, 0], 90) @ \
            mi.ScalarTransform4f().scale(light_size / 2)
    light['emitter']['radiance']['value'] = radiance.tolist()
    if not emitter:
        del light['emitter']
    d.update(extra)
    return mi.load_dict(d)


def _white():
    """The room's white material (a reference inside the room's dict)."""
    return {'type': 'ref', 'id': 'white'}


def _white_bsdf():
    """The room's white material itself, for shapes loaded apart from the room."""
    return dict(mi.cornell_box()['white'])


def ply_mesh(name, vertices, faces, bsdf):
    """A mesh shape from numpy vertices (N, 3) and faces (M, 3), loaded as a user's PLY
    file would be (Mitsuba's PLY loader, face normals)."""
    mesh = mi.Mesh(name, len(vertices), len(faces))
    params = mi.traverse(mesh)
    params['vertex_positions'] = mi.Float(np.ravel(vertices).astype(np.float32))
    params['faces'] = mi.UInt32(np.ravel(faces).astype(np.uint32))
    params.update()
    with tempfile.TemporaryDirectory(prefix='mi_pcb_stress_') as folder:
        path = os.path.join(folder, name + '.ply')
        mesh.write_ply(path)
        return mi.load_dict({'type': 'ply', 'filename': path, 'face_normals': True,
                             'bsdf': bsdf})


def sliver_floor(count=4096):
    """The room's floor (y = -1, facing up) as a fan of `count` slivers from one corner."""
    t = np.linspace(0.0, 1.0, count // 2 + 1)
    rim = np.concatenate([np.stack([np.full_like(t, 1.0), 1.0 - 2.0 * t], 1)[:-1],
                          np.stack([1.0 - 2.0 * t, np.full_like(t, -1.0)], 1)])
    xz = np.concatenate([[[-1.0, 1.0]], rim])  # the corner (-1, 1) is vertex 0
    vertices = np.stack([xz[:, 0], np.full(len(xz), -1.0), xz[:, 1]], 1)
    faces = np.stack([np.zeros(len(rim) - 1), np.arange(1, len(rim)), np.arange(2, len(rim) + 1)],
                     1)
    # Counter-clockwise seen from above (+y), so the normal faces into the room.
    return ply_mesh('sliver_floor', vertices, faces, _white_bsdf())


def zero_area_mesh(bsdf):
    """A mesh of 64 triangles with all three corners on one line (zero area each)."""
    x = np.linspace(-0.5, 0.5, 3 * 64)
    vertices = np.stack([x, np.zeros_like(x), np.zeros_like(x)], 1)
    return ply_mesh('zero_area', vertices, np.arange(3 * 64).reshape(64, 3), bsdf)


def open_scene(res=16, **shapes):
    """A camera 4 units above the origin looking down, under a constant sky of radiance 1."""
    view = mi.ScalarTransform4f().look_at([0, 4, 0], [0, 0, 0], [0, 0, 1])
    return mi.load_dict(dict({'type': 'scene', 'sensor': _sensor(res, 20, view),
                              'sky': {'type': 'constant', 'radiance': 1.0}}, **shapes))


def suite_scene(path, res):
    return mi.load_file(path, res=res, spp=16, surfels=10000)


# -- the table of cases -----------------------------------------------------------------------

def furnace_tolerance(rho):
    return NOISE + ROUNDOFF / (1.0 - rho)


#: Causes measured or documented for the cases that fail today (printed beside a FAIL).
OFFSET_CAUSE = ("Mitsuba's own limit (issue 11 item 3), not the gather, which sees out 0: "
                "at x = 1e5 Mitsuba's path gives 1.09 for the answer 10, and at max_depth 2 "
                "pcb gives 1.092 and path 1.091 (answer 1.9): the direct light (Mitsuba's "
                "emitter sampling and shadow rays between two points of the shell) is wrong "
                "there for both. float32 positions there are ulp(x) apart: 1e-3 at 1e4, "
                "8e-3 at 1e5, 6e-2 at 1e6")
ALBEDO_1_CAUSE = 'issue 11 item 4: no warning that the bounce series does not converge'
SPHERE_CAUSE = ("flat discs on the curved shell: the surfels' gathers see 3.5e-5 of their "
                "hemisphere open at 5 000 surfels, 2.3e-5 at 20 000 (decay ratio 0.998966 and "
                "0.998977 for 0.999), which 1 / (1 - rho) = 1000 lifts to -3.3 % and -2.2 %; "
                "since the raster's jittered pixels (422219e) sample the horizon band, where "
                "grazing rays slip between the discs, the leak no longer falls with the "
                "density (before: 1.8e-5 and 3e-6 per bounce)")
CUBE_CAUSE = ("the surfels' direct light at 4 light samples (emitter samples weighted "
              "against cosine rays): its noise, 1000 times amplified, leaves the first "
              "updates off the equilibrium's and the tail's decay ratio off 0.999; with 64 "
              "light samples this case gives 1001 (+0.1 %), with 20 000 surfels 1008 "
              "(+0.8 %)")


def furnace_case(name, build, rho, tolerance=None, kind='furnace', known='', **extra):
    """A closed furnace of albedo rho: radiance 1 / (1 - rho), or a warning at rho >= 1."""
    if rho >= 1.0:
        return Case(name, build, math.inf, math.nan, kind, quick=True, must_warn=True,
                    rho=rho, known=known, **extra)
    tolerance = furnace_tolerance(rho) if tolerance is None else tolerance
    return Case(name, build, 1.0 / (1.0 - rho), tolerance, kind, quick=True, rho=rho,
                known=known, **extra)


def cases():
    """Every case, in report order."""
    out = []
    for shape in ('sphere', 'cube'):
        for rho in (0.5, 0.9, 0.99, 0.999, 1.0):
            known = [ALBEDO_1_CAUSE] if rho == 1.0 else []
            known += [CUBE_CAUSE if shape == 'cube' else SPHERE_CAUSE]
            out.append(furnace_case(f'furnace_{shape}_rho{rho}',
                                    lambda shape=shape, rho=rho: furnace(rho, shape), rho,
                                    known='; '.join(known)))
    out.append(furnace_case(
        'furnace_icosphere_rho0.5', lambda: furnace(0.5, 'icosphere'), 0.5,
        known="the sphere furnace as triangles: Mitsuba's analytic sphere is biased on its "
              "CUDA backend (its path gives 1.528 for 1.5 at max_depth 2 on an H100, "
              "mitsuba3 issue 1236), a closed mesh on both"))
    out.append(furnace_case(
        'furnace_sphere_rho0.9_camera_mode', lambda: furnace(0.9), 0.9,
        integrator=dict(FURNACE_PCB, surfel_mode='camera'),
        known='camera mode places surfels where camera rays and line bundles cross '
              'surfaces; a fail would mean part of the shell got none'))
    for scale in (1e-4, 1e-2, 1e2, 1e5):
        out.append(furnace_case(f'furnace_scale_{scale:g}', lambda s=scale: furnace(0.9, scale=s),
                                0.9))
    for offset in (1e3, 1e4, 1e5, 1e6):
        out.append(furnace_case(f'furnace_offset_{offset:g}',
                                lambda x=offset: furnace(0.9, offset=x), 0.9,
                                tolerance=0.05 if offset <= 1e5 else 0.10, kind='offset',
                                known=OFFSET_CAUSE))
    room_case = dict(expected='path', tolerance=PATH_ACCURACY, kind='path',
                     integrator=dict(ROOM_PCB), spp=16, path_spp=256)
    out += [
        Case('light_radiance_1e-6', lambda: room(light_radiance=1e-6), **room_case),
        Case('light_radiance_1e6', lambda: room(light_radiance=1e6), **room_case),
        Case('light_size_1e-4', lambda: room(light_size=1e-4), **room_case),
        Case('sliver_floor', lambda: room(floor=sliver_floor()), **room_case,
             known="a fan of 4096 slivers, each smaller than a lattice cell: their surfels "
                   "are drawn over their area (mesh_lattice); a fail would mean they bunch "
                   "again (at their centroids 85 % of the floor was outside every disc)"),
        Case('zero_area_mesh_in_room', lambda: room(degenerate=zero_area_mesh(_white_bsdf())),
             **room_case),
        Case('zero_area_rectangle_in_room', lambda: room(flat={
            'type': 'rectangle', 'bsdf': _white(),
            'to_world': mi.ScalarTransform4f().scale([0.5, 0.0, 0.5])}), **room_case),
        Case('coincident_floors', lambda: room(floor2=room_floor()), **room_case),
        Case('panel_through_wall', lambda: room(panel=panel()), **room_case),
        # Area mode cannot sample an instance: it must be skipped (or sampled), not crash.
        Case('instance_in_area_mode', lambda: room(
            group={'type': 'shapegroup', 'box': {'type': 'cube', 'bsdf': _white()}},
            copy={'type': 'instance', 'shapegroup': {'type': 'ref', 'id': 'group'},
                  'to_world': mi.ScalarTransform4f().translate([0.0, 0.5, 0.0])
                  @ mi.ScalarTransform4f().scale(0.2)}), **room_case,
             known='area mode skips the instance with a warning: its light is missing '
                   '(surfel_mode camera samples instances)'),
    ]
    out += [
        Case('zero_area_mesh_only', lambda: open_scene(
            degenerate=zero_area_mesh({'type': 'diffuse'})), 1.0, 1e-6, 'exact', quick=True,
             known='issue 11 item 4: a scene of zero area crashes the surfel placement'),
        Case('no_emitters', lambda: room(emitter=False), 0.0, 0.0, 'exact',
             integrator=dict(ROOM_PCB), quick=True),
        Case('no_shapes', lambda: mi.load_dict({'type': 'scene', 'sensor': _sensor(
            16, 45, mi.ScalarTransform4f())}), 0.0, 0.0, 'exact', quick=True),
        Case('environment_only', lambda: open_scene(), 1.0, 1e-6, 'exact', quick=True),
        Case('environment_only_pcb_surfels', lambda: open_scene(), 1.0, 1e-6, 'exact',
             integrator={'type': 'pcb_surfels', 'surfels': 2000}, quick=True,
             known='issue 11 item 4: pcb_surfels refuses a scene without shapes'),
        # A one-sided diffuse plane filling the view under the sky: irradiance pi, so rho.
        Case('environment_plane_rho0.5', lambda: open_scene(plane={
            'type': 'rectangle', 'to_world': mi.ScalarTransform4f().rotate([1, 0, 0], -90)
            @ mi.ScalarTransform4f().scale(10.0),
            'bsdf': {'type': 'diffuse', 'reflectance': 0.5}}), 0.5, NOISE, 'furnace',
            quick=True),
    ]
    out += suite_cases()
    return out


def room_floor():
    """A second floor exactly on the room's (same white material)."""
    return {'type': 'rectangle', 'bsdf': _white(),
            'to_world': mi.ScalarTransform4f().translate([0, -1, 0])
            @ mi.ScalarTransform4f().rotate([1, 0, 0], -90)}


def panel():
    """A white panel, 1 x 1, turned 45 degrees to face the camera and the red wall, half
    inside the room and half behind its back wall (z = -1)."""
    return {'type': 'rectangle', 'bsdf': _white(),
            'to_world': mi.ScalarTransform4f().translate([0, -0.2, -1])
            @ mi.ScalarTransform4f().rotate([0, 1, 0], 45) @ mi.ScalarTransform4f().scale(0.5)}


SUITE_CAUSES = {'mirror_glass': 'light focused by glass and mirrors onto diffuse surfaces '
                                '(caustics) reaches surfels only through their cosine rays '
                                '(light_samples of them): noisy and low at 32x32, 16 spp; '
                                'at 256x256, 64 spp see docs/RESULTS.md',
                'thin_blind': 'at 32x32 the blind\'s slats are under a pixel wide, so the '
                              'image mean weighs a few slat pixels heavily; at 64x64 its '
                              'channel means are within 0.2 % of path (docs/RESULTS.md)'}


def suite_cases(res=32):
    """scenes/*.xml at res x res, full light transport, against their stored reference
    (its channel means do not depend on the resolution) or else path."""
    out = []
    for path in sorted(glob.glob(os.path.join(SCENE_DIR, '*.xml'))):
        name = os.path.splitext(os.path.basename(path))[0]
        refs = sorted(glob.glob(os.path.join(REFERENCE_DIR, f'{name}_full_*.exr')),
                      key=lambda f: int(f.rsplit('_', 1)[1][:-4]))
        out.append(Case(f'scene_{name}', lambda p=path: suite_scene(p, res),
                        refs[0] if refs else 'path', PATH_ACCURACY, 'path', integrator=None,
                        spp=16, path_spp=64, known=SUITE_CAUSES.get(name, '')))
    return out


# -- running a case ---------------------------------------------------------------------------

class _WarningLog(mi.Appender):
    """Collects Mitsuba's warnings (and errors) while a case runs."""

    def __init__(self):
        super().__init__()
        self.lines = []

    def append(self, level, text):
        if level >= mi.LogLevel.Warn:
            self.lines.append(text.strip())

    def log_progress(self, *args):
        pass


def _channel_means(image):
    return np.asarray(image, np.float64).reshape(-1, np.shape(image)[-1])[:, :3].mean(axis=0)


def _path_reference(scene, spp):
    """Channel means of PATH_PASSES independent path renders, and their standard error."""
    integrator = mi.load_dict({'type': 'path'})
    means = np.array([_channel_means(mi.render(scene, integrator=integrator, spp=spp,
                                               seed=1000 + k)) for k in range(PATH_PASSES)])
    return means.mean(axis=0), means.std(axis=0, ddof=1) / math.sqrt(PATH_PASSES)


def relative_error(value, expected):
    """Largest per-channel |value - expected| / expected (absolute where expected is 0)."""
    value, expected = np.asarray(value, np.float64), np.asarray(expected, np.float64)
    scale = np.where(expected != 0, np.abs(expected), 1.0)
    return float(np.max(np.abs(value - expected) / scale))


def run_case(case, debug=False):
    """Renders one case and judges it; any exception becomes a FAIL row with its message."""
    row = Row(case.name, known=case.known)
    appender = _WarningLog()
    logger = mi.logger()
    logger.add_appender(appender)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter('always')
            scene = case.scene()
            integrator = scene.integrator() if case.integrator is None \
                else mi.load_dict(case.integrator)
            row.seconds, image = timed(lambda: mi.render(scene, integrator=integrator,
                                                         spp=case.spp))
            image = np.array(image)
            row.pcb = _channel_means(image)
            expected, sigma = _expected(case, scene, row)
        notes = [str(w.message).splitlines()[0] for w in caught] + appender.lines
        _judge(case, row, image, expected, sigma, notes)
    except Exception as error:  # noqa: BLE001  (a crash is a result: one line in the table)
        row.verdict, row.note = 'FAIL', (
            f'crash: {type(innermost(error)).__name__}: {error_line(error)}'[:200])
        if debug:
            traceback.print_exc()
    finally:
        logger.remove_appender(appender)
        dr.flush_malloc_cache()
    return row


def _expected(case, scene, row):
    """(expected channel means, their standard error); fills the path column."""
    if isinstance(case.expected, str) and case.expected == 'path':
        mean, sigma = _path_reference(scene, case.path_spp)
        row.path = mean
        return mean, sigma
    row.path = _channel_means(mi.render(scene, integrator=mi.load_dict({'type': 'path'}),
                                        spp=case.path_spp, seed=1000))
    if isinstance(case.expected, str):
        return _channel_means(read_exr(case.expected)), np.zeros(3)
    return np.broadcast_to(np.asarray(case.expected, np.float64), (3,)).copy(), np.zeros(3)


def _judge(case, row, image, expected, sigma, notes):
    row.expected = expected
    bad = int(np.count_nonzero(~np.isfinite(image)))
    row.note = '; '.join(dict.fromkeys(notes))[:200]
    if bad:
        row.verdict, row.note = 'FAIL', f'{bad} NaN/Inf values; ' + row.note
        return
    if not notes and case.must_warn:
        row.note = 'no warning: the solution does not exist'
    if case.rho is not None:
        # The energy lost per bounce that explains pcb's mean: 1/L = 1 - rho (1 - leak),
        # beside the fraction of the camera gathers that sees out of the closed shell.
        leak = (1.0 / float(np.mean(row.pcb)) - (1.0 - case.rho)) / case.rho
        seen_out = (f'sees out {image[..., 3].mean():.2g}'
                    if (case.integrator or {}).get('aovs') == 'ao' else '')
        row.note = '; '.join(filter(None, (row.note, f'leak {leak:.2g} per bounce', seen_out)))
    if case.must_warn:
        row.verdict = 'pass' if notes else 'FAIL'
        return
    row.error = relative_error(row.pcb, expected)
    if case.kind == 'furnace':
        # The answer is the same in every pixel: all their spread is pcb's own noise.
        pixels = image.reshape(-1, image.shape[-1])[:, :3]
        sigma = sigma + pixels.std(axis=0) / math.sqrt(len(pixels))
    floor = np.where(expected != 0, np.abs(expected), 1.0)
    row.tolerance = case.tolerance + 3.0 * float(np.max(sigma / floor))
    row.verdict = 'pass' if row.error <= row.tolerance else 'FAIL'


# -- the report -------------------------------------------------------------------------------

def _fmt(values):
    if values is None:
        return '-'
    values = np.asarray(values, np.float64)
    if np.allclose(values, values[0], rtol=1e-6, atol=0) or not np.all(np.isfinite(values)):
        return f'{values[0]:.4g}'
    return ' / '.join(f'{v:.4g}' for v in values)


COLUMNS = ('case', 'expected', 'pcb', 'path', 'error', 'tolerance', 'verdict', 'time', 'note')


def row_cells(row):
    pct = (lambda x: '-' if math.isnan(x) else f'{100 * x:.3g} %')
    return (row.name, _fmt(row.expected), _fmt(row.pcb), _fmt(row.path), pct(row.error),
            pct(row.tolerance), row.verdict, f'{row.seconds:.2f} s', row.note)


def markdown(rows, command, variant, seconds):
    lines = ['# Stability report', '',
             f'Generated by `{command}` on {time.strftime("%Y-%m-%d %H:%M")}, '
             f'variant `{variant}`, {device_label()}; {seconds:.0f} s in all.', '',
             'Each case is a small scene with its expected answer: analytic where one exists, '
             "else Mitsuba's `path` on the same scene (or the suite scene's stored reference in "
             '`reference_renders/`). Values are the image channel means (one number where the '
             'three agree); `path` is a path render of the same scene for comparison; `error` is '
             "pcb's largest per-channel relative error (absolute where the answer is 0); `time` "
             "is pcb's render with its bake. A NaN/Inf, a crash, or an error above the tolerance "
             'is a FAIL.', '', '## Tolerances', '']
    lines += [f'- **{kind}**: {text}' for kind, text in TOLERANCES.items()]
    lines += ['', 'The furnace bound: a closed scene loses no energy in exact arithmetic (the '
              "gather's pixel weights sum to pi and every pixel sees a surfel), so the only "
              'bias is float32 round-off, amplified by the bounce series 1 / (1 - rho); the '
              'noise budget covers the Monte Carlo direct light of 5000 surfels x 4 light '
              'samples and of the camera rays.', '',
              f'{sum(r.verdict == "pass" for r in rows)} of {len(rows)} cases pass.', '',
              '| ' + ' | '.join(COLUMNS) + ' |', '|' + ' --- |' * len(COLUMNS)]
    lines += ['| ' + ' | '.join(c.replace('|', '/') for c in row_cells(r)) + ' |' for r in rows]
    failed = [r for r in rows if r.verdict != 'pass']
    if failed:
        lines += ['', '## Failing cases', '']
        lines += [f'- **{r.name}**: {r.note or f"error {100 * r.error:.3g} %"}. Cause: '
                  f'{r.known or "not explained yet"}.' for r in failed]
    return '\n'.join(lines) + '\n'


def write_atomically(path, text):
    """Writes text to a temporary file beside `path`, then renames it over `path`."""
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix='.' + os.path.basename(path) + '.', dir=folder)
    try:
        with os.fdopen(fd, 'w') as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


def select(all_cases, quick=False, only=()):
    """The cases to run: the quick ones, and/or those whose name matches a pattern."""
    chosen = [c for c in all_cases if c.quick or not quick]
    if only:
        chosen = [c for c in chosen if any(fnmatch.fnmatch(c.name, p) for p in only)]
        if not chosen:
            raise SystemExit(f'mi_pcb.stress: no case matches {" ".join(only)}')
    return chosen


def main(argv=None):
    parser = argparse.ArgumentParser(prog='python -m mi_pcb.stress',
                                     description=__doc__.splitlines()[0])
    parser.add_argument('-m', '--variant',
                        help='Mitsuba variant (default: cuda_ad_rgb where usable)')
    parser.add_argument('--quick', action='store_true',
                        help='only the cases small enough for a test')
    parser.add_argument('--only', nargs='+', default=(), metavar='NAME',
                        help='case names or shell patterns (furnace_*)')
    parser.add_argument('-o', '--output', default=DEFAULT_OUTPUT, help='Markdown report')
    parser.add_argument('--debug', action='store_true', help="print each crash's traceback")
    args = parser.parse_args(argv)
    variant = select_variant(args.variant)
    chosen = select(cases(), args.quick, args.only)
    start, rows = time.perf_counter(), []
    for k, case in enumerate(chosen):
        print(f'[{k + 1}/{len(chosen)}] {case.name} ...', flush=True)
        rows.append(run_case(case, args.debug))
        cells = row_cells(rows[-1])
        print('    ' + '  '.join(f'{c}={v}' for c, v in zip(COLUMNS[1:], cells[1:])), flush=True)
    seconds = time.perf_counter() - start
    command = 'python -m mi_pcb.stress ' + ' '.join(argv if argv is not None else sys.argv[1:])
    print()
    for cells in [COLUMNS] + [row_cells(r) for r in rows]:
        print('  '.join(f'{c:<{w}}' for c, w in zip(cells, (30, 22, 22, 22, 9, 9, 7, 9, 0))))
    write_atomically(args.output, markdown(rows, command.strip(), variant, seconds))
    print(f'\n{sum(r.verdict == "pass" for r in rows)} of {len(rows)} pass; '
          f'{seconds:.0f} s; wrote {args.output}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
