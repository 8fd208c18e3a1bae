"""``mi-pcb diagnose``: pcb's error against a reference, split into its sources.

Each source is measured by rendering the scene again, at the same resolution, with one
approximation replaced by its exact (or converged) version, and comparing both renders
with the reference (relMSE, and the worst channel's mean bias):

* ``direct``: the camera pass's sampling noise (emitters seen, direct light by
  emitter and BSDF sampling, the delta chain's choices): pcb's camera pass at the
  render's spp is swapped for the same pass at ``direct_spp``;
* ``light``: the surfels' direct light, from ``LIGHT_SAMPLES_FACTOR`` x the light samples;
* ``density``: the cloud's density, ``SURFELS_FACTOR`` x the surfels;
* ``raster``: the gather raster's resolution and aliasing, ``RASTER_RES_FACTOR`` x
  ``raster_res`` (at most its range's top);
* ``clusters``: no clusters (``max_solid_angle`` 0: every surfel splatted as a disc);
* ``cloud``: those four together;
* ``indirect``: pcb's indirect light swapped for the path-traced one (reference minus
  the converged camera pass): what every cloud approximation and the transport the
  cloud does not carry cost together;
* ``transport``: from the ``cloud`` row's render to the ``indirect`` row's: what is
  left with every cloud setting converged, the light the cloud does not carry (glass's
  reflection, mirrors and glass at a finite max_depth, ...).

pcb's image is its camera pass C (emitters and direct light at the first non-delta
hit, times the delta chain's throughput) plus the gathered light times that
throughput. Its ``direct`` AOV leaves the throughput out, so C is rendered apart: the
same integrator with its gather switched off, the same seed and spp, draws the same
samples (the gather consumes none), so P - C is exactly pcb's indirect light in the
image. The converged pass C_N is the same pass at ``direct_spp``; path's indirect light
is then R - C_N, which splits path's light the same way at every delta surface.
"""

import os
import time

import drjit as dr
import mitsuba as mi
import numpy as np

from . import SUPPORTED_VARIANTS
from .atomic_write import write_csv as write_columns
from .compare import path_reference, read_rows, reference_path
from .device_info import device_label
from .images import read_exr, write_exr
from .metrics import relmse
from .parameters import parameter
from .surfels import surfel_count
from .timing import timed

#: Exact versions of the cloud's approximations, as multiples of the render's settings
#: (large enough that a further step changes the error far less than the step did).
LIGHT_SAMPLES_FACTOR = 16
SURFELS_FACTOR = 4
RASTER_RES_FACTOR = 3

SOURCES = ('direct', 'light', 'density', 'raster', 'clusters', 'cloud', 'indirect',
           'transport')
CLOUD_SOURCES = ('light', 'density', 'raster', 'clusters')

#: Seed of the converged camera pass's first pass (the default render's passes count
#: up from 0, the reference's from REFERENCE_SEED: all independent).
CONVERGED_SEED = 1 << 16
REFERENCE_SEED = 1 << 20

#: A render is split into passes of at most this many samples (lanes) at a time.
LANES_PER_PASS = 1 << 22

#: 'before' is the baseline's render (the default one, or the cloud row's for transport),
#: 'after' the render with the source replaced; bias is the worst channel's mean bias.
CSV_COLUMNS = ('scene', 'source', 'setting', 'baseline', 'relmse_before', 'relmse_after',
               'reduction', 'reduction_fraction', 'bias_before', 'bias_after',
               'bias_before_rgb', 'bias_after_rgb', 'seconds', 'res', 'spp',
               'max_depth', 'reference', 'variant', 'device', 'reference_noise')
#: Columns a CSV of an older mi_pcb lacks (read as empty).
OPTIONAL_COLUMNS = ('reference_noise',)


def channel_bias(image, ref):
    """Per RGB channel, (mean(image) - mean(ref)) / mean(ref)."""
    ref_mean = np.mean(np.asarray(ref, np.float64), axis=(0, 1))
    return (np.mean(np.asarray(image, np.float64), axis=(0, 1)) - ref_mean) / \
        np.maximum(ref_mean, 1e-30)


def worst(bias):
    """The channel bias of largest magnitude, with its sign."""
    return float(bias[np.argmax(np.abs(bias))])


