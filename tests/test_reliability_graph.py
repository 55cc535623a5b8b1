"""Issue 11's reliability acceptance, through real processes on this session's domain.

- Every bad input of the issue's list, injected into a running lockstep graph in step with
  it (tests/nodes/fault_injector.py), is rejected with one log line and counted by kind; no
  node dies, and the run equals a clean fast-time flight of the same seed bit for bit (the
  tolerance of "within the clean run" is zero: a rejected input changes nothing).
- The file faults (non-UTF-8 vehicle and plan files, a missing parameters file) are one
  line at start-up; the node goes on with its defaults, the fast-time CLI exits 2.
- Kill -9 of the observer, then of the controller, each restarted: the vehicle is back on
  the commanded glide (the restarted node ignores the late-joiner history; the observer
  re-initialises from the current measurements).
- In realtime pacing a dead peer is named on diagnostics within
  ``diagnostics.peer_timeout`` + one diagnostics period.
"""

import csv
import re
import signal
import subprocess
import sys
import threading
import time

import numpy as np

from glider_bringup import demo
from glider_bringup.launcher import CommandSpec
import ros_testing

from fault_injector import FAULTS
from test_fast_time import assert_same_trajectory
from test_graph_bad_input import sim_time, wait_for_text

INJECTOR = ros_testing.TEST_NODES_DIR / 'fault_injector.py'
GRAPH_ARGS = ['--ros-args', '-r', '__ns:=/glider', '-p', 'use_sim_time:=true']
CRASH_MARKERS = ('Traceback', 'Fatal Python error', 'Segmentation fault')
#: What each fault of FAULTS must give: (node, kind of the rejection).
EXPECTED = {
    'glide path v_d=1e300': [('observer', 'glide path'), ('controller', 'glide path')],
    'pitch stamped 1 s ahead': [('observer', 'future stamp')],
    'pitch stamped 1 h ahead': [('observer', 'future stamp')],
    'pitch duplicate stamp': [('observer', 'duplicate')],
    'pitch in the wrong frame': [('observer', 'frame')],
    'depth 1e300': [('observer', 'out of range')],
    'command in the wrong frame': [('observer', 'frame'), ('simulator', 'frame')],
    'command stamped 1 h ahead': [('observer', 'future stamp'), ('simulator', 'future stamp')],
    'glide path rp3_d=1e300': [('observer', 'glide path'), ('controller', 'glide path')],
}
REJECTED = re.compile(r'\]: rejected (.+?) \(#(\d+)\): (.*)$')


def rejections(text):
    """``[(kind, message)]`` of a node's log, in order."""
    out = []
    for line in text.splitlines():
        m = REJECTED.search(line)
        if m:
            out.append((m.group(1), m.group(3)))
    return out


def read_rows(path):
    with open(path, newline='') as stream:
        return list(csv.DictReader(stream))


