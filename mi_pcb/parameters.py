"""Every parameter of mi_pcb's plugins and of ``mi_pcb.bake``, in one table: its name,
type, default, range and doc line. The table validates (one error style, naming the
parameter), fills ``to_string()``, and generates the plugins' ``.. pluginparameters::``
rows and the README's tables (``scripts/make_parameter_docs.py``; a test keeps them
equal).

Groups: ``bake`` (the point cloud: the same names in ``mi_pcb.bake`` and every plugin),
``pcb`` and ``pcb_surfels`` (each plugin's own).
"""

import math
import os
from dataclasses import dataclass

#: Bytes of local memory per lane and raster pixel in the gather: nearest depth (float),
#: element id (uint32) and nearest rim depth (float).
RASTER_BYTES_PER_PIXEL = 12
#: Local memory per lane that a GPU launch of a large image can hold: at res 32 the raster
#: takes 12 KiB a lane; at 64 it would take 48 KiB, which no launch of a 512x512 image fits.
MAX_RASTER_RES = 32

#: Peak host memory of a bake per requested surfel: 600-640 bytes per placed surfel
#: measured (llvm_ad_rgb, 2e5 and 1e6 surfels, peak RSS), twice as many surfels placed
#: where every surface is two-sided (back twins).
BAKE_BYTES_PER_SURFEL = 1300


def host_memory_bytes():
    """Physical memory of this host."""
    return os.sysconf('SC_PAGE_SIZE') * os.sysconf('SC_PHYS_PAGES')


def max_surfels():
    """the surfels whose bake fits this host's memory"""
    return host_memory_bytes() // BAKE_BYTES_PER_SURFEL


def _max_surfels_reason():
    return (f'a bake takes {BAKE_BYTES_PER_SURFEL} bytes per surfel and this host has '
            f'{host_memory_bytes() / 2**30:.1f} GiB of memory')


# Surfel counts (mi_pcb.surfels.allocate_counts, and the default of `surfels`).
#: Fewest surfels a shape gets, while those floors take at most FLOOR_SHARE of the
#: total. N discs on a sphere of radius R (radius r = 2R / sqrt(N)), splatted at 1.5 r,
#: widen its outline: a disc tangent near the outline overhangs it by (1.5 r)^2 / 2R, so
#: the outline grows by up to 4 * 1.5^2 / N of its area; 180 keep that within 5 %. By
#: area alone a 2.5-cm light sphere in a 2-m room got 10 of 30 000, an outline nearly
#: twice the sphere's, hiding the ceiling above it.
MIN_SURFELS_PER_SHAPE = 180
FLOOR_SHARE = 0.25

#: The surfel count of a bake that names none (``surfels=0``): the Cornell box kept its
#: error from 200 000 surfels down to 20 000 at 512x512 (issue 9), and the suite's
#: rooms theirs at 256x256 from 30 000 down to 20 000 (docs/RESULTS.md); raised
#: so that every shape's floor fits in FLOOR_SHARE, at most AUTO_SURFELS_MAX.
AUTO_SURFELS = 20_000
AUTO_SURFELS_MAX = 200_000


def auto_surfel_count(shape_count):
    """The surfels of a bake of `shape_count` shapes that names no count."""
    floors = math.ceil(MIN_SURFELS_PER_SHAPE * shape_count / FLOOR_SHARE)
    return min(AUTO_SURFELS_MAX, max(AUTO_SURFELS, floors))


TYPES = {'int': '|int|', 'float': '|float|', 'bool': '|bool|', 'string': '|string|'}


