"""``mi-pcb``: the command line, shaped like Mitsuba's own.

    mi-pcb render SCENE.xml [-o OUT.exr] [-m VARIANT] [-D key=value]... [--ply CLOUD.ply]

Writes an EXR (float32 RGB) and a PNG preview beside it, and prints stage timings.
"""

import argparse
import os
import sys
import time

import mi_pcb  # noqa: F401  (picks libLLVM before drjit loads it)
import drjit as dr
import mitsuba as mi

from .timing import Stopwatch


def default_variant():
    """``cuda_ad_rgb`` when a CUDA device is usable, else ``llvm_ad_rgb``."""
    if 'cuda_ad_rgb' in mi.variants() and dr.has_backend(dr.JitBackend.CUDA):
        return 'cuda_ad_rgb'
    return 'llvm_ad_rgb'


def _defines(pairs):
    out = {}
    for pair in pairs:
        key, sep, value = pair.partition('=')
        if not sep or not key:
            raise SystemExit(f"mi-pcb: -D expects key=value (got '{pair}')")
        out[key] = value
    return out


def render_command(args):
    variant = args.variant or default_variant()
    mi.set_variant(variant)
    mi_pcb.check_variant()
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
    print(f'mi-pcb: {args.scene} -> {out} (+ {preview}), variant {variant}, '
          f'{image.shape[1]}x{image.shape[0]}')
    if cloud is not None:
        print(f'  point cloud: {len(cloud)} surfels, {cloud.octree.node_count} octree nodes')
    print(watch.report())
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
    args = parser.parse_args(argv)
    if args.command == 'render':
        return render_command(args)
    return 1


if __name__ == '__main__':
    sys.exit(main())