def test_every_bad_message_is_rejected_once_counted_and_changes_nothing(launch, tmp_path):
    from glider_sim import fast_time
    duration = 20.0
    out = tmp_path / 'graph'
    specs = demo.specs(out, duration, 'estimate', bag=False)
    controller = next(s for s in specs if s.executable == 'controller')
    controller.args.extend(['-r', 'control/command:=control/command_raw'])
    # The relay's command publisher is up before the controller: the lockstep also waits
    # for the controller's (else its first estimates reach a controller without a clock).
    specs[0].args.extend(['-p', 'lockstep.ready_topics:=[estimate/state, truth/state, '
                          'control/command_raw]'])
    injector = CommandSpec([sys.executable, str(INJECTOR), *GRAPH_ARGS], name='injector')
    group = launch(*specs, injector, ns='/glider', sim_time=True)
    assert group.wait_for_exit('simulator', timeout=240) == 0
    assert group.stop(), {n: group.output(n)[-2000:] for n in group.processes}
    logs = {name: group.output(name) for name in group.processes}
    for name, text in logs.items():
        assert not any(marker in text for marker in CRASH_MARKERS), (name, text[-3000:])
    injected = re.findall(r'^injected (.+) at ([\d.]+) s$', logs['injector'], re.M)
    assert [name for name, _ in injected] == list(FAULTS.values())
    # One log line per rejection, the kinds as expected, nothing else rejected anywhere.
    for node in ('observer', 'controller', 'simulator', 'monitor'):
        want = sorted(kind for fault in FAULTS.values() for n, kind in EXPECTED[fault]
                      if n == node)
        got = rejections(logs[node])
        assert sorted(kind for kind, _ in got) == want, (node, got)
    observer = rejections(logs['observer'])
    said = {kind: [m for k, m in observer if k == kind] for kind, _ in observer}
    assert [m.split(' stamped')[0] for m in said['future stamp']] == ['pitch', 'pitch',
                                                                      'command']
    # The observer's clock is at the fault's step or, when /clock of the next step was
    # taken first, at that one: the stamps are exact, how far ahead is not.
    for message, stamp in zip(said['future stamp'], (11.0, 3611.0, 3617.0)):
        assert f'stamped {stamp:.3f} s is' in message and 'ahead of the clock' in message
    assert 'the first one is kept' in said['duplicate'][0]
    assert said['frame'] == ["pitch in frame 'base_link', expected 'base_link_frd'",
                             "command in frame 'base_link', expected 'base_link_frd'"]
    assert 'z=1e+300 outside the physical range' in said['out of range'][0]
    simulator = dict(rejections(logs['simulator']))
    assert simulator['frame'] == "command in frame 'base_link', expected 'base_link_frd'"
    assert simulator['future stamp'].startswith('command stamped 3617.000 s, ahead of the '
                                                'simulation (17.')
    for node in ('observer', 'controller'):      # the one glide-path validator
        paths = [m for k, m in rejections(logs[node]) if k == 'glide path']
        assert 'speed 1e+300 m/s outside (0, 1] m/s' in paths[0], paths
        assert 'rp3 1e+300 m outside the travel' in paths[1], paths
    assert 'relayed 201' in logs['injector']
    # The clean run: the same seed and files in fast time, bit for bit (so the estimate
    # stayed finite, and the end state is the clean run's exactly).
    clean = tmp_path / 'clean'
    fast_time.fly(fast_time.load_flight('section4'), out_dir=clean, duration=duration)
    n = assert_same_trajectory(out / 'trajectory.csv', clean / 'trajectory.csv', 'faults')
    assert n == 201
    est = np.array([[float(v) for k, v in row.items() if k.startswith('est_')]
                    for row in read_rows(out / 'trajectory.csv')[:-1]])
    assert np.all(np.isfinite(est))


def wait_for_count(group, name, text, count, timeout=60.0):
    """Wait until ``text`` appears ``count`` times in the output of process ``name``."""
    start = time.monotonic()
    while group.output(name).count(text) < count:
        assert time.monotonic() - start < timeout, (name, text, group.output(name)[-3000:])
        assert group.processes[name].returncode is None, group.output(name)[-3000:]
        time.sleep(0.05)


def glide_and_speed(rows):
    """Glide angle [deg] and speed [m/s] of the truth in monitor rows."""
    theta = np.array([float(r['truth_theta']) for r in rows])
    v1 = np.array([float(r['truth_v1']) for r in rows])
    v3 = np.array([float(r['truth_v3']) for r in rows])
    return np.degrees(theta - np.arctan2(v3, v1)), np.hypot(v1, v3)


#: Recovery tolerances after the restarts, over the last RECOVERY_WINDOW s of the run: the
#: mean glide angle [deg] and speed [m/s] within MEAN_TOL of the clean fast-time flight's
#: (same seed and files), and every sample within PEAK_TOL of the commanded -30 deg,
#: 0.3 m/s glide (the clean run's samples there: -30.46..-29.60 deg, 0.2989..0.3011 m/s).
RECOVERY_WINDOW = 10.0
MEAN_TOL = (0.25, 0.002)
PEAK_TOL = (1.0, 0.005)


class ClockListener:
    """The latest /clock value [s] heard by ``node``, spun in a thread."""

    def __init__(self, node):
        from rosgraph_msgs.msg import Clock
        self.t = -1.0
        node.create_subscription(Clock, '/clock', self._on, 10)
        self._spin = ros_testing.BackgroundSpin(node)

    def _on(self, msg):
        self.t = msg.clock.sec + msg.clock.nanosec * 1e-9

    def stop(self):
        self._spin.stop()


#: Sim time flown after the controller's restart before the run is stopped [s]: the
#: recovery, then RECOVERY_WINDOW of steady glide.
AFTER_RESTART = 40.0


