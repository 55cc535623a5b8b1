"""The demo's ``--live [--speed N]`` graph and options, and its figures without a bag
(a live run itself: tests/test_live_view.py flies the same nodes with a WebSocket client)."""

from pathlib import Path

import pytest

from glider_bringup import demo


def _args(spec):
    return ' '.join(spec.args)


def test_live_adds_the_live_view_and_paces_the_run(tmp_path):
    specs = demo.specs(tmp_path, 120.0, 'estimate', live=4.0)
    by_name = {s.executable: s for s in specs}
    sim, observer = _args(by_name['simulator']), _args(by_name['observer'])
    for item in ('pacing:=realtime', 'realtime_factor:=4.0', 'realtime.wait_for_graph:=true'):
        assert item in sim
    assert 'lockstep.wait_for_commands:=false' in observer
    assert 'live_view.yaml' in _args(by_name['live_view'])
    assert 'port:=' not in _args(by_name['live_view'])
    assert 'port:=9999' in _args(demo.specs(tmp_path, 1.0, 'estimate', live=1.0,
                                            port=9999)[-1])
    plain = {s.executable: s for s in demo.specs(tmp_path, 120.0, 'estimate')}
    assert 'live_view' not in plain and 'pacing:=realtime' not in _args(plain['simulator'])
    # Composed, the live view still runs (in a process of its own or with the rest).
    assert any('live_view' in _args(s) or s.executable == 'live_view'
               for s in demo.specs(tmp_path, 1.0, 'estimate', compose='all', live=1.0))


def test_live_lines_name_the_url_and_an_existing_layout():
    url, layout = demo.live_lines(2.0)
    assert 'ws://127.0.0.1:8765' in url and '2x real time' in url
    path = Path(layout.split('layout: ', 1)[1].split(' (')[0])
    assert path.name == 'foxglove_layout.json' and path.is_file()
    assert 'ws://127.0.0.1:9000' in demo.live_lines(1.0, 9000)[0]


@pytest.mark.parametrize('argv, problem', [
    (['--speed', '2'], '--speed and --port go with --live'),
    (['--live', '--speed', '0'], '--speed must be > 0'),
    (['--live', '--speed', '1e9'], '--speed must be > 0 and at most 1000 (got 1e+09)'),
    (['--live', '--port', '70000'], '--port must be in 0..65535'),
])
def test_bad_live_options_exit_2_with_one_line(argv, problem, capsys, tmp_path):
    with pytest.raises(SystemExit) as exc:
        demo.parse_args(['--out', str(tmp_path / 'run')] + argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and problem in err[0]


def test_live_speed_defaults_to_real_time(tmp_path):
    args = demo.parse_args(['--out', str(tmp_path / 'run'), '--live'])
    assert args.speed == 1.0 and not args.no_plots


def test_figures_of_a_run_without_a_bag_come_from_its_trajectory(tmp_path):
    # (The drawing itself is the one of a run with a bag: tests/test_bag_demo.py.)
    import numpy as np

    from glider_bringup import plot_bag
    from glider_sim import fast_time
    run = fast_time.fly(fast_time.load_flight('section4'), duration=2.0, out_dir=tmp_path)
    data = plot_bag.read_trajectory(tmp_path / 'trajectory.csv')
    assert sorted(data) == ['command', 'estimate', 'truth']
    t, truth = data['truth']
    assert np.allclose(t, run.t) and np.allclose(truth, run.truth, rtol=1e-12, atol=0)
    t, command = data['command']
    ok = np.isfinite(run.command).all(axis=1)
    assert np.allclose(t, run.t[ok]) and np.allclose(command, run.command[ok])


def test_the_demo_goes_on_to_its_outputs_once_its_reader_is_gone(tmp_path):
    """``./scripts/demo.sh | tee log`` and Ctrl-C: tee ends with the run, and the demo's
    report lines after it met a closed pipe (a BrokenPipeError traceback, the figures not
    drawn). Now its lines go to /dev/null and it goes on: here, after 2000 lines into a
    pipe closed at once, it still writes a file and exits 0, with no traceback."""
    import subprocess
    import sys
    done = tmp_path / 'done'
    script = ('import sys; from pathlib import Path; from glider_bringup import demo\n'
              'for _ in range(2000):\n'
              '    demo._say("x" * 100)\n'
              f'Path({str(done)!r}).write_text("drawn")\n')
    proc = subprocess.Popen([sys.executable, '-c', script], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    proc.stdout.close()                 # the reader is gone before the first line
    stderr = proc.stderr.read()
    assert proc.wait(timeout=60) == 0, stderr
    assert 'Traceback' not in stderr and 'BrokenPipeError' not in stderr, stderr
    assert done.read_text() == 'drawn'


def test_a_few_lines_into_a_closed_pipe_end_0_without_pythonunbuffered(tmp_path):
    """The report is a few lines: in a pipe's buffer (PYTHONUNBUFFERED unset, e.g. python -m
    glider_bringup.demo without scripts/env.sh) they met the closed pipe only at exit:
    'Exception ignored ... BrokenPipeError' and exit status 120. Each line is flushed now."""
    import os
    import subprocess
    import sys
    script = ('from glider_bringup import demo\n'
              'for _ in range(20):\n'
              '    demo._say("x" * 60)\n')
    env = {k: v for k, v in os.environ.items() if k != 'PYTHONUNBUFFERED'}
    proc = subprocess.Popen([sys.executable, '-c', script], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)
    proc.stdout.close()                 # the reader is gone before the first line
    stderr = proc.stderr.read()
    assert proc.wait(timeout=60) == 0, stderr
    assert 'BrokenPipeError' not in stderr, stderr
