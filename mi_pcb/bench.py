"""Benchmarks that print figures (never asserted in tests).

    python -m mi_pcb.bench bake    [-m VARIANT] [--sizes 10000,100000,1000000]
    python -m mi_pcb.bench surfels [-m VARIANT] [--res 2000] [--surfels 1000000] [--spp 1]
    python -m mi_pcb.bench pcb     [-m VARIANT] [--res 512] [--surfels 200000] [--spp 16]
                                   [--max-depth 3] [--ref-spp 8192] [--gather-spacing 4,8]
                                   [--emitter-samples 1,4]
    python -m mi_pcb.bench accuracy [-m VARIANT] [--res 256] [--spp 64] [SCENE.xml ...]
    python -m mi_pcb.bench flicker [-m VARIANT] [--scene scenes/bleeding_room.xml] [--res 128]
                                   [--frames 8] [--spp 16] [--max-depth -1]

``bake``: stage timings of ``mi_pcb.bake`` on the Cornell box per surfel count: the
best of ``--repeats`` warm runs (kernels compiled), the first run's total beside it.
``surfels``: warm ``pcb_surfels`` render time of the Cornell box,
with Mitsuba's ``path`` at ``max_depth=2`` timed in the same process on the same device.
``pcb``: the pcb integrator on the Cornell box: first (cold) render, warm full render
(bake + bounces + gather, a fresh integrator), warm render with the cloud reused, relMSE
against a path reference made on the same device (per ``--gather-spacing``,
``--emitter-samples`` and ``--spp`` value), and path's spp ladder (time, relMSE) up to
the point where it reaches pcb's lowest error; the kernels a warm render launches with
its cloud in hand (``dr.kernel_history``), and the gather's throughput in raster samples
per second (2^20 warm gathers at the cloud's surfels, 2^14 on the CPU, times the
raster's pixels); with ``pyoidn``, pcb + OIDN and path + OIDN beside them (denoise and
guide time included; the ladder goes on until path + OIDN takes longer than every pcb +
OIDN run with its bake), and each pcb + OIDN run with its bake against the error path +
OIDN reaches in that time (:func:`at_time`). Every render and the reference use a box
pixel filter (OIDN needs one).
``accuracy``: every suite scene (or the scenes given) at default settings against its
stored reference (``reference_renders/NAME_{depth3,full}_RES.exr``), at max_depth 3 and
-1: relMSE, the worst channel mean's deviation, and the render time (bake included).
``flicker``: temporal stability of a static view rendered as a sequence of frames (a new
seed each): pcb with one bake for all frames, path at about pcb's time per frame, and
path + OIDN at about that time; per method the time per frame, the mean relMSE of a
frame against the reference, and the flicker: the temporal variance of each pixel over
the frames relative to the reference, var_k(x_k) / (ref^2 + 0.01), averaged over pixels.
"""

import argparse
import glob
import os

import mi_pcb
import drjit as dr
import mitsuba as mi
import numpy as np

from .cli import REFERENCE_DIR, SCENE_DIR, select_variant
from .compare import load_scene, path_reference
from .gather import device_raster
from .device_info import device_label
from .metrics import relmse
from .scenes import cornell_box
from .timing import timed

BAKE_STAGES = ('sampling', 'direct light', 'octree', 'SH', 'upload')


def bench_bake(sizes, repeats):
    scene = cornell_box(64)
    print(f'bake of the Cornell box, {mi.variant()} on {device_label()} '
          f'(ms; best of {repeats} warm runs, first run apart)')
    print(f"{'surfels':>9} " + ' '.join(f'{s:>12}' for s in BAKE_STAGES)
          + f" {'octree+SH':>10} {'total':>9} {'cold total':>11}")
    for n in sizes:
        cold = mi_pcb.bake(scene, surfels=n)
        warm = min((mi_pcb.bake(scene, surfels=n) for _ in range(repeats)),
                   key=lambda cloud: sum(cloud.timings.values()))
        t = warm.timings
        print(f'{len(warm):>9} ' + ' '.join(f'{t[s] * 1e3:>12.1f}' for s in BAKE_STAGES)
              + f" {(t['octree'] + t['SH']) * 1e3:>10.1f} {sum(t.values()) * 1e3:>9.1f}"
              f" {sum(cold.timings.values()) * 1e3:>11.1f}")


