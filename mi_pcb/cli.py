"""``mi-pcb``: the command line, shaped like Mitsuba's own.

    mi-pcb render SCENE.xml [-o OUT.exr] [-m VARIANT] [-D key=value]... [--ply CLOUD.ply]
    mi-pcb compare [SCENE.xml ...] [-m VARIANT] [-o DIR] [--res 256] [--max-depth -1]
                   [--budget DIAGNOSE.csv]...
    mi-pcb frames SCENE.xml (--orbit N | --sensors) -o DIR [--workers K] [--address ADDR]
    mi-pcb diagnose SCENE.xml ... [-m VARIANT] [--res 64] [--spp 64] [-o CSV]
    mi-pcb plot DIR/compare.csv [--budget DIAGNOSE.csv]...

``render`` writes an EXR (float32 RGB) and a PNG preview beside it, and prints stage
timings. ``compare`` measures error against run time for pcb and path (see
:mod:`mi_pcb.compare`); ``frames`` bakes once and renders many views (see
:mod:`mi_pcb.frames`); ``diagnose`` splits pcb's error into its sources (see
:mod:`mi_pcb.diagnose`); ``plot`` redraws its plots and summary from its CSV.

Every output is checked before any work (it may not be one of the scene's input files,
and its extension must be the one written) and written atomically, so a failed command
leaves earlier files as they were. A mistake prints one line naming the option or file;
``--debug`` shows the traceback instead.
"""

import argparse
import os
import sys
import time

import mi_pcb  # noqa: F401  (picks libLLVM before drjit loads it)
import drjit as dr
import mitsuba as mi

from . import diagnose
from .atomic_write import atomic_path
from .errors import error_line
from .images import write_preview
from .scene_files import scene_inputs
from .timing import Stopwatch

_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENE_DIR = os.path.join(_ROOT, 'scenes')
REFERENCE_DIR = os.path.join(_ROOT, 'reference_renders')


class UsageError(Exception):
    """A mistake in the command line or its files; printed as one line."""


def default_variant():
    """``cuda_ad_rgb`` when a CUDA device is usable, else ``llvm_ad_rgb``."""
    if 'cuda_ad_rgb' in mi.variants() and dr.has_backend(dr.JitBackend.CUDA):
        return 'cuda_ad_rgb'
    return 'llvm_ad_rgb'


def select_variant(name):
    """Sets `name` (or the default variant) and checks that mi_pcb can run under it."""
    variant = name or default_variant()
    mi.set_variant(variant)
    mi_pcb.check_variant()
    return variant


def _defines(pairs):
    out = {}
    for pair in pairs:
        key, sep, value = pair.partition('=')
        if not sep or not key:
            raise UsageError(f"-D expects key=value (got '{pair}')")
        out[key] = value
    return out


def check_scene_files(paths):
    """Refuses scene files that do not exist, naming the first."""
    for path in paths:
        if not os.path.isfile(path):
            raise UsageError(f"scene file '{path}' does not exist")


def check_outputs(outputs, inputs):
    """Refuses, before any work, outputs that would overwrite an input, share a path, or
    have an extension other than the one written. `outputs`: (option, path, extension)."""
    seen = {}
    for option, path, extension in outputs:
        if os.path.splitext(path)[1].lower() != extension:
            raise UsageError(f"{option} '{path}': the file written is {extension[1:].upper()}; "
                             f"give a name ending in {extension}")
        if os.path.isdir(path):
            raise UsageError(f"{option} '{path}' is a folder; give a file name")
        real = os.path.realpath(path)
        if real in inputs or any(os.path.exists(path) and os.path.samefile(path, i)
                                 for i in inputs):
            raise UsageError(f"{option} '{path}' is an input of the scene; refusing to "
                             "overwrite it")
        if real in seen:
            raise UsageError(f"{option} '{path}' is also the output of {seen[real]}")
        seen[real] = option


def render_command(args):
    defines = _defines(args.define)
    check_scene_files([args.scene])
    out = args.output or os.path.splitext(os.path.basename(args.scene))[0] + '.exr'
    preview = os.path.splitext(out)[0] + '.png'
    outputs = [('-o', out, '.exr'), ('-o (its PNG preview)', preview, '.png')]
    if args.ply:
        outputs.append(('--ply', args.ply, '.ply'))
    check_outputs(outputs, scene_inputs(args.scene, defines))

    variant = select_variant(args.variant)
    watch = Stopwatch()
    with watch.stage('load'):
        scene = mi.load_file(args.scene, **defines)
    integrator = scene.integrator()
    start = time.perf_counter()
    image = mi.render(scene, spp=args.spp or 0)
    dr.sync_thread()
    total = time.perf_counter() - start

    # The integrator bakes its point cloud (and bounces) inside render: report apart.
    prepass = dict(getattr(integrator, 'timings', {}))
    watch.timings.update(prepass)
    watch.timings['render (incl. JIT compile)'] = total - sum(prepass.values())
    cloud = integrator.cloud() if hasattr(integrator, 'cloud') else None

    with watch.stage('write'):
        with atomic_path(out) as tmp:
            mi.Bitmap(image).write(tmp, mi.Bitmap.FileFormat.OpenEXR)
        write_preview(preview, image)
        if args.ply and cloud is not None:
            with atomic_path(args.ply) as tmp:
                cloud.write_ply(tmp)
        elif args.ply:
            print(f'mi-pcb: no point cloud was baked for this render; {args.ply} not written')
    print(f'mi-pcb: {args.scene} -> {out} (+ {preview}), variant {variant}, '
          f'{image.shape[1]}x{image.shape[0]}')
    if cloud is not None:
        source = {'file': 'loaded from its file', 'cache': 'loaded from the cache',
                  'bake': 'baked'}[integrator.cloud_report()['source']]
        print(f'  point cloud: {len(cloud)} surfels, {cloud.octree.node_count} octree nodes, '
              f'{source}')
    print(watch.report())
    return 0