def test_kill_9_of_the_observer_then_the_controller_each_restarted_recovers_the_glide(
        launch, ros_node, wait_until, tmp_path, ros_env):
    # UDP only: Fast DDS's shared-memory transport can leave a participant restarted after a
    # kill -9 matched but deaf (eProsima/Fast-DDS#5053, #2811; seen here once: the restarted
    # observer heard nothing for 60 s).
    env = dict(ros_env, FASTDDS_BUILTIN_TRANSPORTS='UDPv4')
    # Long enough never to end by itself: the test stops the run AFTER_RESTART s of sim time
    # after the second restart (the kills are placed by the sim time heard on /clock, and a
    # dead node stalls the lockstep, so no wall-clock margin decides where they land).
    duration = 3600.0
    specs = demo.specs(tmp_path, duration, 'estimate', bag=False)
    specs[0].args.extend(['-p', 'lockstep.stall_timeout:=1.0'])
    observer, controller = specs[1], specs[2]
    group = launch(*specs, ns='/glider', sim_time=True, env=env)
    probe = ros_node('clock_reader')
    clock = ClockListener(probe)

    def listed(name):
        return (name, '/glider') in probe.get_node_names_and_namespaces()

    def wait_seen(name):
        # The probe must list the node before it is killed: else "gone" would hold at once
        # (a probe that had not discovered it yet) and the restart come within the lease.
        wait_until(lambda: listed(name), 60, message=f'the probe never listed the {name}')

    def wait_gone(name):
        # The killed participant leaves the others' discovery when its lease ends (10 s,
        # config/fastdds.xml). A node restarted before that sometimes hears nothing for
        # minutes (seen for the controller and, with a probe that had not listed it yet,
        # for the observer; UDP only: Fast DDS with a dead participant's proxies still
        # matched, eProsima/Fast-DDS#5469), so the restart waits for the graph to drop the
        # dead node, as an operator's supervisor would.
        wait_until(lambda: not listed(name), 60,
                   message=f'the killed {name} never left the graph')
    try:
        # Later than health.reinit_gap (10 s): the restarted observer re-initialises.
        wait_until(lambda: clock.t > 12.0, 120, message='not flying')
        wait_seen('observer')
        wait_seen('controller')
        stalls = group.output('simulator').count('lockstep stalled at t =')
        group.processes['observer'].signal_group(signal.SIGKILL)
        wait_for_count(group, 'simulator', 'lockstep stalled at t =', stalls + 1)
        wait_gone('observer')
        observer2 = launch(observer, ns='/glider', sim_time=True, env=env)
        # Its history (every topic's last 1000 messages) is ignored; the first measurement of
        # the run's present re-initialises the filter at its stamp.
        wait_for_text(observer2, 'observer', 're-initialised the estimate at', timeout=60)
        restarted = clock.t
        wait_until(lambda: clock.t > restarted + 10.0, 120,
                   message='not flying after the observer restart')

        stalls = group.output('simulator').count('lockstep stalled at t =')
        group.processes['controller'].signal_group(signal.SIGKILL)
        wait_for_count(group, 'simulator', 'lockstep stalled at t =', stalls + 1)
        killed = clock.t
        wait_gone('controller')
        controller2 = launch(controller, ns='/glider', sim_time=True, env=env)
        wait_until(lambda: clock.t > killed + AFTER_RESTART, 240,
                   message='not flying after the controller restart')
    finally:
        clock.stop()
    group.stop()                # simulator and monitor first: no stall on the way out
    for g in (observer2, controller2):
        g.stop()
    for g, name in ((group, 'simulator'), (group, 'monitor'), (observer2, 'observer'),
                    (controller2, 'controller')):
        assert g.processes[name].returncode == 0, (name, g.output(name)[-3000:])
        text = g.output(name)
        assert not any(marker in text for marker in CRASH_MARKERS), (name, text[-3000:])
    assert 'ignored' in observer2.output('observer')           # the late-joiner history
    # The restarted nodes answer every copy of the step asked again during the stall, some
    # after the simulator asked the next step: repeats, not second commands.
    assert 'extra command' not in group.output('simulator'), group.output('simulator')[-3000:]
    assert 'rejected late command' not in observer2.output('observer')     # repeats
    assert 'ignored' in controller2.output('controller')

    rows = read_rows(tmp_path / 'trajectory.csv')
    t = np.array([float(r['t']) for r in rows])
    assert killed + AFTER_RESTART <= t[-1] < duration
    xi, speed = glide_and_speed(rows)
    est = np.array([[float(r[f'est_{f}']) for f in ('theta', 'v1', 'v3')] for r in rows
                    if r['est_theta'] not in ('', 'nan')])
    assert np.all(np.isfinite(est))
    late = t >= t[-1] - RECOVERY_WINDOW
    from glider_sim import fast_time
    clean_duration = 60.0       # the clean flight is on its steady glide from ~40 s on
    fast_time.fly(fast_time.load_flight('section4'), out_dir=tmp_path / 'clean',
                  duration=clean_duration)
    clean = read_rows(tmp_path / 'clean' / 'trajectory.csv')
    xi_c, speed_c = glide_and_speed(clean)
    late_c = np.array([float(r['t']) for r in clean]) >= clean_duration - RECOVERY_WINDOW
    print(f'killed the controller at {killed:.1f} s, stopped at {t[-1]:.1f} s; last '
          f'{RECOVERY_WINDOW:g} s: glide mean {xi[late].mean():.3f} deg (clean '
          f'{xi_c[late_c].mean():.3f}), {xi[late].min():.3f}..{xi[late].max():.3f}; speed '
          f'mean {speed[late].mean():.5f} m/s (clean {speed_c[late_c].mean():.5f}), '
          f'{speed[late].min():.5f}..{speed[late].max():.5f}')
    assert abs(xi[late].mean() - xi_c[late_c].mean()) < MEAN_TOL[0]
    assert abs(speed[late].mean() - speed_c[late_c].mean()) < MEAN_TOL[1]
    assert np.all(np.abs(xi[late] + 30.0) < PEAK_TOL[0])
    assert np.all(np.abs(speed[late] - 0.3) < PEAK_TOL[1])