@dataclass(frozen=True)
class Parameter:
    name: str
    type: str            # 'int', 'float', 'bool' or 'string'
    default: object
    doc: str             # one paragraph; the range is appended from low/high/choices
    groups: tuple        # 'bake', 'pcb', 'pcb_surfels'
    low: object = None   # inclusive bounds (None: unbounded; `high` may be a function
    high: object = None  # of no arguments, with `high_reason` saying why)
    high_reason: object = None
    low_open: bool = False
    choices: tuple = ()
    default_doc: str = ''  # the default in words, where it is not a literal

    def range_text(self):
        if callable(self.high):
            return f">= {self.low}, and at most {self.high.__doc__.strip().rstrip('.')}"
        if self.choices:
            return 'one of ' + ', '.join(f'``{c}``' for c in self.choices)
        if self.low is not None and self.high is not None:
            return f"in {'(' if self.low_open else '['}{self.low}, {self.high}]"
        if self.low is not None:
            return f"{'>' if self.low_open else '>='} {self.low}"
        return ''

    def check(self, value):
        """`value` converted to the parameter's type, or ValueError naming it."""
        def fail(what):
            raise ValueError(f"mi_pcb: parameter '{self.name}' {what} (got {value!r})")
        if self.type == 'int':
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                fail('must be an integer')
            if isinstance(value, float):
                if not value.is_integer():
                    fail('must be an integer')
                value = int(value)
        elif self.type == 'float':
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value):
                fail('must be a finite number')
            value = float(value)
        elif self.type == 'bool':
            if not isinstance(value, bool):
                fail('must be true or false')
        elif not isinstance(value, str):
            fail('must be a string')
        if self.choices and value not in self.choices:
            fail(f'must be {self.range_text()}')
        if self.low is not None and (value < self.low or (self.low_open and value == self.low)):
            fail(f'must be {self.range_text()}')
        if callable(self.high) and value > self.high():
            fail(f'must be at most {self.high()}: {self.high_reason()}')
        if not callable(self.high) and self.high is not None and value > self.high:
            fail(f'must be {self.range_text()}')
        return value

    def default_text(self):
        if self.default_doc:
            return self.default_doc
        if self.type == 'bool':
            return 'yes' if self.default else 'no'
        if self.type == 'string':
            return f'``{self.default}``' if self.default else 'none'
        return f'{self.default}'


def _p(*args, **kwargs):
    return Parameter(*args, **kwargs)


