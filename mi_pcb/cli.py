"""``mi-pcb``: the command line, shaped like Mitsuba's own.

    mi-pcb render SCENE.xml [-o OUT.exr] [-m VARIANT] [-D key=value]... [--ply CLOUD.ply]
    mi-pcb compare [SCENE.xml ...] [-m VARIANT] [-o DIR] [--res 256] [--max-depth -1]
    mi-pcb plot DIR/compare.csv

``render`` writes an EXR (float32 RGB) and a PNG preview beside it, and prints stage
timings. ``compare`` measures error against run time for pcb and path (see
:mod:`mi_pcb.compare`); ``plot`` redraws its plots and summary from its CSV.
"""

import argparse
import os
import sys
import time

import mi_pcb  # noqa: F401  (picks libLLVM before drjit loads it)
import drjit as dr
import mitsuba as mi

from .timing import Stopwatch

_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENE_DIR = os.path.join(_ROOT, 'scenes')
REFERENCE_DIR = os.path.join(_ROOT, 'reference_renders')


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
            raise SystemExit(f"mi-pcb: -D expects key=value (got '{pair}')")
        out[key] = value
    return out


def render_command(args):
    variant = select_variant(args.variant)
    watch = Stopwatch()
    with watch.stage('load'):
        scene = mi.load_file(args.scene, **_defines(args.define))
    integrator = scene.integrator()
    start = time.perf_counter()
    image = mi.render(scene, spp=args.spp or 0)
    dr.sync_thread()
    total = time.perf_counter() - start

    # The integrator bakes its point cloud (and bounces) inside render: report apart.
    prepass = dict(getattr(integrator, 'timings', {}))
    watch.timings.update(prepass)
    watch.timings['render (incl. JIT compile)'] = total - sum(prepass.values())
    cloud = getattr(integrator, 'clouds', None)
    cloud = cloud.cloud if cloud is not None else None

    out = args.output or os.path.splitext(os.path.basename(args.scene))[0] + '.exr'
    with watch.stage('write'):
        bitmap = mi.Bitmap(image)
        bitmap.write(out)
        preview = os.path.splitext(out)[0] + '.png'
        mi.util.write_bitmap(preview, image)
        if args.ply and cloud is not None:
            cloud.write_ply(args.ply)
        elif args.ply:
            print(f'mi-pcb: no point cloud was baked for this render; {args.ply} not written')
    print(f'mi-pcb: {args.scene} -> {out} (+ {preview}), variant {variant}, '
          f'{image.shape[1]}x{image.shape[0]}')
    if cloud is not None:
        print(f'  point cloud: {len(cloud)} surfels, {cloud.octree.node_count} octree nodes')
    print(watch.report())
    return 0


def compare_command(args):
    from .compare import PCB_LADDER, PATH_SPP, run_compare
    select_variant(args.variant)
    scenes = args.scenes or [os.path.join(SCENE_DIR, f) for f in sorted(os.listdir(SCENE_DIR))
                             if f.endswith('.xml')]
    ladder = args.pcb_ladder.split(';') if args.pcb_ladder else PCB_LADDER
    spp = [int(s) for s in args.path_spp.split(',')] if args.path_spp else PATH_SPP
    run_compare(scenes, args.output, args.references, res=args.res, max_depth=args.max_depth,
                pcb_spp=args.pcb_spp, pcb_ladder=ladder, path_spp=spp, ref_spp=args.ref_spp)
    return 0


def plot_command(args):
    from .compare import read_csv, write_report
    out = os.path.dirname(os.path.abspath(args.csv))
    written = write_report(read_csv(args.csv), out)
    print(f'mi-pcb: wrote {os.path.join(out, "summary.md")} and {len(written)} plots'
          + ('' if written else ' (matplotlib is not installed)'))
    return 0


def main(argv=None):
    parser = argparse.ArgumentParser(prog='mi-pcb', description=__doc__.split('\n\n')[0])
    sub = parser.add_subparsers(dest='command', required=True)
    render = sub.add_parser('render', help='render a Mitsuba scene file to EXR')
    render.add_argument('scene', help='Mitsuba XML scene')
    render.add_argument('-o', '--output', help='output EXR (default: SCENE.exr here)')
    render.add_argument('-m', '--variant', choices=mi_pcb.SUPPORTED_VARIANTS,
                        help='Mitsuba variant (default: cuda_ad_rgb if usable, else llvm_ad_rgb)')
    render.add_argument('-D', '--define', action='append', default=[], metavar='KEY=VALUE',
                        help='set a scene parameter ($KEY in the XML)')
    render.add_argument('--spp', type=int, help="samples per pixel (default: the scene's)")
    render.add_argument('--ply', help='also export the point cloud as PLY')
    compare = sub.add_parser('compare', help='error against run time, pcb and path')
    compare.add_argument('scenes', nargs='*', help='scene files (default: all of scenes/)')
    compare.add_argument('-m', '--variant', choices=mi_pcb.SUPPORTED_VARIANTS)
    compare.add_argument('-o', '--output', default='out/compare', help='output folder')
    compare.add_argument('--references', default=REFERENCE_DIR,
                         help='folder of NAME_{depth3,full}_RES.exr references')
    compare.add_argument('--res', type=int, default=256)
    compare.add_argument('--max-depth', type=int, default=-1)
    compare.add_argument('--pcb-spp', type=int, default=64)
    compare.add_argument('--pcb-ladder', help="pcb settings, ';'-separated, each "
                         "'key=value,...' (default: mi_pcb.compare.PCB_LADDER)")
    compare.add_argument('--path-spp', help='comma-separated spp ladder for path')
    compare.add_argument('--ref-spp', type=int, default=4096,
                         help='spp of a reference rendered when none is stored')
    plot_cmd = sub.add_parser('plot', help='redraw plots and summary from a compare CSV')
    plot_cmd.add_argument('csv')
    args = parser.parse_args(argv)
    return {'render': render_command, 'compare': compare_command,
            'plot': plot_command}[args.command](args)


if __name__ == '__main__':
    sys.exit(main())
