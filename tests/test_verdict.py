"""The compare summary's verdict (mi_pcb.verdict) on runs whose curves are known."""

import pytest

from mi_pcb import cli, diagnose
from mi_pcb.compare import summary
from mi_pcb.verdict import behind, budget_lead, verdict


def run(method, ms, relmse, bake_ms=0.0, number=0):
    return dict(scene='room', method=method, run=number, seconds=ms / 1e3,
                bake_seconds=bake_ms / 1e3, relmse=relmse)


#: path's and path + OIDN's ladders, and one pcb rung that is below them from 55 ms to
#: 90 ms only: path + OIDN's 92-ms run (3e-4) passes pcb + OIDN's 5e-4.
ROWS = [run('path', 10, 1e-2), run('path+oidn', 12, 2e-3),
        run('path', 30, 3e-3), run('path+oidn', 32, 8e-4),
        run('path', 90, 1e-3), run('path+oidn', 92, 3e-4),
        run('pcb', 50, 2e-3, bake_ms=30), run('pcb+oidn', 55, 5e-4, bake_ms=30)]


def budget_row(source, fraction):
    return dict(scene='room', source=source, setting='', baseline='default',
                relmse_before=1e-3, relmse_after=1e-3 * (1 - fraction),
                reduction=1e-3 * fraction, reduction_fraction=fraction, bias_before=0.0,
                bias_after=0.0, bias_before_rgb='', bias_after_rgb='', seconds=1.0,
                res=64, spp=64, max_depth=-1, reference='', variant='llvm_ad_rgb',
                device='CPU')


def test01_behind_at_the_run_times_worked_out_by_hand():
    # Run times within 100 ms: 10, 12, 30, 32 (pcb has no image), 50 (2e-3 against
    # path + OIDN's 8e-4), 55 and 90 (5e-4 below 8e-4), 92 (5e-4 above 3e-4).
    late = behind(ROWS)
    assert [round(t * 1e3) for t, _, _ in late] == [10, 12, 30, 32, 50, 92]
    assert [p and p['relmse'] for _, p, _ in late] == [None] * 4 + [2e-3, 5e-4]
    # path's family at 30 ms is path + OIDN's 12-ms 2e-3, below path's own 3e-3.
    assert [q['relmse'] for _, _, q in late] == [1e-2, 2e-3, 2e-3, 8e-4, 8e-4, 3e-4]
    # A budget of 91 ms leaves path + OIDN's last run out: behind only before 55 ms.
    assert [round(t * 1e3) for t, _, _ in behind(ROWS, 0.091)] == [10, 12, 30, 32, 50]


def test02_verdict_says_by_how_much_and_why():
    lines = verdict(ROWS)
    assert 'is **not** below' in lines[0] and '6 of the 8 run times' in lines[0]
    assert lines[1] == '* At 92 ms: pcb+oidn 5.00e-04 against path+oidn 3.00e-04 (1.7x higher).'
    # pcb + OIDN's 5e-4 at 55 ms: path first gets there at 92 ms.
    assert '5.00e-04 (pcb+oidn, 55 ms): path reaches with path+oidn only in 92 ms, 1.7x later.' \
        in lines[2]
    assert "pcb's fastest run takes 50 ms, of which its bake and bounce solve 30 ms" in lines[3]
    assert 'from 2.00e-03 to 5.00e-04' in lines[4]