def _timed_render(scene, integrator, spp, repeats):
    """(first render seconds, best warm render seconds)."""
    first, _ = timed(lambda: mi.render(scene, integrator=integrator, spp=spp))
    best = min(timed(lambda: mi.render(scene, integrator=integrator, spp=spp, seed=k + 1))[0]
               for k in range(repeats))
    return first, best


def bench_surfels(resolution, surfels, spp, repeats):
    scene = cornell_box(resolution)
    integrator = mi.load_dict({'type': 'pcb_surfels', 'surfels': surfels})
    first, warm = _timed_render(scene, integrator, spp, repeats)
    cloud = integrator.cloud()
    bake = sum(cloud.timings.values())
    path = mi.load_dict({'type': 'path', 'max_depth': 2})
    path_first, path_warm = _timed_render(scene, path, spp, repeats)
    print(f'pcb_surfels, Cornell box {resolution}x{resolution}, {spp} spp, {len(cloud)} surfels, '
          f'{cloud.octree.node_count} nodes; {mi.variant()} on {device_label()}')
    print(f'  bake (first render)          {bake * 1e3:9.1f} ms  '
          + ', '.join(f'{k} {v * 1e3:.1f}' for k, v in cloud.timings.items()))
    print(f'  first render incl. bake+JIT  {first * 1e3:9.1f} ms')
    print(f'  warm render (cloud reused)   {warm * 1e3:9.1f} ms  (best of {repeats})')
    print(f'  path max_depth=2, same spp   {path_warm * 1e3:9.1f} ms warm, '
          f'{path_first * 1e3:.1f} ms first')


def _bench_pcb_run(scene, ref, props, spp, repeats, denoiser):
    """One pcb configuration of :func:`bench_pcb`, printed: a dict of its warm full
    seconds and relMSE, and with `denoiser` pcb + OIDN's seconds (bake included) and
    relMSE."""
    # First render: JIT compile + bake + bounces + gather.
    integrator = mi.load_dict(props)
    first, _ = timed(lambda: mi.render(scene, integrator=integrator, spp=spp))
    # Warm, all of it (a fresh integrator bakes again), and warm render alone.
    full, full_timings = float('inf'), {}
    for k in range(repeats):
        integrator = mi.load_dict(props)
        seconds, image = timed(lambda: mi.render(scene, integrator=integrator, spp=spp,
                                                 seed=k + 1))
        if seconds < full:
            full, full_timings = seconds, dict(integrator.timings)
    _, render_only = _timed_render(scene, integrator, spp, repeats)
    error = relmse(image, ref)
    spread = props.get('max_spread_solid_angle')
    name = (f'gather_spacing {integrator.gather_spacing}, emitter_samples '
            f'{integrator.emitter_samples}'
            + ('' if spread is None else f', max_spread_solid_angle {spread:g}')
            + (', gather_lattice' if integrator.gather_lattice else '')
            + f', {spp} spp')
    print(f'  {name}:')
    print(f'  first render (JIT + all)        {first * 1e3:9.1f} ms')
    print(f'  warm full (bake+bounces+render) {full * 1e3:9.1f} ms  (best of {repeats})')
    print('    ' + ', '.join(f'{k} {v * 1e3:.1f}' for k, v in full_timings.items()))
    print(f'  warm render, cloud reused       {render_only * 1e3:9.1f} ms')
    launches, kernels = _launches(scene, integrator, spp)
    print(f'  kernel launches, cloud reused   {launches:9d}  ({kernels} compiled kernels)')
    points, seconds = _gather_throughput(integrator, repeats)
    raster = device_raster(integrator.gather_settings.raster_res).count
    print(f'  gather throughput               {points * raster / seconds / 1e9:9.2f} G raster '
          f'samples/s ({points / seconds / 1e6:.1f} M gathers/s, {points} gathers at the '
          'surfels)')
    print(f'  pcb relMSE                      {error:.3e}')
    run = dict(name=name, full=full, error=error)
    if denoiser is not None:
        seconds = min(timed(lambda: denoiser(
            scene, mi.render(scene, integrator=integrator, spp=spp, seed=5 + k), spp))[0]
            for k in range(repeats))
        denoised = denoiser(scene, mi.render(scene, integrator=integrator, spp=spp, seed=7),
                            spp)
        # Bake included: the warm full render plus what denoising adds to a render.
        run.update(oidn_full=full + seconds - render_only, oidn_error=relmse(denoised, ref))
        print(f'  pcb + OIDN ({denoiser.device}), cloud reused  {seconds * 1e3:9.1f} ms; '
              f'bake included {run["oidn_full"] * 1e3:.1f} ms, relMSE {run["oidn_error"]:.3e}')
    return run