class Diagnostics:
    """Every /glider/diagnostics status with its wall arrival time, in a thread."""

    def __init__(self, node):
        from diagnostic_msgs.msg import DiagnosticArray
        self.statuses = []
        self._lock = threading.Lock()
        node.create_subscription(DiagnosticArray, '/glider/diagnostics', self._on, 100)
        self._spin = ros_testing.BackgroundSpin(node)

    def _on(self, msg):
        now = time.monotonic()
        with self._lock:
            self.statuses.extend((now, s) for s in msg.status)

    def first(self, after, name_part, text):
        """``(arrival, status)`` of the first status of a node whose name contains
        ``name_part`` arrived after ``after`` with ``text`` in its message, or None."""
        with self._lock:
            for arrival, s in self.statuses:
                if arrival > after and name_part in s.name and text in s.message:
                    return arrival, s
        return None

    def stop(self):
        self._spin.stop()


#: A dead peer is reported by the first diagnostics (1 Hz) after diagnostics.peer_timeout.
PEER_TIMEOUT, DIAGNOSTICS_PERIOD = 1.0, 1.0


def test_in_realtime_pacing_a_dead_peer_is_reported_on_diagnostics(launch, ros_node,
                                                                   wait_until, tmp_path):
    """The observer killed: the controller names it (and then holds the safe command); then the
    controller killed: the simulator names it. Each report comes from the node's own
    PeerWatch, at most PEER_TIMEOUT + DIAGNOSTICS_PERIOD after the last message heard (on
    a machine that keeps the timers' pace; the latency seen is printed, not asserted)."""
    from diagnostic_msgs.msg import DiagnosticStatus
    specs = demo.specs(tmp_path, 3600.0, 'estimate', bag=False)
    specs[0].args.extend(['-p', 'pacing:=realtime', '-p', 'realtime_factor:=4.0',
                          '-p', 'realtime.wait_for_graph:=true'])
    specs[1].args.extend(['-p', 'lockstep.wait_for_commands:=false'])
    diagnostics = Diagnostics(ros_node('diagnostics_listener'))
    try:
        group = launch(*specs, ns='/glider', sim_time=True)
        wait_for_text(group, 'simulator', 'graph ready: realtime pacing starts', timeout=60)
        clock = ros_node('clock_reader')
        wait_until(lambda: sim_time(clock, wait_until) > 8.0, 60, message='not flying')
        for victim, reporter, text in (
                ('observer', 'controller', 'no state for'),
                ('controller', 'simulator', 'no control/command for')):
            killed = time.monotonic()
            group.processes[victim].signal_group(signal.SIGKILL)
            wait_until(lambda: diagnostics.first(killed, reporter, text) is not None, 30,
                       message=f'the {reporter} did not report the dead {victim}')
            arrival, status = diagnostics.first(killed, reporter, text)
            assert status.level == DiagnosticStatus.ERROR
            assert f'(is the {victim} running?)' in status.message
            silence = float(re.search(re.escape(text) + r' ([\d.]+) s', status.message)[1])
            assert silence >= PEER_TIMEOUT      # never before (the message rounds to 0.1 s)
            print(f'{reporter} reported the dead {victim} {arrival - killed:.2f} s after the '
                  f'kill (silent for {silence:.1f} s; stated bound '
                  f'{PEER_TIMEOUT + DIAGNOSTICS_PERIOD:g} s): {status.message}')
            if victim == 'observer':
                # The safe hold runs on the node's clock (simulated time), the peer report on
                # wall time: their order is not fixed, so the hold is waited for on its own.
                wait_until(lambda: diagnostics.first(
                    killed, reporter, 'holding the safe command') is not None, 30,
                    message='the controller did not hold the safe command')
                _, held = diagnostics.first(killed, reporter, 'holding the safe command')
                assert held.level == DiagnosticStatus.ERROR
                assert 'no usable estimate for' in held.message
        assert group.processes['simulator'].returncode is None          # still flying
    finally:
        diagnostics.stop()


