"""Per scene of a compare run: is pcb's error-against-time curve below path's and
path + OIDN's for every time budget up to ``VERDICT_BUDGET``; if not, by how much, and
why.

A family's curve at budget t is its lowest relMSE over every run of its methods (pcb
and pcb+oidn, or path and path+oidn) that finished within t. pcb is below up to the
budget where, at every run's time within it, pcb's lowest error is below path's (a
budget where path has an image and pcb none counts as not below).

Why, from the compare rows alone: pcb's time floor (its fastest run, and what its bake
and bounce solve take of it), and what denoising leaves of pcb's error. With an error
budget of the scene (the CSV of ``mi-pcb diagnose``), the sources that lead it. A run
whose relMSE is not finite counts as no image.
"""

import math

#: The time budget the verdict is taken up to, in seconds (issue 9: 100 ms).
VERDICT_BUDGET = 0.1

#: Error-budget rows that are sums of others (``mi_pcb.diagnose``), left out of the lead
#: (the transport row is measured from the cloud row's render, not from pcb's default).
COMPOSITE_SOURCES = ('cloud', 'indirect', 'transport')


def family(method):
    """'pcb' or 'path' of a compare method name (pcb, pcb+oidn, path, path+oidn)."""
    return method.split('+')[0]


def _ms(seconds):
    return f'{seconds * 1e3:.0f} ms' if seconds < 1 else f'{seconds:.2f} s'


def _percent(budget_row):
    return f"{100 * budget_row['reduction_fraction']:+.0f} %"


def _lowest(rows, name, within):
    """The row of lowest relMSE among `rows` of family `name` within `within` s, or None."""
    mine = [r for r in rows if family(r['method']) == name and r['seconds'] <= within]
    return min(mine, key=lambda r: r['relmse']) if mine else None


def _first_reaching(rows, name, error):
    """The fastest row of family `name` at relMSE <= `error`, or None."""
    mine = [r for r in rows if family(r['method']) == name and r['relmse'] <= error]
    return min(mine, key=lambda r: r['seconds']) if mine else None


def behind(rows, budget=VERDICT_BUDGET):
    """The budgets up to `budget` (every run's time within it) at which pcb's curve is
    not below path's, as (t, pcb's lowest row or None, path's lowest row)."""
    out = []
    for t in sorted({r['seconds'] for r in rows if r['seconds'] <= budget}):
        pcb, path = _lowest(rows, 'pcb', t), _lowest(rows, 'path', t)
        if path is not None and (pcb is None or pcb['relmse'] >= path['relmse']):
            out.append((t, pcb, path))
    return out


def budget_lead(budget_rows, scene, count=3):
    """'source +share %, ...' of the `count` sources that remove most of the scene's
    relMSE in its diagnose rows, then the gathered light's share as a whole, or None."""
    mine = [r for r in budget_rows if r['scene'] == scene]
    parts = sorted((r for r in mine if r['source'] not in COMPOSITE_SOURCES
                    and r['reduction_fraction'] > 0), key=lambda r: -r['reduction_fraction'])
    if not parts:
        return None
    text = ', '.join(f"{r['source']} {_percent(r)}" for r in parts[:count])
    whole = [r for r in mine if r['source'] == 'indirect']
    if whole:
        text += f'; the gathered light as a whole (indirect) {_percent(whole[0])}'
    return f"{text} ({parts[0]['res']}x{parts[0]['res']}, {parts[0]['device']})"