def at_time(curve, seconds):
    """The error a method of (seconds, error) runs `curve` reaches in `seconds`: the lower
    envelope of its runs (each run's error, or a faster run's lower one), interpolated
    log-log between the runs on it; None before its fastest run or past its slowest."""
    envelope = []
    for t, e in sorted(curve):
        if not envelope or e < envelope[-1][1]:
            envelope.append((t, e))
    if not curve or not envelope[0][0] <= seconds <= max(t for t, _ in curve):
        return None
    for (t0, e0), (t1, e1) in zip(envelope, envelope[1:]):
        if t0 <= seconds <= t1:
            w = 0.0 if t1 == t0 else np.log(seconds / t0) / np.log(t1 / t0)
            return float(np.exp((1 - w) * np.log(e0) + w * np.log(e1)))
    return envelope[-1][1]


def bench_pcb(resolution, surfels, spps, max_depth, ref_spp, repeats, gather_spacings=(None,),
              emitter_samples=(None,), spread_solid_angles=(None,), lattices=(None,)):
    from .denoise import INSTALL_HINT, Denoiser, available
    # Box filter: every method and the reference under the one filter OIDN needs.
    scene = cornell_box(resolution, 'box')
    ref_seconds, (ref, ref_noise) = timed(lambda: path_reference(scene, max_depth, ref_spp))
    denoiser = Denoiser() if available() else None
    print(f'pcb, Cornell box {resolution}x{resolution} (box filter), max_depth {max_depth}, '
          f'{surfels} surfels; {mi.variant()} on {device_label()}')
    print(f'  reference: path {ref_spp} spp, {ref_seconds:.1f} s; its own noise adds relMSE '
          f'{ref_noise:.2e} to every error below')
    if denoiser is None:
        print(f'  path + OIDN, pcb + OIDN: left out, {INSTALL_HINT}')
    # No cloud cache: a fresh integrator bakes, so the warm full render holds the bake.
    props = {'type': 'pcb', 'max_depth': max_depth, 'surfels': surfels, 'cache': ''}
    runs = [_bench_pcb_run(scene, ref, dict(props, **{k: v for k, v in (
                ('gather_spacing', spacing), ('emitter_samples', samples),
                ('max_spread_solid_angle', spread), ('gather_lattice', lattice))
                if v is not None}),
                spp, repeats, denoiser)
            for spacing in gather_spacings for samples in emitter_samples
            for spread in spread_solid_angles for lattice in lattices for spp in spps]
    best = min(runs, key=lambda run: run['error'])
    longest = max(run.get('oidn_full', 0.0) for run in runs)
    # Path at growing spp (and path + OIDN): time and error, until path reaches pcb's
    # lowest error and path + OIDN has run past every pcb + OIDN time.
    path = mi.load_dict({'type': 'path', 'max_depth': max_depth})
    reached, oidn_curve = None, []
    print(f"  {'path spp':>10} {'warm ms':>10} {'relMSE':>10} {'+OIDN ms':>10} {'relMSE':>10}")
    for path_spp in (1, 2, 4, 8, 16, 32, 64, 128, 256, 512, 1024):
        _, seconds = _timed_render(scene, path, path_spp, repeats)
        path_image = mi.render(scene, integrator=path, spp=path_spp, seed=77)
        path_error = relmse(path_image, ref)
        line = f'  {path_spp:>10} {seconds * 1e3:>10.1f} {path_error:>10.3e}'
        oidn_seconds = 0.0
        if denoiser is not None:
            oidn_seconds = min(timed(lambda: denoiser(scene, mi.render(
                scene, integrator=path, spp=path_spp, seed=78 + k), path_spp))[0]
                for k in range(repeats))
            oidn_curve.append((oidn_seconds, relmse(denoiser(scene, path_image, path_spp), ref)))
            line += f' {oidn_seconds * 1e3:>10.1f} {oidn_curve[-1][1]:>10.3e}'
        print(line, flush=True)
        if path_error <= best['error'] and reached is None:
            reached = (path_spp, seconds)
        if reached and oidn_seconds >= longest:
            break
    if reached:
        print(f'  path reaches pcb relMSE at {reached[0]} spp in {reached[1] * 1e3:.1f} ms '
              f'(pcb warm full {best["full"] * 1e3:.1f} ms: ratio path/pcb '
              f'{reached[1] / best["full"]:.2f})')
    else:
        print('  path does not reach pcb relMSE within 1024 spp')
    # pcb + OIDN, bake included, against path + OIDN's curve at the same time.
    for run in runs if denoiser is not None else ():
        peer = at_time(oidn_curve, run['oidn_full'])
        if peer is None:
            t, e = min(oidn_curve) if run['oidn_full'] < min(oidn_curve)[0] else max(oidn_curve)
            side = 'faster than' if run['oidn_full'] < t else 'slower than'
            verdict = f'{side} every path + OIDN run (nearest: {t * 1e3:.1f} ms, {e:.3e})'
        else:
            below = run['oidn_error'] < peer
            ratio = max(peer, run['oidn_error']) / min(peer, run['oidn_error'])
            verdict = f"path + OIDN there {peer:.3e}: {'below' if below else 'above'} by " \
                f'{ratio:.2f}x'
        print(f"  pcb + OIDN, {run['name']}: {run['oidn_full'] * 1e3:.1f} ms bake included, "
              f"{run['oidn_error']:.3e}; {verdict}")