PARAMETERS = (
    # The point cloud (mi_pcb.bake and every plugin).
    _p('surfels', 'int', 0, 'Target surfel count. ``area`` mode places exactly this '
       'many (plus a back-facing twin per surfel of a two-sided material; at least one per '
       'shape); ``camera`` mode reaches it by a pilot pass. 0: chosen from the number of '
       f'the scene\'s shapes: {AUTO_SURFELS}, or {round(MIN_SURFELS_PER_SHAPE / FLOOR_SHARE)} '
       f'per shape where that is more (room for {MIN_SURFELS_PER_SHAPE} a shape in area '
       f'mode), at most {AUTO_SURFELS_MAX}.',
       ('bake',), low=0, high=max_surfels, high_reason=_max_surfels_reason,
       default_doc='0 (from the scene)'),
    _p('surfel_mode', 'string', 'area', '``area``: stratified, area-proportional placement '
       f'over every shape, with at least {MIN_SURFELS_PER_SHAPE} a shape while those take at '
       f'most {FLOOR_SHARE:.0%} of the count. ``camera``: rays from the sensor through a frustum enlarged by '
       '``frustum_scale`` and bundles of parallel lines, a surfel at every surface each '
       'crosses (use it for scenes with instances, which area mode cannot sample).',
       ('bake',), choices=('area', 'camera')),
    _p('leaf_size', 'int', 8, 'Most surfels per octree leaf.', ('bake',), low=1, high=1024),
    _p('light_samples', 'int', 16, 'Emitter samples (with visibility) per surfel for its '
       'direct light, stratified per surfel and each taken at its own point of the '
       'surfel\'s disc where it can (its light is then close to the mean over the area '
       'it stands for); raised to the number of emitters where the scene has more (at '
       'most 1024), so that every surfel samples each of them.',
       ('bake',), low=1),
    _p('frustum_scale', 'float', 1.5, '``camera`` mode: enlargement of the sensor\'s '
       'frustum per image axis.', ('bake',), low=1.0),
    _p('seed', 'int', 0, "Seed of the surfels' light samples.", ('bake',), low=0),
    # Both plugins.
    _p('point_cloud', 'string', '', 'A ``.npz`` cloud written by ``PointCloud.save`` to '
       'render instead of baking; a relative path is resolved against the scene file\'s '
       'folder.', ('pcb', 'pcb_surfels')),
    _p('force_point_cloud', 'bool', False, 'Render with ``point_cloud`` even when its file '
       'records another scene (a mismatch is refused).', ('pcb', 'pcb_surfels')),
    _p('cache', 'string', None, 'Folder of baked clouds keyed by the scene\'s content, '
       'the bake settings and mi_pcb\'s code: a later render of the same scene, in any '
       'process, loads its cloud; any change to the scene, its meshes or textures, or to '
       'mi_pcb, bakes anew. An empty '
       'string turns it off.', ('pcb', 'pcb_surfels'),
       default_doc='``$MI_PCB_CACHE``, else ``~/.cache/mi_pcb``'),
    _p('hide_emitters', 'bool', False, 'Hide directly visible emitters and the '
       'environment.', ('pcb', 'pcb_surfels')),
    # pcb_surfels.
    _p('radius_scale', 'float', 1.5, 'Discs are intersected at this multiple of their '
       'radius, closing the gaps between neighbours (their areas stay as baked).',
       ('pcb_surfels',), low=1.0, high=4.0),
    # pcb.
    _p('max_depth', 'int', -1, 'As for ``path``: 1 shows emitters only, 2 adds direct '
       'light, 3 one indirect bounce, ...; -1 is the converged solution (-1 or >= 1).',
       ('pcb',), low=-1),
    _p('max_solid_angle', 'float', 0.03, 'An octree node whose area over squared distance '
       'is below this (sr) is gathered as one cluster; smaller is slower and more '
       'accurate.', ('pcb',), low=0.0, high=round(4 * math.pi, 4)),
    _p('max_spread_solid_angle', 'float', 0.0005, 'A cluster whose surfels\' light varies '
       '(spread s: the area-weighted standard deviation of their radiance over its mean) '
       'is accepted only where its solid angle times s / 2, a bound of the light it shows '
       'in the wrong place where part of it is hidden (in units of its mean radiance), is '
       'below this (sr); nodes of uniform light are cut by ``max_solid_angle`` alone. '
       'Smaller is slower and more accurate near shadow and light edges.',
       ('pcb',), low=0.0, high=round(4 * math.pi, 4)),
    _p('raster_res', 'int', 12, 'Pixels per axis of the gather raster (a Nusselt-analog grid '
       'over the hemisphere, about 0.785 res^2 pixels used; 12 bytes of local memory per '
       'pixel and lane).', ('pcb',), low=2, high=MAX_RASTER_RES),
    _p('radius_scale', 'float', 1.5, 'Discs are splatted out to this multiple of their '
       'radius (clusters as their own projected area); the excess only flags pixels for an '
       'exact ray cast. Values below 1.5 act as 1.5 (true-size discs leave gaps between '
       'them).', ('pcb',), low=1.0, high=4.0),
    _p('gather_samples', 'int', 1, 'Samples of each grid pixel (``gather_spacing``) that '
       'gather indirect light; the pixel keeps the mean of those on the surface of its '
       'first, and the samples of the pixels around share it, so more spp clean direct '
       'light and edges without more gathers. A sample that no grid pixel stands in for '
       'shares a gather with the samples of its pixel on its own surface.', ('pcb',),
       low=1),
    _p('emitter_samples', 'int', 0, 'Emitter samples (each with its shadow ray) per '
       'camera sample for the direct light at the shaded hit, stratified over the '
       'emitters and weighted against its one BSDF sample; more clean the direct light of '
       'many or small lights for far less than more spp (no more gathers, camera rays or '
       'BSDF samples). 0: one per emitter of the scene, at most 64.', ('pcb',), low=0,
       default_doc='0 (one per emitter, at most 64)'),
    _p('gather_spacing', 'int', 4, 'Pixels between the gathers of a sparse grid (each '
       'image axis); the pixels in between interpolate its irradiance with geometry-aware '
       'weights and gather themselves where the geometry or the gathered light changes '
       '(silhouettes, creases, contact shadows; see ``gather_lattice``) and on glossy '
       'surfaces. 1: every pixel gathers.', ('pcb',), low=1),
    _p('gather_lattice', 'bool', False, 'With ``gather_spacing`` above 2: a diffuse '
       'sample that the grid cannot serve interpolates a lattice of every 2nd pixel where '
       'each corner of its lattice cell that carries a weight (1, 2 or 4 of them) lies on '
       'its own surface, instead of gathering itself (the lattice points, the first sample '
       'of their pixel, gather where asked). Silhouettes and creases still gather '
       'themselves; light changes that the grid found (contact shadows) are interpolated '
       'from the lattice, whose test is geometric only. About half the own gathers '
       '(Cornell box 1000x1000, gather_spacing 8); the indirect light\'s relMSE against '
       'every pixel gathering grows by 1.4 % there and by 6-59 % at 192x192 (suite scenes, '
       'gather_spacing 4 and 8, 4 spp), more at smaller images.', ('pcb',)),
    _p('bounce_tolerance', 'float', 1e-3, '``max_depth=-1``: update at which the surfel '
       'bounces stop (every surfel\'s update within this fraction of its own light), '
       'or the geometric tail is added once the decay ratio of the updates is '
       'stable.', ('pcb',), low=0.0, high=1.0, low_open=True),
    _p('max_bounces', 'int', 64, '``max_depth=-1``: most surfel bounces.', ('pcb',), low=1),
    _p('env_light', 'string', 'auto', 'How the environment light (``envmap``, ``constant``) '
       'reaches diffuse surfaces where the gather runs (``max_depth`` -1 or >= 3). '
       '``raster``: through the gather raster, from a prefiltered copy, occluded by the '
       'cloud and free of sampling noise (the camera pass leaves it out of its emitter and '
       'BSDF samples there; surfaces with glossy or delta lobes sample it; the ``direct`` '
       'output holds none of it, ``indirect`` all). ``sample``: emitter and BSDF sampling, '
       'as for every other emitter. ``auto``: the raster, with the bright peaks of an '
       '``envmap`` (a sun) split off and sampled (``direct`` holds those), unless the scene '
       'has glass, null surfaces or instances (the raster would see the environment '
       'through them); sampling otherwise. Area, point and directional lights are always '
       'sampled.', ('pcb',), choices=('auto', 'raster', 'sample')),
    _p('aovs', 'string', '', 'Comma-separated extra outputs: ``direct``, ``indirect`` (RGB '
       'each), ``ao`` (point-based ambient occlusion: unoccluded cosine-weighted '
       'fraction), ``cost`` (gather loop iterations).', ('pcb',)),
)


