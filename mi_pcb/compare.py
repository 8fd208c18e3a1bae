"""``mi-pcb compare``: error against run time, pcb against path, per scene.

For each scene, on one variant and device, warm and synchronised:

* ``pcb`` over a ladder of quality settings (surfel count, ``max_solid_angle``,
  ``raster_res``, ...): each run uses a fresh integrator, so its time holds the bake
  and the bounces as well as the render (both also reported apart);
* ``path`` over an spp ladder;
* every image is saved, and its errors against the scene's reference (relMSE, MAE,
  SMAPE, PSNR, FLIP where the ``flip_evaluator`` package exists) go to a CSV;
* a Markdown summary says per scene whether pcb's curve lies below path's up to 100 ms,
  and if not by how much and why (:mod:`mi_pcb.verdict`), when each method reaches
  given error levels and which is ahead at given time budgets; a log-log plot of relMSE against time per
  scene is drawn when matplotlib is installed (``mi-pcb plot`` draws it later).
"""

import csv
import os
import shutil
import tempfile
import time

import drjit as dr
import mitsuba as mi
import numpy as np

from . import denoise
from .device_info import device_label
from .atomic_write import atomic_path, write_text
from .atomic_write import write_csv as write_columns
from .images import read_exr, write_exr
from .metrics import METRICS, all_metrics, reference_noise
from .timing import timed
from .verdict import verdict

CSV_COLUMNS = ('scene', 'method', 'run', 'setting', 'spp', 'seconds', 'bake_seconds',
               'render_seconds', 'denoise_seconds', 'first_seconds') + METRICS + (
                   'image', 'filter', 'variant', 'device', 'reference_noise')
#: Columns a CSV of an older mi_pcb lacks (read as empty).
OPTIONAL_COLUMNS = ('reference_noise',)
TIME_COLUMNS = ('seconds', 'bake_seconds', 'render_seconds', 'denoise_seconds',
                'first_seconds')

#: The methods compared, in the order of tables and plots, with their plot styles.
METHODS = {'pcb': 'o-', 'path': 's--', 'pcb+oidn': 'D-', 'path+oidn': '^--'}

#: Default pcb ladder: one setting a rung, as 'key=value,key=value'.
PCB_LADDER = ('surfels=20000,max_solid_angle=0.1', 'surfels=50000',
              'surfels=200000,gather_samples=4',
              'surfels=200000,raster_res=12,max_solid_angle=0.01,gather_samples=4')
PATH_SPP = (1, 2, 4, 8, 16, 32, 64, 128, 256, 512, 1024)
ERROR_LEVELS = (1e-2, 3e-3, 1e-3, 3e-4)
TIME_BUDGETS = (0.01, 0.03, 0.1, 0.3, 1.0, 3.0)


def parse_setting(text):
    """'surfels=20000,max_solid_angle=0.1' -> {'surfels': 20000, 'max_solid_angle': 0.1}."""
    out = {}
    for item in filter(None, (t.strip() for t in text.split(','))):
        key, sep, value = item.partition('=')
        if not sep:
            raise ValueError(f"mi_pcb: pcb ladder entry '{item}' is not key=value")
        for kind in (int, float):
            try:
                out[key] = kind(value)
                break
            except ValueError:
                continue
        else:
            out[key] = value
    return out


def parse_ladder(text):
    """'a=1,b=2;c=3' -> ['a=1,b=2', 'c=3'], every rung checked to be key=value pairs."""
    rungs = [rung.strip() for rung in text.split(';')]
    for k, rung in enumerate(rungs):
        try:
            parse_setting(rung)
        except ValueError as error:
            raise ValueError(f"--pcb-ladder rung {k + 1} '{rung}': "
                             f"{str(error).replace('mi_pcb: ', '')}") from None
    return rungs


def rung_settings(rung, pcb_spp):
    """A rung's (integrator properties, spp): the key ``spp`` sets the rung's samples per
    pixel (else `pcb_spp`); every other key is a pcb parameter."""
    props = parse_setting(rung)
    spp = props.pop('spp', pcb_spp)
    if not isinstance(spp, int) or spp < 1:
        raise ValueError(f"mi_pcb: spp={spp} must be an integer of at least 1")
    return props, spp