def _gather_throughput(integrator, repeats):
    """(gathers, best seconds) of warm gathers at the cloud's surfels (each surfel's point
    repeated, its raster turned by the point's index): 2^20 on a GPU, 2^14 on the CPU."""
    from .gather import gather, index_rotation
    from .node_harmonics import node_light_spread
    points = 1 << (20 if mi.variant().startswith('cuda') else 14)
    cloud = integrator.cloud().device()
    spread = node_light_spread(cloud.radiance, cloud.radii, cloud.start, cloud.count)
    index = dr.arange(mi.UInt32, points)
    surfel = index % cloud.surfel_count
    p = dr.gather(mi.Point3f, cloud.positions, surfel)
    n = dr.gather(mi.Vector3f, cloud.normals, surfel)
    dr.eval(p, n)
    best = float('inf')
    for _ in range(repeats + 1):       # the first run compiles
        seconds, _ = timed(lambda: gather(cloud, p, n, integrator.gather_settings,
                                          rotation=index_rotation(index),
                                          light_spread=spread).radiance)
        best = min(best, seconds)
    return points, best


def _launches(scene, integrator, spp):
    """(kernel launches of every kind, JIT kernels) of one warm render."""
    dr.sync_thread()
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    dr.kernel_history_clear()
    dr.eval(mi.render(scene, integrator=integrator, spp=spp, seed=99))
    dr.sync_thread()
    history = dr.kernel_history()
    dr.set_flag(dr.JitFlag.KernelHistory, False)
    return len(history), sum(k['type'] == dr.KernelType.JIT for k in history)