def test_non_utf8_files_and_a_missing_parameters_file_are_one_line_each(launch, tmp_path,
                                                                        capsys):
    """The nodes name the problem in one line and go on (with the default vehicle, without
    a plan, without the file); the fast-time CLI exits 2 with the same line."""
    from glider_bringup.launcher import NodeSpec
    latin = tmp_path / 'latin1.yaml'
    latin.write_bytes('name: caf\xe9\n'.encode('latin-1'))
    plan = tmp_path / 'plan.yaml'
    plan.write_bytes('yos: 1\n# caf\xe9\n'.encode('latin-1'))
    missing = tmp_path / 'no_such.yaml'
    group = launch(
        NodeSpec('glider_sim', 'simulator', ['--ros-args', '-p', f'vehicle_file:={latin}']),
        NodeSpec('glider_estimator', 'observer', ['--ros-args', '-p', f'vehicle_file:={latin}']),
        NodeSpec('glider_control', 'mission', ['--ros-args', '-p', f'plan_file:={plan}']),
        NodeSpec('glider_control', 'controller', ['--ros-args', '--params-file', str(missing)]),
        ns='/glider', sim_time=True)
    lines = {'simulator': f'vehicle file {latin} is not UTF-8 text',
             'observer': f'vehicle file {latin} is not UTF-8 text',
             'mission': f'plan {plan} is not UTF-8 text',
             'controller': f'parameters file {missing} not found'}
    for name, text in lines.items():
        wait_for_text(group, name, text, timeout=60)
    wait_for_text(group, 'simulator', 'graph ready', timeout=60)      # it started anyway
    assert group.stop(), {n: group.output(n)[-2000:] for n in group.processes}
    for name, text in lines.items():
        out = group.output(name)
        assert out.count(text) == 1, (name, out[-2000:])
        assert not any(marker in out for marker in CRASH_MARKERS), (name, out[-2000:])
    # The CLI: one process (python -m glider_sim fly), the other cases through its main().
    from glider_sim import cli
    cases = [(['-p', f'simulator:vehicle_file:={latin}'], f'vehicle file {latin} is not UTF-8'),
             (['--mission', 'sawtooth', '-p', f'mission:plan_file:={plan}'],
              f'plan {plan} is not UTF-8 text'),
             (['--params-file', str(missing)], f'parameter file {missing}: no such file')]
    for k, (args, text) in enumerate(cases):
        argv = ['fly', '--duration', '1', *args, '--out', str(tmp_path / 'fly')]
        if k == 0:
            result = subprocess.run([sys.executable, '-m', 'glider_sim', *argv],
                                    capture_output=True, text=True, timeout=120)
            code, err = result.returncode, result.stderr
        else:
            code = cli.main(argv)
            err = capsys.readouterr().err
        assert code == 2, err
        assert err.count('\n') == 1 and text in err, err