def compare_command(args):
    from .compare import PATH_SPP, PCB_LADDER, check_ladder, parse_ladder, parse_spp_list, \
        run_compare
    scenes = args.scenes or [os.path.join(SCENE_DIR, f) for f in sorted(os.listdir(SCENE_DIR))
                             if f.endswith('.xml')]
    check_scene_files(scenes)
    for option, value in (('--res', args.res), ('--pcb-spp', args.pcb_spp),
                          ('--ref-spp', args.ref_spp)):
        if value < 1:
            raise UsageError(f'{option} must be at least 1 (got {value})')
    if args.max_depth < -1 or args.max_depth == 0:
        raise UsageError(f'--max-depth must be -1 or at least 1 (got {args.max_depth})')
    ladder = parse_ladder(args.pcb_ladder) if args.pcb_ladder else list(PCB_LADDER)
    spp = parse_spp_list(args.path_spp) if args.path_spp else list(PATH_SPP)
    inputs = set().union(*(scene_inputs(s) for s in scenes))
    if os.path.realpath(args.output) in inputs or os.path.isfile(args.output):
        raise UsageError(f"-o '{args.output}' must be a folder, not a file")
    budget_rows = _budget_rows(args.budget)
    select_variant(args.variant)
    check_ladder(ladder, args.max_depth)
    run_compare(scenes, args.output, args.references, res=args.res, max_depth=args.max_depth,
                pcb_spp=args.pcb_spp, pcb_ladder=ladder, path_spp=spp, ref_spp=args.ref_spp,
                oidn=not args.no_oidn, pixel_filter=args.filter, budget_rows=budget_rows)
    return 0


def frames_command(args):
    from .frames import frame_name, run_frames
    defines = _defines(args.define)
    check_scene_files([args.scene])
    if not args.orbit and not args.sensors:
        raise UsageError('give --orbit N or --sensors')
    if args.workers < 0:
        raise UsageError(f'--workers must be at least 0 (got {args.workers})')
    if os.path.isfile(args.output):
        raise UsageError(f"-o '{args.output}' must be a folder, not a file")
    count = args.orbit or 1
    check_outputs([('-o', os.path.join(args.output, frame_name(k)), '.exr')
                   for k in range(count)], scene_inputs(args.scene, defines))
    select_variant(args.variant)
    run_frames(args.scene, defines, args.output, orbit=args.orbit, sensors=args.sensors,
               spp=args.spp or 0, workers=args.workers, address=args.address)
    return 0


#: --budget of compare and plot.
BUDGET_HELP = ("a CSV of `mi-pcb diagnose` (repeatable, one per scene): the summary's "
               "verdicts name the sources that lead each scene's error budget")


def _budget_rows(paths):
    """The rows of every diagnose CSV given by --budget; UsageError naming a bad one, or
    a scene that two of them hold (its leads would mix two budgets); a file given twice
    counts once."""
    rows, source_of = [], {}
    for path in dict.fromkeys(paths):
        if not os.path.isfile(path):
            raise UsageError(f"--budget '{path}' is not a file")
        try:
            mine = diagnose.read_csv(path)
        except (ValueError, KeyError) as error:
            raise UsageError(f"--budget '{path}': {error}") from None
        for scene in {row['scene'] for row in mine}:
            if source_of.setdefault(scene, path) != path:
                raise UsageError(f"--budget: scene '{scene}' is in both '{source_of[scene]}' "
                                 f"and '{path}'; give one budget per scene")
        rows += mine
    return rows


def plot_command(args):
    from .compare import matplotlib_available, read_csv, write_report
    budget_rows = _budget_rows(args.budget)
    rows = read_csv(args.csv)
    if not rows:
        raise UsageError(f"'{args.csv}' holds no result rows; nothing written")
    out = os.path.dirname(os.path.abspath(args.csv))
    written = write_report(rows, out, budget_rows)
    print(f'mi-pcb: wrote {os.path.join(out, "summary.md")} and {len(written)} plots'
          + ('' if matplotlib_available() else ' (matplotlib is not installed)'))
    return 0


