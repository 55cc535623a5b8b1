"""The demo (glider_bringup.demo) runs on a ROS domain of its own: a free one by default
(so two demos on one machine never cross-talk), printed; --domain-id or
$GLIDER_DEMO_DOMAIN_ID forces one."""

import os
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from glider_bringup import demo

#: A Python that another user may run (the project's .venv is root's alone).
SYSTEM_PYTHON = '/usr/bin/python3'


@pytest.fixture(autouse=True)
def own_claims(monkeypatch, tmp_path):
    """The demo's domain claims of these tests in a folder of their own (not a real demo's)."""
    monkeypatch.setattr(demo, 'LOCK_DIR', str(tmp_path / 'claims'), raising=False)
    monkeypatch.setattr(demo, '_CLAIMS', {}, raising=False)
    (tmp_path / 'claims').mkdir()


def test_a_free_domain_is_picked_from_the_seed_skipping_used_ones():
    used = {demo.MIN_DOMAIN + 5, demo.MIN_DOMAIN + 6}
    anyone = dict(claim=lambda d: True)
    assert demo.free_domain(5, is_free=lambda d: d not in used, **anyone) == demo.MIN_DOMAIN + 7
    assert demo.free_domain(0, is_free=lambda d: True, **anyone) == demo.MIN_DOMAIN
    span = demo.MAX_DOMAIN - demo.MIN_DOMAIN + 1
    assert demo.free_domain(span + 3, is_free=lambda d: True, **anyone) == demo.MIN_DOMAIN + 3


def test_two_demos_started_at_once_get_different_domains(tmp_path):
    """Both see the same ports free (their nodes bind them only seconds later): the first
    demo's claim (a lock file, held while it runs) sends the second to the next domain."""
    first = demo.free_domain(5, is_free=lambda d: True)
    assert first == demo.MIN_DOMAIN + 5
    # Another demo process: the claim of this one is a lock it cannot take.
    other = subprocess.run(
        [sys.executable, '-c', 'import sys; from glider_bringup import demo; '
         'demo.LOCK_DIR = sys.argv[1]; print(demo.free_domain(5, is_free=lambda d: True))',
         str(tmp_path / 'claims')], capture_output=True, text=True, timeout=60)
    assert other.returncode == 0, other.stderr
    assert int(other.stdout) == demo.MIN_DOMAIN + 6
    # Once a demo has ended (here: its claim released), its domain is free again.
    demo._CLAIMS.pop(first).close()
    again = subprocess.run(
        [sys.executable, '-c', 'import sys; from glider_bringup import demo; '
         'demo.LOCK_DIR = sys.argv[1]; print(demo.free_domain(5, is_free=lambda d: True))',
         str(tmp_path / 'claims')], capture_output=True, text=True, timeout=60)
    assert int(again.stdout) == first, again.stderr


def test_a_domain_in_use_is_seen_as_used():
    """A participant of domain d binds 7400 + 250 d + 10 (the RTPS port mapping)."""
    domain = demo.MAX_DOMAIN
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        try:
            sock.bind(('0.0.0.0', 7400 + 250 * domain + 10))
        except OSError:
            pytest.skip('that port is taken already')
        assert not demo.domain_free(domain)
        assert demo.free_domain(domain - demo.MIN_DOMAIN) != domain


def test_the_domain_can_be_forced(monkeypatch, tmp_path):
    monkeypatch.delenv(demo.DOMAIN_ENV, raising=False)
    assert demo.parse_args(['--out', str(tmp_path / 'a')]).domain_id is None
    assert demo.parse_args(['--out', str(tmp_path / 'a'), '--domain-id', '42']).domain_id == 42
    monkeypatch.setenv(demo.DOMAIN_ENV, '17')
    assert demo.parse_args(['--out', str(tmp_path / 'a')]).domain_id == 17
    assert demo.parse_args(['--out', str(tmp_path / 'a'), '--domain-id', '3']).domain_id == 3
    for bad_env, argv in (('x', []), ('17', ['--domain-id', '500'])):
        monkeypatch.setenv(demo.DOMAIN_ENV, bad_env)
        with pytest.raises(SystemExit) as exc:
            demo.parse_args(['--out', str(tmp_path / 'b')] + argv)
        assert exc.value.code == 2