def pcb_properties(integrator, max_depth):
    """A load_dict of the scene's own pcb settings (defaults when it has another
    integrator), at `max_depth`. A stored ``point_cloud`` is left out: the rows bake."""
    props = {'type': 'pcb', 'max_depth': max_depth}
    own = getattr(integrator, 'parameters', None)
    if own is None or type(integrator).__name__ != 'PcbIntegrator':
        return props
    props.update({k: v for k, v in own.items()
                  if k not in ('max_depth', 'point_cloud', 'force_point_cloud', 'aovs')})
    return props


def exact_settings(props, scene):
    """Per cloud source, the settings that replace its approximation (the density's
    from the count the default bakes, where the scene names none)."""
    def value(name):
        return props.get(name, parameter('pcb', name).default)
    raster = parameter('pcb', 'raster_res')
    return {'light': {'light_samples': value('light_samples') * LIGHT_SAMPLES_FACTOR},
            'density': {'surfels': surfel_count(scene, value('surfels')) * SURFELS_FACTOR},
            'raster': {'raster_res': min(raster.high, value('raster_res') * RASTER_RES_FACTOR)},
            'clusters': {'max_solid_angle': 0.0}}


def camera_pass_integrator(props):
    """pcb with the cloud's light switched off: its image is the camera pass alone, drawn
    from the same samples as pcb's full render at the same seed and spp. It keeps the
    render's choice of what the gather takes (an environment gathered through the
    raster is left out of its samples here too), and adds nothing of the cloud: neither
    the gather nor the cloud's light by the delta lobes of mixed BSDFs."""
    pcb_class = type(mi.load_dict({'type': 'pcb', 'max_depth': 2}))

    class CameraPass(pcb_class):
        def _indirect(self, sampler, si, ctx, device, solution, active, width, carried,
                      gathered_env=None):
            nothing = dr.zeros(mi.Float, width)
            return dr.zeros(mi.Color3f, width), nothing, nothing

        def _delta_lobe_light(self, sampler, si, bsdf, device, solution, active):
            return dr.zeros(mi.Color3f, dr.width(si.p))

    properties = mi.Properties('pcb')
    for key, value in props.items():
        if key != 'type':
            properties[key] = value
    return CameraPass(properties)