def check_ladder(ladder, max_depth):
    """Loads a pcb integrator for every rung (no bake: that waits for a render), so a bad
    parameter fails before any rendering, naming its rung."""
    for k, rung in enumerate(ladder):
        try:
            props, _ = rung_settings(rung, 1)
            mi.load_dict(dict({'type': 'pcb', 'max_depth': max_depth}, **props))
        except Exception as error:
            message = ' '.join(str(error).split()).replace('mi_pcb: ', '')
            raise ValueError(f"pcb ladder rung {k + 1} '{rung}': {message}") from None


def parse_spp_list(text):
    """'1,4,16' -> [1, 4, 16]; each at least 1."""
    values = []
    for item in text.split(','):
        try:
            value = int(item)
        except ValueError:
            raise ValueError(f"--path-spp entry '{item}' is not an integer") from None
        if value < 1:
            raise ValueError(f'--path-spp entry {value} must be at least 1')
        values.append(value)
    return values


def reference_path(references, scene_name, max_depth, res, pixel_filter='scene'):
    """The stored reference of a scene: NAME_{depth3,full}_RES.exr under the scene's own
    pixel filter, NAME_..._RES_box.exr under a box filter."""
    tag = 'full' if max_depth == -1 else f'depth{max_depth}'
    suffix = '' if pixel_filter == 'scene' else f'_{pixel_filter}'
    return os.path.join(references, f'{scene_name}_{tag}_{res}{suffix}.exr')


def load_scene(scene_file, res, pixel_filter):
    """The scene at `res`; under a box pixel filter when `pixel_filter` is 'box' and the
    scene takes ``$rfilter`` (every suite scene does). Returns (scene, filter used)."""
    if pixel_filter == 'box':
        try:
            return mi.load_file(scene_file, res=res, rfilter='box'), 'box'
        except RuntimeError as error:
            if '$rfilter' not in str(error):
                raise
    return mi.load_file(scene_file, res=res), 'scene'