def test_an_out_folder_that_cannot_be_made_is_one_line_and_exit_2(tmp_path, capsys):
    blocker = tmp_path / 'a_file'
    blocker.write_text('')
    assert demo.main(['--out', str(blocker / 'run'), '--domain-id', '7']) == 2
    err = capsys.readouterr().err
    assert err == f'demo.sh: error: --out {blocker / "run"}: cannot create it (Not a ' \
        'directory)\n'


@pytest.mark.parametrize('duration', ['1e300', '1e12'])
def test_a_duration_beyond_a_day_is_a_usage_error(tmp_path, capsys, duration):
    """1e300 s overflowed the simulator's nanosecond clock: it died at its first step."""
    with pytest.raises(SystemExit) as exc:
        demo.parse_args(['--out', str(tmp_path / 'o'), '--duration', duration])
    assert exc.value.code == 2
    assert capsys.readouterr().err == \
        f'demo.sh: error: --duration must be at most 86400 s (got {float(duration):g})\n'


def run_writing(out, summary):
    """A stand-in for the launcher's LaunchGroup whose run writes ``out/logs/`` and the
    monitor's ``summary`` (JSON text) into ``out``, and exits 0."""
    class Run:
        def __init__(self, specs, **kwargs):
            self.specs = specs

        def run(self):
            (out / 'logs').mkdir()
            (out / 'summary.json').write_text(summary)
            return 0
    return Run


def test_a_run_stopped_before_its_first_step_is_reported_without_a_traceback(
        monkeypatch, tmp_path, capsys):
    """Ctrl-C or SIGTERM right after the start: the monitor's summary.json has no statistics
    yet (what the graph wrote is kept); the demo says so instead of a KeyError."""
    out = tmp_path / 'run'
    monkeypatch.setattr(demo.launcher, 'LaunchGroup', run_writing(
        out, '{"rejected": {}, "late_messages": 0, "complete": true}'))
    assert demo.main(['--out', str(out), '--domain-id', '7']) == 0
    captured = capsys.readouterr()
    assert captured.err == f'demo.sh: the run stopped before its first step: nothing to ' \
        f'report (its outputs and logs are in {out})\n'
    assert (out / 'summary.json').exists()


@pytest.mark.skipif(not hasattr(os, 'geteuid') or os.geteuid() != 0
                    or shutil.which('setpriv') is None or not os.path.exists(SYSTEM_PYTHON),
                    reason='needs root, setpriv and the system python3 to act as another user')
def test_another_users_claim_file_can_be_claimed_once_released(tmp_path):
    """A shared /tmp: one user's claim file (0644) must not stand as a claim for every other
    user for ever (it was opened for appending, which another user may not)."""
    import tempfile
    shared = Path(tempfile.mkdtemp(prefix='glider-claims-', dir='/tmp'))
    try:
        shared.chmod(0o1777)
        taken = shared / 'glider-demo-domain-7.lock'
        taken.touch()
        taken.chmod(0o644)                          # root's, released
        # A copy of the package the other user can read (the checkout may not be).
        package = shared / 'src' / 'glider_bringup'
        shutil.copytree(Path(demo.__file__).resolve().parent, package,
                        ignore=shutil.ignore_patterns('__pycache__'))
        for path in [shared / 'src', package, *package.iterdir()]:
            path.chmod(0o755 if path.is_dir() else 0o644)
        script = ('import sys; from glider_bringup import demo; demo.LOCK_DIR = sys.argv[1]; '
                  'print(demo.claim_domain(7), demo.claim_domain(8))')
        out = subprocess.run(
            ['setpriv', '--reuid=65534', '--regid=65534', '--clear-groups', 'env', '-i',
             f'PYTHONPATH={shared / "src"}', SYSTEM_PYTHON, '-s', '-B', '-c', script,
             str(shared)],
            capture_output=True, text=True, timeout=60, cwd='/tmp')
        assert out.stdout.split() == ['True', 'True'], out.stdout + out.stderr
    finally:
        shutil.rmtree(shared, ignore_errors=True)