def bench_flicker(scene_file, resolution, frames, spp, max_depth, ref_spp):
    from .denoise import Denoiser, available
    scene, _ = load_scene(scene_file, resolution, 'box')
    ref = path_reference(scene, max_depth, ref_spp)[0]
    weight = 1.0 / (ref ** 2 + 0.01)
    pcb = mi.load_dict({'type': 'pcb', 'max_depth': max_depth})
    mi.render(scene, integrator=pcb, spp=spp)   # bake once, compile
    path = mi.load_dict({'type': 'path', 'max_depth': max_depth})
    denoiser = Denoiser() if available() else None

    def sequence(render):
        seconds, images = [], []
        render(0)                               # compile
        for k in range(frames):
            t, image = timed(lambda: render(k + 1))
            seconds.append(t)
            images.append(np.array(image))
        images = np.stack(images)
        return (float(np.median(seconds)), float(np.mean([relmse(x, ref) for x in images])),
                float(np.mean(images.var(axis=0) * weight)))

    rows = [('pcb (one bake)', spp) + sequence(
        lambda k: mi.render(scene, integrator=pcb, spp=spp, seed=k))]
    budget = rows[0][2]
    # path and path + OIDN at about pcb's time per frame: the largest spp within it.
    peers = [('path', lambda n, k: mi.render(scene, integrator=path, spp=n, seed=k))]
    if denoiser is not None:
        peers.append(('path + OIDN', lambda n, k: denoiser(
            scene, mi.render(scene, integrator=path, spp=n, seed=k), n, seed=k)))
    for name, render in peers:
        n = 1
        while timed(lambda: render(2 * n, 0))[0] <= budget and n < 4096:
            n *= 2
        rows.append((name, n) + sequence(lambda k: render(n, k)))
    print(f'flicker of {scene_file} {resolution}x{resolution}, max_depth {max_depth}, '
          f'{frames} frames of a static view; {mi.variant()} on {device_label()}; '
          f'reference path {ref_spp} spp')
    print(f"  {'method':<16} {'spp':>5} {'ms/frame':>9} {'relMSE':>10} {'flicker':>10}")
    for name, n, seconds, error, flicker in rows:
        print(f'  {name:<16} {n:>5} {seconds * 1e3:>9.1f} {error:>10.3e} {flicker:>10.3e}')


def bench_accuracy(scene_files, resolution, spp):
    from .compare import reference_path
    from .images import read_exr
    print(f'pcb at default settings, {resolution}x{resolution}, {spp} spp, against the stored '
          f'path references; {mi.variant()} on {device_label()}')
    print(f"  {'scene':<14} {'max_depth':>9} {'relMSE':>10} {'worst mean':>11} {'seconds':>8}")
    for scene_file in scene_files:
        name = os.path.splitext(os.path.basename(scene_file))[0]
        for max_depth in (3, -1):
            ref_file = reference_path(REFERENCE_DIR, name, max_depth, resolution)
            if not os.path.exists(ref_file):
                print(f'  {name:<14} {max_depth:>9}  (no {os.path.basename(ref_file)})')
                continue
            ref = read_exr(ref_file)
            scene = mi.load_file(scene_file, res=resolution, max_depth=max_depth)
            seconds, image = timed(lambda: mi.render(scene, spp=spp))
            image = np.array(image)
            bias = image.mean(axis=(0, 1)) / ref.mean(axis=(0, 1)) - 1
            worst = bias[np.argmax(np.abs(bias))]
            print(f'  {name:<14} {max_depth:>9} {relmse(image, ref):>10.2e} '
                  f'{100 * worst:>+10.2f}% {seconds:>8.2f}', flush=True)


def _flag(text):
    """0 or 1 as a bool (ValueError otherwise)."""
    if text not in ('0', '1'):
        raise ValueError(text)
    return text == '1'