def test03_verdict_below_and_without_runs():
    # Without OIDN runs the verdict names path alone.
    rows = [run('path', 20, 1e-2), run('path', 80, 4e-3), run('pcb', 5, 1e-3, bake_ms=2)]
    assert verdict(rows) == ["**Up to 100 ms:** pcb's curve is below path's at every budget "
                             'from 5 ms on.']
    # A pcb run whose error is not finite is no image, and cannot count as below.
    broken = [run('path', 20, 1e-2), run('pcb', 5, float('nan'))]
    assert verdict(broken) == ['**Up to 100 ms:** no pcb run with a finite error.']
    # Where no path run finished within the budget, the verdict still says pcb's time
    # and error (its fastest run, its lowest error and path's time to it).
    assert verdict([run('path', 200, 1e-2), run('pcb', 5, 1e-3, bake_ms=3)]) == [
        '**Up to 100 ms:** no path run finished within it (the fastest took 200 ms): '
        'nothing to compare.',
        "* pcb's lowest error, 1.00e-03 (pcb, 5 ms): no path run reaches.",
        "* Time: pcb's fastest run takes 5 ms, of which its bake and bounce solve 3 ms."]
    # Denoising that raises pcb's error is said as such, not called its bias.
    worse = [run('path', 20, 1e-2), run('pcb', 40, 2e-2, number=1),
             run('pcb+oidn', 45, 3e-2, number=1)]
    assert verdict(worse)[-1] == "* Error: denoising does not lower the lowest-error run's error " \
        '(2.00e-02 -> 3.00e-02).'
    # No path run with a finite error (all failed): pcb's lines alone.
    for rows in ([run('pcb', 5, 1e-3)], [run('path', 20, float('nan')), run('pcb', 5, 1e-3)]):
        assert verdict(rows)[:2] == [
            '**Up to 100 ms:** no path run with a finite error: nothing to compare.',
            "* pcb's lowest error, 1.00e-03 (pcb, 5 ms): no path run reaches."]
    late = [run('path', 200, 1e-3), run('pcb', 300, 1e-3, bake_ms=250)]
    assert verdict(late)[0] == ('**Up to 100 ms:** no path run finished within it (the '
                                'fastest took 200 ms): nothing to compare.')
    assert verdict(late)[1] == ("* pcb's lowest error, 1.00e-03 (pcb, 300 ms): path "
                                'reaches with path in 200 ms, 1.5x sooner.')
    # pcb has no image within the budget at all, and no path run reaches its error.
    slow = [run('path', 20, 1e-2), run('pcb', 150, 1e-4, bake_ms=120)]
    lines = verdict(slow)
    assert lines[1] == '* At 20 ms pcb has no image; path is at 1.00e-02.'
    assert lines[2].endswith('no path run reaches.')


def test04_budget_lead_from_a_diagnose_csv(tmp_path):
    rows = [budget_row('direct', 0.31), budget_row('raster', 0.39),
            budget_row('clusters', -0.05), budget_row('density', 0.06),
            budget_row('cloud', 0.5), budget_row('indirect', 0.66),
            budget_row('transport', 0.9)]
    path = tmp_path / 'budget.csv'
    diagnose.write_csv(str(path), rows)
    back = diagnose.read_csv(str(path))
    assert back[1]['reduction_fraction'] == pytest.approx(0.39) and back[1]['res'] == 64
    # Composite rows (cloud, indirect; transport, measured from the cloud row) and
    # sources that remove nothing are not leads; indirect is said as a whole.
    assert budget_lead(back, 'room') == ('raster +39 %, direct +31 %, density +6 %; the '
                                         'gathered light as a whole (indirect) +66 % '
                                         '(64x64, CPU)')
    assert budget_lead(back, 'another scene') is None
    text = summary([dict(r, filter='box', variant='llvm_ad_rgb', device='CPU',
                         reference_noise=None) for r in ROWS], budget_rows=back)
    assert '## room' in text and 'raster +39 %' in text and '6 of the 8 run times' in text


def test05_plot_names_a_bad_budget_file(tmp_path, capsys):
    (tmp_path / 'compare.csv').write_text('x\n')
    (tmp_path / 'not_a_budget.csv').write_text('scene,source\nroom,raster\n')
    for name, words in (('nope.csv', "--budget '"), ('not_a_budget.csv', 'not a diagnose CSV')):
        # The budget is read before the compare CSV: its fault is the one named.
        assert cli.main(['plot', str(tmp_path / 'compare.csv'), '--budget',
                         str(tmp_path / name)]) == 1
        err = capsys.readouterr().err.strip()
        assert words in err and name in err and '\n' not in err