def verdict(rows, budget_rows=(), budget=VERDICT_BUDGET):
    """Markdown lines: the verdict for one scene's compare rows (dicts with method,
    seconds, bake_seconds, relmse) and, where given, its diagnose rows."""
    head = f'**Up to {_ms(budget)}:**'
    rows = [r for r in rows if r['relmse'] is not None and math.isfinite(r['relmse'])]
    denoised = any(r['method'].endswith('+oidn') for r in rows)
    peers = "path's and path + OIDN's" if denoised else "path's"
    if not any(family(r['method']) == 'pcb' for r in rows):
        return [f'{head} no pcb run with a finite error.']
    if not any(r['seconds'] <= budget and family(r['method']) == 'path' for r in rows):
        first = min((r['seconds'] for r in rows if family(r['method']) == 'path'),
                    default=None)
        took = 'no path run with a finite error' if first is None else \
            f'no path run finished within it (the fastest took {_ms(first)})'
        return [f'{head} {took}: nothing to compare.'] + _why(rows, budget_rows, denoised)
    late = behind(rows, budget)
    if not late:
        start = min(r['seconds'] for r in rows if family(r['method']) == 'pcb')
        return [f"{head} pcb's curve is below {peers} at every budget from "
                f'{_ms(start)} on.']
    t, pcb, path = late[-1]
    times = len({r['seconds'] for r in rows if r['seconds'] <= budget})
    lines = [f"{head} pcb's curve is **not** below path's: at {len(late)} of the {times} "
             "run times within it, pcb has no image yet or a higher error."]
    # By how much: the error at the last budget behind, and the time to the same error.
    if pcb is None:
        lines.append(f"* At {_ms(t)} pcb has no image; {path['method']} is at "
                     f"{path['relmse']:.2e}.")
    else:
        lines.append(f"* At {_ms(t)}: {pcb['method']} {pcb['relmse']:.2e} against "
                     f"{path['method']} {path['relmse']:.2e} "
                     f"({pcb['relmse'] / max(path['relmse'], 1e-30):.1f}x higher).")
    return lines + _why(rows, budget_rows, denoised)


def _why(rows, budget_rows, denoised):
    """Markdown lines: pcb's lowest error and path's time to it, pcb's time floor, what
    denoising leaves of its error and, with diagnose rows, the sources that lead it."""
    best = _lowest(rows, 'pcb', float('inf'))
    rival = _first_reaching(rows, 'path', best['relmse'])
    if rival is None:
        reach = 'no path run reaches.'
    elif rival['seconds'] < best['seconds']:
        reach = (f"path reaches with {rival['method']} in {_ms(rival['seconds'])}, "
                 f"{best['seconds'] / rival['seconds']:.1f}x sooner.")
    else:
        reach = (f"path reaches with {rival['method']} only in {_ms(rival['seconds'])}, "
                 f"{rival['seconds'] / best['seconds']:.1f}x later.")
    lines = [f"* pcb's lowest error, {best['relmse']:.2e} ({best['method']}, "
             f"{_ms(best['seconds'])}): {reach}"]
    # Why: pcb's time floor, and what denoising leaves of its error.
    fastest = min((r for r in rows if family(r['method']) == 'pcb'),
                  key=lambda r: r['seconds'])
    lines.append(f"* Time: pcb's fastest run takes {_ms(fastest['seconds'])}, of which its "
                 f"bake and bounce solve {_ms(fastest['bake_seconds'])}.")
    same = [r for r in rows if r['method'] == 'pcb+oidn' and r['run'] == best['run']]
    raw = [r for r in rows if r['method'] == 'pcb' and r['run'] == best['run']]
    if same and raw and same[0]['relmse'] < raw[0]['relmse']:
        lines.append(f"* Error: denoising takes the lowest-error run from "
                     f"{raw[0]['relmse']:.2e} to {same[0]['relmse']:.2e} (the rest: pcb's "
                     "bias, OIDN's own error, the reference's noise and any noise OIDN "
                     "leaves).")
    elif same and raw:
        lines.append(f"* Error: denoising does not lower the lowest-error run's error "
                     f"({raw[0]['relmse']:.2e} -> {same[0]['relmse']:.2e}).")
    lead = budget_lead(budget_rows, rows[0]['scene'])
    if lead:
        oidn = ', most of which OIDN removes' if denoised else ''
        lines.append('* Error budget (mi-pcb diagnose: the relMSE each source removes; '
                     f'direct is the camera pass noise{oidn}): {lead}.')
    return lines