def _listed(kind, what):
    """An argparse type: a comma-separated list of `kind` values, [None] (the parameter's
    default) where empty; a bad entry is a one-line error naming the argument."""
    def parse(text):
        try:
            values = [kind(v) for v in text.split(',') if v]
        except ValueError:
            raise argparse.ArgumentTypeError(f'{text!r} is not a comma-separated list of '
                                             f'{what}') from None
        return values or [None]
    return parse


def main(argv=None):
    parser = argparse.ArgumentParser(prog='python -m mi_pcb.bench',
                                     description=__doc__.split('\n\n')[0])
    sub = parser.add_subparsers(dest='command', required=True)
    bake = sub.add_parser('bake')
    bake.add_argument('--sizes', default='10000,100000,1000000')
    bake.add_argument('--repeats', type=int, default=3)
    surf = sub.add_parser('surfels')
    surf.add_argument('--res', type=int, default=2000)
    surf.add_argument('--surfels', type=int, default=1_000_000)
    surf.add_argument('--spp', type=int, default=1)
    surf.add_argument('--repeats', type=int, default=3)
    pcb = sub.add_parser('pcb')
    pcb.add_argument('--res', type=int, default=512)
    pcb.add_argument('--surfels', type=int, default=200_000)
    pcb.add_argument('--spp', default='16', type=_listed(int, 'integers'),
                     help='comma-separated spp values, one pcb run each (per gather_spacing '
                          'and emitter_samples)')
    pcb.add_argument('--max-depth', type=int, default=3)
    pcb.add_argument('--ref-spp', type=int, default=8192)
    pcb.add_argument('--repeats', type=int, default=3)
    # One pcb run per value of each list (all combinations); empty: the parameter default.
    for flag, name, kind, what in (('--gather-spacing', 'gather_spacing', int, 'integers'),
                                   ('--emitter-samples', 'emitter_samples', int, 'integers'),
                                   ('--max-spread-solid-angle', 'max_spread_solid_angle',
                                    float, 'numbers'),
                                   ('--gather-lattice', 'gather_lattice', _flag, '0 or 1')):
        pcb.add_argument(flag, default='', type=_listed(kind, what),
                         help=f'comma-separated {name} values ({what}), one pcb run each '
                              '(default: the parameter default)')
    accuracy = sub.add_parser('accuracy')
    accuracy.add_argument('scenes', nargs='*')
    accuracy.add_argument('--res', type=int, default=256)
    accuracy.add_argument('--spp', type=int, default=64)
    flicker = sub.add_parser('flicker')
    flicker.add_argument('--scene', default='scenes/bleeding_room.xml')
    flicker.add_argument('--res', type=int, default=128)
    flicker.add_argument('--frames', type=int, default=8)
    flicker.add_argument('--spp', type=int, default=16)
    flicker.add_argument('--max-depth', type=int, default=-1)
    flicker.add_argument('--ref-spp', type=int, default=8192)
    for p in (bake, surf, pcb, accuracy, flicker):
        p.add_argument('-m', '--variant', choices=mi_pcb.SUPPORTED_VARIANTS)
    args = parser.parse_args(argv)
    select_variant(args.variant)
    if args.command == 'bake':
        bench_bake([int(float(s)) for s in args.sizes.split(',')], args.repeats)
    elif args.command == 'surfels':
        bench_surfels(args.res, args.surfels, args.spp, args.repeats)
    elif args.command == 'accuracy':
        scenes = args.scenes or sorted(glob.glob(os.path.join(SCENE_DIR, '*.xml')))
        bench_accuracy(scenes, args.res, args.spp)
    elif args.command == 'flicker':
        bench_flicker(args.scene, args.res, args.frames, args.spp, args.max_depth, args.ref_spp)
    else:
        bench_pcb(args.res, args.surfels, [spp for spp in args.spp if spp is not None],
                  args.max_depth, args.ref_spp, args.repeats, args.gather_spacing,
                  args.emitter_samples, args.max_spread_solid_angle, args.gather_lattice)


if __name__ == '__main__':
    main()