def parameters(group):
    """The parameters of a group ('bake', 'pcb', 'pcb_surfels'), in table order; a
    plugin's also include the bake group's."""
    own = [p for p in PARAMETERS if group in p.groups]
    return own if group == 'bake' else [p for p in PARAMETERS if 'bake' in p.groups] + own


def parameter(group, name):
    return next(p for p in parameters(group) if p.name == name)


def read(props, group, defaults=None):
    """{name: checked value} of every parameter of `group` from a Mitsuba ``Properties``
    (or a dict); `defaults` supplies defaults the table cannot hold (the cache folder)."""
    defaults = dict(defaults or {})
    values = {}
    for p in parameters(group):
        if p.name in props:
            values[p.name] = p.check(props[p.name])
        else:
            values[p.name] = defaults.get(p.name, p.default)
    if group == 'pcb' and values['max_depth'] == 0:
        raise ValueError("mi_pcb: parameter 'max_depth' must be -1 or at least 1 (got 0)")
    return values


def to_string(class_name, values):
    body = ',\n'.join(f'  {k} = {v!r}' for k, v in values.items())
    return f'{class_name}[\n{body}\n]'


def rst_rows(group):
    """The ``.. pluginparameters::`` rows of a plugin's docstring."""
    rows = []
    for p in parameters(group):
        extra = f' Range: {p.range_text()}.' if p.range_text() and not p.choices else ''
        rows.append(f' * - {p.name}\n   - {TYPES[p.type]}\n   - {p.doc}{extra} '
                    f'(Default: {p.default_text()})\n')
    return '\n'.join(rows)


def with_parameter_rows(docstring, group):
    """`docstring` with the table's rows after its ``.. pluginparameters::`` line
    (indented as that line)."""
    head, marker, tail = docstring.partition('.. pluginparameters::\n')
    indent = head[len(head.rstrip(' ')):]
    rows = '\n'.join(indent + line if line else line
                     for line in rst_rows(group).splitlines())
    return f'{head}{marker}\n{rows}\n{tail}'


def markdown_table(group, own_only=True):
    """The README's table of a group (a plugin's own parameters unless not `own_only`)."""
    chosen = [p for p in PARAMETERS if group in p.groups] if own_only else parameters(group)
    lines = ['| name | type | meaning | default |', '| --- | --- | --- | --- |']
    for p in chosen:
        doc = p.doc.replace('``', '`')
        if p.range_text() and not p.choices:
            doc += f' Range: {p.range_text()}.'
        default = p.default_text().replace('``', '`')
        lines.append(f'| `{p.name}` | {p.type} | {doc} | {default} |')
    return '\n'.join(lines)
