"""The plotting command lines of glider_bringup (plot_bag, plot_plan_view): an output that
cannot be written, or a bad number, is one line on stderr and exit status 2 (no
traceback)."""

import subprocess
import sys

import pytest

from glider_bringup import plot_bag, plot_plan_view


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    """A 2-s fast-time flight's bag (truth/state, estimate/state, ...)."""
    out = tmp_path_factory.mktemp('fly') / 'run'
    result = subprocess.run([sys.executable, '-m', 'glider_sim', 'fly', '--duration', '2',
                             '--bag', '--out', str(out)], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stderr
    path, = out.glob('*.mcap')
    return path


def usage_error(main, argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1, err
    return err


def test_plot_bag_output_that_cannot_be_written(bag, tmp_path, capsys):
    blocker = tmp_path / 'a_file'
    blocker.write_text('')
    err = usage_error(plot_bag.main, [str(bag), '--out', str(blocker)], capsys)
    assert err == f'plot_bag: error: --out {blocker}: cannot create it (not a folder)\n'
    err = usage_error(plot_bag.main, [str(bag), '--out', str(blocker / 'x')], capsys)
    assert err == f'plot_bag: error: --out {blocker / "x"}: cannot create it (Not a ' \
        'directory)\n'
    err = usage_error(plot_bag.main, [str(bag), '--out', str(tmp_path), '--prefix', 'a/b'],
                      capsys)
    assert err == f'plot_bag: error: cannot write {tmp_path}/a/b_glide_path.png: No such ' \
        'file or directory\n'
    assert plot_bag.main([str(bag), '--out', str(tmp_path / 'figs')]) == 0   # and it draws
    assert len(list((tmp_path / 'figs').glob('*.png'))) == 3


@pytest.fixture
def plan_view_bag(monkeypatch, tmp_path):
    """A bag path whose plan view is a short straight track (read_plan_view stubbed: the
    command line's handling is what is tested, not the bag's reading)."""
    data = {'pose': [(0.0, 0.0, 0.0), (10.0, 5.0, 2.0)], 'nav': [], 'fixes': [],
            'current': []}

    class Info:
        problems = []
    monkeypatch.setattr(plot_plan_view, 'read_plan_view', lambda path: (data, Info()))
    path = tmp_path / 'box.mcap'
    path.write_bytes(b'')
    return path


def test_plot_plan_view_bad_current_or_output(plan_view_bag, tmp_path, capsys):
    for current in (['nan', '0'], ['0', 'inf']):
        err = usage_error(plot_plan_view.main, [str(plan_view_bag), '--out',
                                                str(tmp_path / 'p.png'), '--true-current',
                                                *current], capsys)
        assert err.startswith('plot_plan_view: error: --true-current takes finite north '
                              'and east speeds'), err
    blocker = tmp_path / 'a_file'
    blocker.write_text('')
    err = usage_error(plot_plan_view.main, [str(plan_view_bag), '--out',
                                            str(blocker / 'p.png')], capsys)
    assert err == f'plot_plan_view: error: cannot write {blocker / "p.png"}: Not a ' \
        'directory\n'
    err = usage_error(plot_plan_view.main, [str(plan_view_bag), '--out',
                                            str(tmp_path / 'p.nosuchformat')], capsys)
    assert err.startswith(f'plot_plan_view: error: cannot write {tmp_path / "p.nosuchformat"}')
    assert not list(tmp_path.glob('p.*'))
    assert plot_plan_view.main([str(plan_view_bag), '--out', str(tmp_path / 'p.png'),
                                '--true-current', '0.1', '0']) == 0
    assert (tmp_path / 'p.png').read_bytes()[:4] == b'\x89PNG'