def _positive_int(text):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got '{text}'")
    if value < 1:
        raise argparse.ArgumentTypeError(f'must be at least 1 (got {value})')
    return value


def make_parser():
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument('--debug', action='store_true',
                        help='on an error, show the full traceback')
    parser = argparse.ArgumentParser(prog='mi-pcb', description=__doc__.split('\n\n')[0],
                                     parents=[common])
    sub = parser.add_subparsers(dest='command', required=True)
    render = sub.add_parser('render', help='render a Mitsuba scene file to EXR', parents=[common])
    render.add_argument('scene', help='Mitsuba XML scene')
    render.add_argument('-o', '--output', help='output EXR (default: SCENE.exr here); a PNG '
                        'preview is written beside it')
    render.add_argument('-m', '--variant', choices=mi_pcb.SUPPORTED_VARIANTS,
                        help='Mitsuba variant (default: cuda_ad_rgb if usable, else llvm_ad_rgb)')
    render.add_argument('-D', '--define', action='append', default=[], metavar='KEY=VALUE',
                        help='set a scene parameter ($KEY in the XML)')
    render.add_argument('--spp', type=_positive_int,
                        help="samples per pixel (default: the scene's)")
    render.add_argument('--ply', help='also export the point cloud as PLY')
    compare = sub.add_parser('compare', help='error against run time, pcb and path',
                             parents=[common])
    compare.add_argument('scenes', nargs='*', help='scene files (default: all of scenes/)')
    compare.add_argument('-m', '--variant', choices=mi_pcb.SUPPORTED_VARIANTS)
    compare.add_argument('-o', '--output', default='out/compare',
                         help='output folder; a run replaces its files there only once '
                         'it is complete')
    compare.add_argument('--references', default=REFERENCE_DIR,
                         help='folder of references: NAME_{depth3,full}_RES.exr (scene '
                         'filter), NAME_..._RES_box.exr (box filter)')
    compare.add_argument('--res', type=int, default=256)
    compare.add_argument('--max-depth', type=int, default=-1)
    compare.add_argument('--pcb-spp', type=int, default=64)
    compare.add_argument('--pcb-ladder', help="pcb settings, ';'-separated, each "
                         "'key=value,...'; the key spp sets a rung's samples per pixel "
                         "(default: mi_pcb.compare.PCB_LADDER)")
    compare.add_argument('--path-spp', help='comma-separated spp ladder for path')
    compare.add_argument('--ref-spp', type=int, default=4096,
                         help='spp of a reference rendered when none is stored')
    compare.add_argument('--no-oidn', action='store_true',
                         help='leave out pcb+oidn and path+oidn (default: with them when '
                         'pyoidn is installed)')
    compare.add_argument('--filter', choices=('box', 'scene'), default='box',
                         help="pixel filter of every method and the reference: box (OIDN "
                         "needs it; the scene must take $rfilter) or the scene's own")
    compare.add_argument('--budget', action='append', default=[], metavar='CSV',
                         help=BUDGET_HELP)
    frames = sub.add_parser('frames', help='bake once, render a camera orbit or every '
                            'sensor, optionally on Ray workers', parents=[common])
    frames.add_argument('scene', help='Mitsuba XML scene with a pcb or pcb_surfels integrator')
    frames.add_argument('-o', '--output', required=True, help='folder of frame_NNNN.exr')
    views = frames.add_mutually_exclusive_group()
    views.add_argument('--orbit', type=_positive_int, metavar='N',
                       help="N views orbiting the camera's target about its up axis")
    views.add_argument('--sensors', action='store_true', help='one frame per sensor')
    frames.add_argument('--workers', type=int, default=0, metavar='K',
                        help='spread the frames over K Ray workers (0: this process)')
    frames.add_argument('--address', help='an existing Ray cluster (default: start a '
                        'local one)')
    frames.add_argument('-m', '--variant', choices=mi_pcb.SUPPORTED_VARIANTS)
    frames.add_argument('-D', '--define', action='append', default=[], metavar='KEY=VALUE')
    frames.add_argument('--spp', type=_positive_int)
    diagnose.add_parser(sub, parents=[common])
    plot_cmd = sub.add_parser('plot', help='redraw plots and summary from a compare CSV',
                              parents=[common])
    plot_cmd.add_argument('csv')
    plot_cmd.add_argument('--budget', action='append', default=[], metavar='CSV',
                          help=BUDGET_HELP)
    return parser


def main(argv=None):
    args = make_parser().parse_args(argv)
    command = {'render': render_command, 'compare': compare_command,
               'frames': frames_command, 'diagnose': diagnose.command,
               'plot': plot_command}[args.command]
    try:
        return command(args)
    except KeyboardInterrupt:
        print('mi-pcb: interrupted', file=sys.stderr)
        return 130
    except Exception as error:
        if args.debug:
            raise
        print(f'mi-pcb {args.command}: {error_line(error)}', file=sys.stderr)
        return 1


if __name__ == '__main__':
    sys.exit(main())