def render_passes(scene, integrator, spp, seed):
    """Renders at `spp` in passes of at most LANES_PER_PASS samples, averaged (equal
    spp per pass): high spp without a wavefront of res^2 x spp lanes."""
    size = scene.sensors()[0].film().crop_size()
    per_pass = max(1, min(spp, LANES_PER_PASS // int(size[0] * size[1])))
    passes = -(-spp // per_pass)
    total = None
    for k in range(passes):
        image = np.array(mi.render(scene, integrator=integrator, spp=per_pass,
                                   seed=seed + k), np.float64)
        total = image if total is None else total + image
    return total / passes


def load_reference(scene, name, max_depth, res, reference, ref_spp, out_dir, log):
    """(image, description, its own noise or None): --reference, else the stored one,
    else a path render (written to `out_dir` so that the next run can pass it as
    --reference), whose noise :func:`mi_pcb.compare.path_reference` estimates."""
    from .cli import REFERENCE_DIR
    if reference:
        return read_exr(reference), reference, None
    stored = reference_path(REFERENCE_DIR, name, max_depth, res)
    if os.path.exists(stored):
        return (read_exr(stored), os.path.relpath(stored, os.path.dirname(REFERENCE_DIR)),
                None)
    log(f'  {name}: no stored {os.path.basename(stored)}; rendering path at {ref_spp} spp')
    size = scene.sensors()[0].film().crop_size()
    per_pass = max(1, LANES_PER_PASS // int(size[0] * size[1]))
    seconds, (image, noise) = timed(lambda: path_reference(scene, max_depth, ref_spp,
                                                           REFERENCE_SEED, per_pass))
    os.makedirs(out_dir, exist_ok=True)
    path = reference_path(out_dir, name, max_depth, res)
    write_exr(path, image, metadata=dict(spp=ref_spp, variant=mi.variant(),
                                         device=device_label(), seconds=seconds,
                                         noise=noise))
    log(f"  {name}: reference {seconds:.1f} s -> {path}; its own noise adds relMSE "
        f'{noise:.2e} to every error')
    return read_exr(path), f'path {ref_spp} spp ({os.path.basename(path)})', noise


def diagnose_scene(scene_file, res=64, spp=64, max_depth=-1, defines=None, reference=None,
                   ref_spp=16384, direct_spp=16384, sources=SOURCES, out_dir='.', log=print):
    """The error budget of one scene: (rows, images). Rows are dicts of CSV_COLUMNS;
    images maps 'default', 'reference', 'camera_pass', 'camera_pass_converged' and each
    source to its (H, W, 3) float64 image."""
    name = os.path.splitext(os.path.basename(scene_file))[0]
    scene = mi.load_file(scene_file, **dict(defines or {}, res=res))
    ref, ref_label, ref_noise = load_reference(scene, name, max_depth, res, reference,
                                               ref_spp, out_dir, log)
    ref = np.asarray(ref, np.float64)
    props = pcb_properties(scene.integrator(), max_depth)
    has_cloud = max_depth == -1 or max_depth >= 3
    if not has_cloud:
        sources = [s for s in sources if s == 'direct' or s == 'indirect']
        log(f'  {name}: max_depth {max_depth} gathers nothing: only the camera-pass rows')
    images, seconds = {'reference': ref}, {}

    def render(key, integrator, n_spp=spp, seed=0):
        start = time.perf_counter()
        images[key] = render_passes(scene, integrator, n_spp, seed)
        seconds[key] = time.perf_counter() - start
        log(f'  {name}: {key:<22} {seconds[key]:7.1f} s  relMSE {relmse(images[key], ref):.3e}')
        return images[key]

    # pcb's own render and its camera pass, from the same samples (seed 0).
    render('default', mi.load_dict(props))
    needs_pass = {'direct', 'indirect', 'transport'} & set(sources)
    if needs_pass:
        render('camera_pass', camera_pass_integrator(props))
        render('camera_pass_converged', camera_pass_integrator(props), direct_spp,
               seed=CONVERGED_SEED)
    default, settings = images['default'], exact_settings(props, scene)
    if 'direct' in sources:
        images['direct'] = default - images['camera_pass'] + images['camera_pass_converged']
    # The cloud rows: fresh integrators (and bakes), the same camera samples.
    for source in CLOUD_SOURCES:
        if source in sources:
            render(source, mi.load_dict(dict(props, **settings[source])))
    if 'cloud' in sources or 'transport' in sources:
        merged = {k: v for source in CLOUD_SOURCES for k, v in settings[source].items()}
        render('cloud', mi.load_dict(dict(props, **merged)))
    if needs_pass - {'direct'}:
        images['indirect'] = images['camera_pass'] + ref - images['camera_pass_converged']
    if 'transport' in sources:
        images['transport'] = images['indirect']

    described = {'direct': f'camera pass at {direct_spp} spp',
                 'cloud': ', '.join(f'{k}={v}' for s in CLOUD_SOURCES
                                    for k, v in settings[s].items()),
                 'indirect': 'indirect = reference - converged camera pass',
                 'transport': 'cloud row -> indirect row'}
    described.update({s: ', '.join(f'{k}={v}' for k, v in settings[s].items())
                      for s in CLOUD_SOURCES})
    variant, device = mi.variant(), device_label()
    rows = []
    for source in (s for s in SOURCES if s in sources):
        baseline = 'cloud' if source == 'transport' else 'default'
        before, after = images[baseline], images[source]
        e0, e1 = relmse(before, ref), relmse(after, ref)
        b0, b1 = channel_bias(before, ref), channel_bias(after, ref)
        rows.append(dict(scene=name, source=source, setting=described[source],
                         baseline=baseline, relmse_before=e0, relmse_after=e1,
                         reduction=e0 - e1, reduction_fraction=(e0 - e1) / e0 if e0 else 0.0,
                         bias_before=worst(b0), bias_after=worst(b1),
                         bias_before_rgb=' '.join(f'{b:+.4f}' for b in b0),
                         bias_after_rgb=' '.join(f'{b:+.4f}' for b in b1),
                         seconds=seconds.get(source, 0.0), res=res, spp=spp,
                         max_depth=max_depth, reference=ref_label,
                         reference_noise=ref_noise, variant=variant, device=device))
    return rows, images


def table(rows):
    """The budget as a Markdown table."""
    lines = ['| scene | source | replaced by | relMSE before | relMSE after | reduction '
             '| worst channel bias before | after |',
             '| --- | --- | --- | --- | --- | --- | --- | --- |']
    for r in rows:
        lines.append(f"| {r['scene']} | {r['source']} | {r['setting']} | "
                     f"{r['relmse_before']:.2e} | {r['relmse_after']:.2e} | "
                     f"{100 * r['reduction_fraction']:+.0f} % | "
                     f"{100 * r['bias_before']:+.2f} % | {100 * r['bias_after']:+.2f} % |")
    return '\n'.join(lines)


def write_csv(path, rows):
    write_columns(path, CSV_COLUMNS, rows)


#: Columns read back as numbers by :func:`read_csv`.
NUMBER_COLUMNS = ('relmse_before', 'relmse_after', 'reduction', 'reduction_fraction',
                  'bias_before', 'bias_after', 'seconds', 'res', 'spp', 'max_depth')


def read_csv(path):
    """The rows of a CSV that :func:`write_csv` wrote, numbers as floats (``res``, ``spp``
    and ``max_depth`` as ints); ValueError naming the file if it is not one."""
    rows = read_rows(path, CSV_COLUMNS, OPTIONAL_COLUMNS, 'diagnose', NUMBER_COLUMNS,
                     OPTIONAL_COLUMNS)
    for row in rows:
        for key in ('res', 'spp', 'max_depth'):
            row[key] = int(row[key])
    return rows


def add_parser(subparsers, parents=()):
    """Defines ``mi-pcb diagnose`` on an argparse subparsers object."""
    p = subparsers.add_parser('diagnose', help="split pcb's error into its sources",
                              parents=parents)
    p.add_argument('scenes', nargs='+', metavar='SCENE.xml', help='Mitsuba XML scenes')
    p.add_argument('-m', '--variant', choices=SUPPORTED_VARIANTS,
                   help='Mitsuba variant (default: cuda_ad_rgb if usable, else llvm_ad_rgb)')
    p.add_argument('-D', '--define', action='append', default=[], metavar='KEY=VALUE',
                   help='set a scene parameter ($KEY in the XML); --res sets res')
    p.add_argument('-o', '--output', default='out/diagnose/diagnose.csv', help='CSV to write')
    p.add_argument('--res', type=int, default=64, help='image width and height')
    p.add_argument('--spp', type=int, default=64, help="pcb's samples per pixel")
    p.add_argument('--max-depth', type=int, default=-1)
    p.add_argument('--reference', help='reference EXR (default: the stored one at this res '
                   'and max_depth, else a path render at --ref-spp); one scene only')
    p.add_argument('--ref-spp', type=int, default=16384)
    p.add_argument('--direct-spp', type=int, default=16384,
                   help="spp of the converged camera pass (the 'direct' row)")
    p.add_argument('--sources', default=','.join(SOURCES),
                   help=f"comma-separated rows (default: {','.join(SOURCES)})")
    return p


def command(args):
    """Runs ``mi-pcb diagnose``; returns the exit status."""
    from .cli import UsageError, _defines, check_outputs, check_scene_files, select_variant
    from .scene_files import scene_inputs
    sources = [s.strip() for s in args.sources.split(',') if s.strip()]
    unknown = sorted(set(sources) - set(SOURCES))
    if unknown:
        raise UsageError(f"unknown --sources {unknown}; choose from {', '.join(SOURCES)}")
    if args.reference and len(args.scenes) > 1:
        raise UsageError('--reference takes one scene')
    check_scene_files(args.scenes)
    check_outputs([('-o', args.output, '.csv')],
                  set().union(*(scene_inputs(s) for s in args.scenes)))
    select_variant(args.variant)
    out_dir = os.path.dirname(os.path.abspath(args.output))
    rows, start = [], time.perf_counter()
    for k, scene_file in enumerate(args.scenes):
        print(f'[{k + 1}/{len(args.scenes)}] {scene_file} ({mi.variant()}, {args.res}x'
              f'{args.res}, {args.spp} spp, max_depth {args.max_depth}, '
              f'{time.perf_counter() - start:.0f} s so far)', flush=True)
        scene_rows, _ = diagnose_scene(
            scene_file, args.res, args.spp, args.max_depth, _defines(args.define),
            args.reference, args.ref_spp, args.direct_spp, sources, out_dir,
            log=lambda line: print(line, flush=True))
        rows += scene_rows
        write_csv(args.output, rows)
        dr.flush_malloc_cache()
    print(table(rows))
    print(f'mi-pcb diagnose: wrote {args.output}')
    return 0