def path_reference(scene, max_depth, spp, seed=1000, per_pass=1024):
    """A path-traced reference on this device and its own noise: (image as a float32
    (H, W, 3) array, relMSE that the image's noise adds to errors against it,
    :func:`~mi_pcb.metrics.reference_noise`).

    Rendered in an even number of passes (at least two) of at most `per_pass` spp each
    (a single render of more than 1024 would overflow the wavefront's 2^32 samples at
    2000x2000), each of `spp` over the passes rounded up (never fewer samples than
    asked); the noise comes from the mean of the even passes against that of the odd
    ones."""
    passes = max(2, -(-spp // per_pass))
    passes += passes % 2
    integrator = mi.load_dict({'type': 'path', 'max_depth': max_depth})
    halves = [None, None]
    for k in range(passes):
        img = mi.render(scene, integrator=integrator, spp=max(1, -(-spp // passes)),
                        seed=seed + k)
        halves[k % 2] = img if halves[k % 2] is None else halves[k % 2] + img
        dr.eval(halves[k % 2])
    a, b = (np.array(h, np.float64) / (passes // 2) for h in halves)
    return ((a + b) / 2).astype(np.float32), reference_noise(a, b)


def evaluate(path, image, ref):
    """Writes `image` to `path` as a half-float EXR to view (clipped to the largest half)
    and returns its errors against `ref`, measured on the float32 image as rendered: the
    half copy would turn fireflies above 65504 into inf."""
    image = np.asarray(image, np.float32)
    write_exr(path, image, half=True)
    return all_metrics(image, ref)


def _timed(render):
    """Runs render() once cold and once warm: (first seconds, warm seconds, image)."""
    first, _ = timed(render)
    warm, image = timed(render)
    return first, warm, image


def compare_scene(scene_file, out, references, res, max_depth, pcb_spp, pcb_ladder,
                  path_spp, ref_spp, denoiser=None, pixel_filter='box', log=print):
    """Runs both ladders on one scene, each image also denoised when `denoiser` (a
    :class:`~mi_pcb.denoise.Denoiser`) is given; returns the CSV rows."""
    name = os.path.splitext(os.path.basename(scene_file))[0]
    scene, used_filter = load_scene(scene_file, res, pixel_filter)
    own_box = scene.sensors()[0].film().rfilter().class_name() == 'BoxFilter'
    if used_filter != pixel_filter and not own_box:
        log(f'  {name}: the scene takes no $rfilter; every method keeps its own pixel '
            'filter' + (' (OIDN needs a box filter)' if denoiser else ''))
    ref_file = reference_path(references, name, max_depth, res, used_filter)
    noise = None      # a stored reference's own noise is not known here
    if os.path.exists(ref_file):
        ref = read_exr(ref_file)
    else:
        log(f'  {name}: no {ref_file}; rendering a path reference at {ref_spp} spp')
        ref, noise = path_reference(scene, max_depth, ref_spp, seed=12345)
        log(f'  {name}: the reference\'s own noise adds relMSE {noise:.2e} to every error')
        os.makedirs(os.path.join(out, 'images'), exist_ok=True)
        ref_file = os.path.join(out, 'images', f'{name}_reference.exr')
        write_exr(ref_file, ref)
        ref = read_exr(ref_file)
    variant, device = mi.variant(), device_label()
    rows = []

    def record(method, run, setting, spp, seconds, bake, first, image, denoise=0.0):
        path = os.path.join(out, 'images', f'{name}_{method}_{run:02d}.exr')
        errors = evaluate(path, image, ref)
        rows.append(dict(scene=name, method=method, run=run, setting=setting, spp=spp,
                         seconds=seconds, bake_seconds=bake,
                         render_seconds=seconds - bake - denoise, denoise_seconds=denoise,
                         first_seconds=first, image=os.path.relpath(path, out),
                         filter=used_filter, variant=variant, device=device,
                         reference_noise=noise, **errors))
        log(f'  {name:>14} {method:>9} {setting:<50} {seconds * 1e3:9.1f} ms  '
            f'relMSE {errors["relmse"]:.3e}')

    def record_denoised(method, run, setting, spp, seconds, bake, image):
        # Guides and denoising, cold then warm; their time adds to the render's.
        first, warm, clean = _timed(lambda: denoiser(scene, image, spp, seed=run))
        record(method + '+oidn', run, setting, spp, seconds + warm, bake, first, clean,
               denoise=warm)

    os.makedirs(os.path.join(out, 'images'), exist_ok=True)
    # The ladder varies the scene's own pcb settings (surfel_mode, say, for instances).
    # No cloud cache: every timed run bakes, so pcb's time holds its bake.
    base = {'type': 'pcb', 'max_depth': max_depth, 'cache': ''}
    own = getattr(scene.integrator(), 'parameters', None)
    if own is not None:
        base.update(surfel_mode=own['surfel_mode'], frustum_scale=own['frustum_scale'])
    for run, setting in enumerate(pcb_ladder):
        own_props, spp = rung_settings(setting, pcb_spp)
        props = dict(base, **own_props)
        holder = {}

        def render_pcb():
            holder['integrator'] = mi.load_dict(props)
            return mi.render(scene, integrator=holder['integrator'], spp=spp, seed=run)
        first, warm, image = _timed(render_pcb)
        bake = sum(holder['integrator'].timings.values())
        record('pcb', run, setting, spp, warm, bake, first, image)
        if denoiser is not None:
            record_denoised('pcb', run, setting, spp, warm, bake, image)
    path = mi.load_dict({'type': 'path', 'max_depth': max_depth})
    for run, spp in enumerate(path_spp):
        first, warm, image = _timed(lambda: mi.render(scene, integrator=path, spp=spp,
                                                      seed=100 + run))
        record('path', run, f'spp={spp}', spp, warm, 0.0, first, image)
        if denoiser is not None:
            record_denoised('path', run, f'spp={spp}', spp, warm, 0.0, image)
    return rows


def write_csv(path, rows):
    write_columns(path, CSV_COLUMNS, rows)


def read_rows(path, columns, optional, kind, numbers=(), maybe_numbers=()):
    """The rows of a CSV of `columns` (those in `optional` may be missing: read as empty),
    `numbers` as floats and `maybe_numbers` as floats or None where empty; ValueError
    naming the file where it is not a `kind` CSV. compare's and diagnose's readers."""
    with open(path, newline='') as f:
        reader = csv.DictReader(f)
        missing = [c for c in columns
                   if c not in (reader.fieldnames or ()) and c not in optional]
        if missing:
            raise ValueError(f"'{path}' is not a {kind} CSV (no column "
                             f"{', '.join(missing[:3])})")
        rows = list(reader)
    for row in rows:
        for key in numbers:
            row[key] = float(row[key])
        for key in maybe_numbers:
            value = row.get(key)
            row[key] = float(value) if value not in (None, '', 'None') else None
    return rows


def read_csv(path):
    return read_rows(path, CSV_COLUMNS, OPTIONAL_COLUMNS, 'compare',
                     maybe_numbers=TIME_COLUMNS + METRICS + OPTIONAL_COLUMNS)


def _fmt_time(seconds):
    return '-' if seconds is None else (f'{seconds * 1e3:.0f} ms' if seconds < 1
                                        else f'{seconds:.2f} s')


def _fmt_error(error):
    return '-' if error is None else f'{error:.2e}'


def _ahead(values, unit):
    """The best of {method: smaller-is-better value or None (not reached)}, and how it
    stands against the best of the other family (pcb methods against path methods)."""
    reached = {m: v for m, v in values.items() if v is not None}
    if not reached:
        return '-'
    winner = min(reached, key=reached.get)
    family = winner.split('+')[0]
    others = [v for m, v in reached.items() if m.split('+')[0] != family]
    if not others or reached[winner] <= 0:
        return winner
    return f'{winner} ({min(others) / reached[winner]:.1f}x{unit} than {"path" if family == "pcb" else "pcb"})'


def _best(rows, method, value, within):
    """Smallest `value` of a method's rows that satisfy `within`, or None."""
    values = [r[value] for r in rows if r['method'] == method and within(r)]
    return min(values) if values else None


def summary(rows, error_levels=ERROR_LEVELS, budgets=TIME_BUDGETS, budget_rows=()):
    """Markdown: per scene, the verdict of :func:`mi_pcb.verdict.verdict` (with the
    scene's error budget where `budget_rows`, diagnose CSV rows, hold one), each method's
    time to reach each error level, and its best error within each time budget."""
    lines = ['# pcb against path (and both denoised): relMSE against warm run time', '']
    if rows:
        lines += [f"Variant {rows[0]['variant']} on {rows[0]['device']}, pixel filter "
                  f"{rows[0].get('filter') or 'of the scene'}; OIDN time (guides and "
                  "denoising) is included in its method's time.", '']
    for scene in dict.fromkeys(r['scene'] for r in rows):
        mine = [r for r in rows if r['scene'] == scene]
        methods = [m for m in METHODS if any(r['method'] == m for r in mine)]
        head = ' | '.join(methods)
        rule = ' | '.join('---' for _ in methods)
        lines += [f'## {scene}', '']
        noise = mine[0].get('reference_noise')
        if noise is not None:
            lines += [f"The reference's own noise adds relMSE {noise:.2e} to every error "
                      'below: differences smaller than that are not resolved.', '']
        lines += verdict(mine, budget_rows) + ['']
        lines += [f'| relMSE at most | {head} | fastest |',
                  f'| --- | {rule} | --- |']
        for level in error_levels:
            times = {m: _best(mine, m, 'seconds', lambda r: r['relmse'] <= level)
                     for m in methods}
            cells = ' | '.join(_fmt_time(times[m]) for m in methods)
            lines.append(f'| {level:g} | {cells} | {_ahead(times, " faster")} |')
        lines += ['', f'| time budget | {head} | lowest error |', f'| --- | {rule} | --- |']
        for budget in budgets:
            errors = {m: _best(mine, m, 'relmse', lambda r: r['seconds'] <= budget)
                      for m in methods}
            cells = ' | '.join(_fmt_error(errors[m]) for m in methods)
            lines.append(f'| {_fmt_time(budget)} | {cells} | {_ahead(errors, " lower")} |')
        lines.append('')
    return '\n'.join(lines)


def matplotlib_available():
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return False
    return True


def plot(rows, out):
    """One log-log PNG per scene (relMSE against seconds); needs matplotlib."""
    if not matplotlib_available():
        return []
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    written = []
    for scene in dict.fromkeys(r['scene'] for r in rows):
        fig, ax = plt.subplots(figsize=(5, 3.6), dpi=110)
        for method, style in METHODS.items():
            pts = sorted((r['seconds'], r['relmse']) for r in rows
                         if r['scene'] == scene and r['method'] == method)
            if pts:
                ax.plot(*zip(*pts), style, label=method)
        ax.set_xscale('log')
        ax.set_yscale('log')
        ax.set_xlabel('warm run time (s): bake included for pcb, OIDN for +oidn')
        ax.set_ylabel('relMSE')
        ax.set_title(scene)
        ax.grid(True, which='both', alpha=0.3)
        ax.legend()
        fig.tight_layout()
        path = os.path.join(out, f'{scene}.png')
        with atomic_path(path) as tmp:
            fig.savefig(tmp)
        plt.close(fig)
        written.append(path)
    return written


def write_report(rows, out, budget_rows=()):
    """summary.md (with the verdicts' error budgets from `budget_rows`) and the plots
    under `out`; returns the plot files written."""
    write_text(os.path.join(out, 'summary.md'), summary(rows, budget_rows=budget_rows))
    return plot(rows, out)


def _publish(staging, out):
    """Moves every file of a finished run from `staging` into `out` (same file system:
    each move is a rename), the CSV last, then removes `staging`."""
    files = [os.path.relpath(os.path.join(d, f), staging)
             for d, _, names in os.walk(staging) for f in names]
    for name in sorted(files, key=lambda f: f == 'compare.csv'):
        target = os.path.join(out, name)
        os.makedirs(os.path.dirname(target), exist_ok=True)
        os.replace(os.path.join(staging, name), target)
    shutil.rmtree(staging)


def run_compare(scene_files, out, references, res=256, max_depth=-1, pcb_spp=64,
                pcb_ladder=PCB_LADDER, path_spp=PATH_SPP, ref_spp=4096, oidn=True,
                pixel_filter='box', budget_rows=(), log=print):
    """The whole comparison; writes compare.csv, summary.md and plots under `out`
    (`budget_rows`: diagnose CSV rows whose lead sources the verdicts name). With
    `oidn` (and pyoidn installed) every image is also denoised: the pcb+oidn and
    path+oidn methods. Every method and the reference use one pixel filter: a box
    (OIDN needs it) unless `pixel_filter` is 'scene'.

    The run is written into a staging folder inside `out` and its files replace the
    earlier run's only once it is complete: a failed run leaves the old one intact."""
    os.makedirs(out, exist_ok=True)
    staging = tempfile.mkdtemp(prefix='.compare-partial-', dir=out)
    denoiser = None
    if oidn and denoise.available():
        denoiser = denoise.Denoiser()
        log(f'OIDN on the {denoiser.device.upper()}: pcb+oidn and path+oidn as well')
    elif oidn:
        log(f'{denoise.INSTALL_HINT}: no pcb+oidn and path+oidn; going on without them')
    rows = []
    start = time.perf_counter()
    try:
        for k, scene_file in enumerate(scene_files):
            log(f'[{k + 1}/{len(scene_files)}] {scene_file} ({mi.variant()}, '
                f'{time.perf_counter() - start:.0f} s so far)')
            rows += compare_scene(scene_file, staging, references, res, max_depth, pcb_spp,
                                  pcb_ladder, path_spp, ref_spp, denoiser, pixel_filter,
                                  log)
            write_csv(os.path.join(staging, 'compare.csv'), rows)
        plots = write_report(rows, staging, budget_rows)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    _publish(staging, out)
    log(f'wrote {out}/compare.csv, summary.md' + (f' and {len(plots)} plots' if plots else
                                                   ' (no matplotlib: no plots)'))
    return rows