def test_a_forced_domain_is_claimed_too(monkeypatch, tmp_path, capsys):
    """A demo choosing its own domain skips the one a demo was told to use."""
    forced = demo.MIN_DOMAIN + 5

    class Run:
        def __init__(self, specs, **kwargs):
            self.other = None

        def run(self):
            # another demo, started meanwhile from the same seed: the next domain
            self.other = subprocess.run(
                [sys.executable, '-c', 'import sys; from glider_bringup import demo; '
                 'demo.LOCK_DIR = sys.argv[1]; print(demo.free_domain(5, is_free=lambda d: '
                 'True))', demo.LOCK_DIR], capture_output=True, text=True, timeout=60)
            return 0
    runs = []
    monkeypatch.setattr(demo.launcher, 'LaunchGroup',
                        lambda specs, **kw: runs.append(Run(specs)) or runs[-1])
    demo.main(['--out', str(tmp_path / 'run'), '--domain-id', str(forced)])
    other = runs[0].other
    assert other.stdout.split() == [str(forced + 1)], other.stderr


def test_a_forced_domain_another_demo_uses_is_warned_about(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(demo, 'claim_domain', lambda domain: False)     # held by another

    class Run:
        def __init__(self, specs, **kwargs):
            pass

        def run(self):
            return 0
    monkeypatch.setattr(demo.launcher, 'LaunchGroup', Run)
    demo.main(['--out', str(tmp_path / 'run'), '--domain-id', '9'])
    assert 'demo.sh: warning: another demo runs on ROS domain 9: the two runs will see ' \
        'each other\n' in capsys.readouterr().err


def test_ctrl_c_while_drawing_keeps_the_run_and_says_so(monkeypatch, tmp_path, capsys):
    out = tmp_path / 'run'

    def interrupted(out_dir, bags):
        raise KeyboardInterrupt
    monkeypatch.setattr(demo.launcher, 'LaunchGroup', run_writing(
        out, '{"t_end": 120.0, "wall_time": 5.0, "real_time_factor": 24.0, '
        '"glide_angle_deg": -30.0, "speed": 0.3, "complete": true}'))
    monkeypatch.setattr(demo, 'draw_figures', interrupted)
    try:
        code = demo.main(['--out', str(out), '--domain-id', '7', '--no-bag'])
    except KeyboardInterrupt:
        pytest.fail('the Ctrl-C ended the demo with a traceback')
    assert code == 130
    assert capsys.readouterr().err == f"demo.sh: interrupted while drawing the figures: the " \
        f"run's outputs are kept in {out} (plot_bag draws them)\n"
    assert (out / 'summary.json').exists()


def test_real_flight_takes_a_free_domain_claimed_as_a_demo_does(monkeypatch):
    """scripts/real_flight.sh (and speed_through_water) without $ROS_DOMAIN_ID: a free
    domain of 1..101, claimed, so a demo started meanwhile takes another (it was
    102 + pid % 100: not probed, not claimed, its ports in Linux's ephemeral range), and
    discovery on this host only. A $ROS_DOMAIN_ID given is kept."""
    from glider_bringup import real_flight
    monkeypatch.delenv('ROS_DOMAIN_ID', raising=False)
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'SUBNET')
    real_flight.isolate_domain()
    domain = int(os.environ['ROS_DOMAIN_ID'])
    assert demo.MIN_DOMAIN <= domain <= demo.MAX_DOMAIN
    assert list(demo._CLAIMS) == [domain]
    assert os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    other = subprocess.run(
        [sys.executable, '-c', 'import sys; from glider_bringup import demo; '
         'demo.LOCK_DIR = sys.argv[1]; print(demo.free_domain(int(sys.argv[2]), '
         'is_free=lambda d: True))', demo.LOCK_DIR, str(domain - demo.MIN_DOMAIN)],
        capture_output=True, text=True, timeout=60)
    assert other.returncode == 0 and int(other.stdout) != domain, other.stderr
    demo._CLAIMS.pop(domain).close()
    monkeypatch.setenv('ROS_DOMAIN_ID', '42')
    real_flight.isolate_domain()
    assert os.environ['ROS_DOMAIN_ID'] == '42' and not demo._CLAIMS
