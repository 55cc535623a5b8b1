"""Fast time (glider_sim.fast_time, ``python -m glider_sim fly``): the demo's flights in one
process without DDS, from the demo's parameter files; deterministic per seed; the same
trajectory as the lockstep graph bit for bit (the section IV demo in test_graph.py, a
2-yo sawtooth here); the outputs and the bag of the CLI."""

import json
import subprocess
import sys

import numpy as np
import pytest

from glider_bringup import demo
from glider_sim import fast_time
from glider_sim.trajectory import read_csv_rows

#: Columns of a trajectory.csv row: t, truth (11), estimate (11), command (3), covariance.
EST_CMD_COV = slice(12, None)


def _spec_parameters(spec):
    """(parameter files, -p overrides) of a demo NodeSpec, in order."""
    files, items, args = [], [], spec.args
    for i, arg in enumerate(args[:-1]):
        if arg == '--params-file':
            files.append(args[i + 1])
        elif arg == '-p':
            items.append(args[i + 1])
    return files, items


@pytest.mark.parametrize('mission', ['section4', 'sawtooth', 'waypoints'])
def test_the_flights_are_the_demo_specs(tmp_path, mission):
    """Fast time reads the files the demo launches each node with, and the same overrides
    (the graph-only ones aside: readiness topics, the mission's lockstep answers, the
    monitor's folder)."""
    duration = {'section4': 120.0, 'sawtooth': 3000.0}.get(mission, 30000.0)
    specs = {s.executable: s for s in demo.specs(tmp_path, duration, 'estimate', mission,
                                                 bag=False)}
    for node, (files, items) in fast_time.FLIGHTS[mission].items():
        demo_files, demo_items = _spec_parameters(specs[node])
        assert [fast_time.share_file(*f) for f in files] == demo_files
        demo_items = [i for i in demo_items if not i.startswith(
            ('lockstep.ready_topics', 'lockstep.mission_answers'))]
        assert [fast_time._expand(i) for i in items] == demo_items, node


def test_deterministic_per_seed_without_files(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    flight = fast_time.load_flight('section4')
    a = fast_time.fly(flight, duration=10.0)
    b = fast_time.fly(flight, duration=10.0)
    c = fast_time.fly(flight, duration=10.0, seed=2)
    assert len(a.t) == 101 and a.t[-1] == pytest.approx(10.0)
    assert np.array_equal(a.truth, b.truth) and np.array_equal(a.estimate, b.estimate)
    assert np.array_equal(a.command, b.command)
    assert not np.array_equal(a.truth, c.truth)
    assert a.lost is None and not a.done and a.legs == []
    assert [m for _, m in a.modes] == ['off', 'feedback']          # the LQR from 5 s
    assert list(tmp_path.iterdir()) == []                           # no file I/O


def test_fast_time_needs_no_rclpy():
    """The configs, the parameter files, the lockstep classes, the writer and fast time are
    ROS-free (a Dask worker imports them without a ROS context)."""
    code = ('import sys; from glider_sim import fast_time; import glider_estimator.lockstep, '
            'glider_sim.lockstep; fast_time.fly(fast_time.load_flight("sawtooth"), '
            'duration=1.0); print(sorted(m for m in sys.modules '
            'if m.split(".")[0] in ("rclpy", "rosidl_parser")))')
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0 and result.stdout.strip() == '[]', result.stderr


def test_bad_flight_parameters_raise_naming_the_key():
    from glider_ros.config import ConfigError
    with pytest.raises(ConfigError, match='lqr.R'):
        fast_time.load_flight('section4', overrides=['controller:lqr.R:=[1.0]'])
    with pytest.raises(ConfigError, match='node:key:=value'):
        fast_time.load_flight('section4', overrides=['lqr.R:=[1.0]'])
    with pytest.raises(ConfigError, match='no mission node'):
        fast_time.load_flight('section4', overrides=['mission:plan.yos:=1'])


def test_a_bad_flight_parameter_names_its_node_and_a_refused_vehicle_no_fallback(tmp_path):
    """Strict, as ``fly`` loads: the error names the node whose parameter it is (an unknown
    ``bogus`` was not said to be the observer's), and a vehicle file that cannot be read
    is an error without the "simulating ROGUE" of a node's fallback (``fly`` exits 2)."""
    from glider_ros.config import ConfigError
    with pytest.raises(ConfigError, match=r"^observer: unknown parameter 'bogus'$"):
        fast_time.load_flight('section4', overrides=['observer:bogus:=1'])
    bad = tmp_path / 'bad.yaml'
    bad.write_bytes(b'name: \xff\xfe\n')
    with pytest.raises(ConfigError) as exc:
        fast_time.load_flight('section4', overrides=[f'simulator:vehicle_file:={bad}'])
    assert str(exc.value).startswith(f'simulator: vehicle_file: vehicle file {bad} is not '
                                     'UTF-8 text'), exc.value
    assert 'ROGUE' not in str(exc.value)


def _cli(*args, env=None):
    return subprocess.run([sys.executable, '-m', 'glider_sim', *args], capture_output=True,
                          text=True, timeout=300, env=env)


def test_cli_writes_the_outputs_and_a_bag(tmp_path):
    from glider_bag.reader import BagReader
    out = tmp_path / 'run'
    result = _cli('fly', '--duration', '10', '--bag', '--out', str(out))
    assert result.returncode == 0, result.stderr
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['t_end'] == pytest.approx(10.0) and summary['complete'] is True
    rows = read_csv_rows(out / 'trajectory.csv')
    assert len(rows) == 101
    flight = fast_time.fly(fast_time.load_flight('section4'), duration=10.0)
    assert [float(v) for v in rows[-1][1:12]] == flight.truth[-1].tolist()
    bag, = out.glob('*.mcap')
    info = BagReader(bag).scan()
    assert info.finished and not info.problems
    counts = {name: t.count for name, t in info.topics.items()}
    for topic in ('/clock', '/glider/sensors/pitch', '/glider/sensors/depth',
                  '/glider/lockstep/step', '/glider/truth/state', '/glider/estimate/state',
                  '/glider/estimate/velocity', '/glider/estimate/odometry',
                  '/glider/control/command'):
        assert counts[topic] == 101, topic
    assert counts['/glider/sensors/position_fix'] >= 1       # it starts at the surface


@pytest.mark.parametrize('how, status', [('SIGINT', 130), ('SIGTERM', 143)])
def test_an_interrupted_cli_flight_writes_what_was_flown_in_one_line(
        tmp_path, monkeypatch, capsys, how, status):
    """Ctrl-C (or SIGTERM, what a batch system sends) in ``fly`` printed a traceback and
    left trajectory.csv with its header only and no summary.json (the rows were written
    after the flight), SIGTERM nothing at all. It says so in one line, exits 130 (143), and
    the outputs hold the flight up to then."""
    import os
    import signal

    from glider_sim import cli
    from glider_sim.core import SimulatorCore
    advance = SimulatorCore.advance

    def interrupted(self):                      # the interrupt comes at step 30
        if self.k == 30:
            if how == 'SIGINT':
                raise KeyboardInterrupt
            os.kill(os.getpid(), signal.SIGTERM)
        return advance(self)
    monkeypatch.setattr(SimulatorCore, 'advance', interrupted)
    out = tmp_path / 'run'
    assert cli.main(['fly', '--duration', '10', '--out', str(out)]) == status
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and err.startswith('python -m glider_sim: interrupted'), err
    assert ('(SIGTERM)' in err) == (how == 'SIGTERM') and 'holds the flight up to then' in err
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['interrupted'] is True and summary['complete'] is True
    rows = read_csv_rows(out / 'trajectory.csv')
    assert len(rows) == summary['rows'] == 31          # steps 0 to 30: up to the interrupt
    monkeypatch.setattr(SimulatorCore, 'advance', advance)
    flight = fast_time.fly(fast_time.load_flight('section4'), duration=10.0)
    assert [[float(v) for v in r[1:12]] for r in rows] == flight.truth[:len(rows)].tolist()


@pytest.mark.parametrize('args, message', [
    (['fly', '--out', '{out}', '-p', 'observer:model:=magic'], "model='magic'"),
    (['fly', '--out', '{out}', '--params-file', '/no/such.yaml'], 'no such file'),
    (['fly', '--out', '{out}', '--duration', '-1'], '--duration must be > 0'),
    (['fly', '--out', '{out}', '--mission', 'loop'], 'invalid choice'),
    (['fly', '--out', '{out}', '--duration', '1e300'], '--duration must be at most 86400 s'),
    (['fly', '--out', '{out}', '--duration', '1e9'], '--duration must be at most 86400 s'),
    (['fly', '--out', '{out}', '--duration', '1', '--after', 'nan'],
     '--after must be >= 0 and at most 86400 s (got nan)'),
    (['fly', '--out', '{out}', '--duration', '1', '--after', '-5'], '--after must be >= 0'),
    (['fly', '--out', '{out}', '--duration', '1', '--after', '1e300'], '--after must be >= 0'),
    (['fly', '--out', '{out}', '--duration', '1', '--seed', '-1'], '--seed must be >= 0'),
    (['fly', '--out', '{file}/run', '--duration', '1'],
     '--out {file}/run: cannot create it (Not a directory)'),
])
def test_cli_errors_are_one_line_and_status_2(tmp_path, args, message):
    (tmp_path / 'file').write_text('')
    message = message.replace('{file}', str(tmp_path / 'file'))
    result = _cli(*[a.replace('{out}', str(tmp_path / 'o')).replace('{file}', str(
        tmp_path / 'file')) for a in args])
    assert result.returncode == 2 and result.stderr.count('\n') == 1, result.stderr
    assert message in result.stderr and result.stderr.startswith('python -m glider_sim: ')


def assert_same_trajectory(graph_csv, fast_csv, what):
    """Every row equal bit for bit (the values are reprs of the floats), except that the
    graph's last row may lack its estimate and command: the monitor is stopped when the
    simulator ends, before they may have arrived."""
    graph, fast = read_csv_rows(graph_csv), read_csv_rows(fast_csv)
    assert len(graph) == len(fast), (what, len(graph), len(fast))
    for k, (g, f) in enumerate(zip(graph, fast)):
        if g != f and k == len(graph) - 1 and set(g[EST_CMD_COV][11:14]) == {'nan'}:
            g, f = g[:12], f[:12]
        assert g == f, (what, k, [(j, a, b) for j, (a, b) in enumerate(zip(g, f))
                                  if a != b][:3])
    return len(graph)


def test_the_sawtooth_mission_equals_the_graph_bit_for_bit(sawtooth_flight, tmp_path):
    """The demo's sawtooth (2 yos to 20 m) through real processes with the launcher (the
    session's flight, also read by test_mission.py), and in fast time with the same seed
    and files: the same trajectory (transitions, the mission's glide paths, the GPS fixes at
    the surfaces, and the float after "mission complete" until the launch stopped it)."""
    code, logs, graph, plan = sawtooth_flight
    assert code == 0 and 'mission complete: 2 yos' in logs['mission']
    t_end = float(read_csv_rows(graph / 'trajectory.csv')[-1][0])
    flight = fast_time.load_flight('sawtooth', overrides=[f'mission:plan_file:={plan}'])
    run = fast_time.fly(flight, duration=t_end, after=t_end, out_dir=tmp_path / 'fast')
    assert [(n, y) for _, n, y in run.legs] == [
        ('dive', 1), ('climb', 1), ('dive', 2), ('climb', 2), ('surface', 2), ('done', 2)]
    n = assert_same_trajectory(graph / 'trajectory.csv', tmp_path / 'fast' / 'trajectory.csv',
                               'sawtooth')
    print(f'{n} rows equal, {run.legs}')


def test_the_states_the_controller_refuses_get_the_safe_command_as_in_the_graph(
        launch, tmp_path):
    """Slow sensors (pitch and depth at 2 Hz, the moving mass at 1 Hz, the ballast at
    0.5 Hz: most steps ask for nothing) and an observer that cannot keep up: its estimate
    leaves the vehicle's speed range, and the controller node answers each such state with
    the safe command (u = 0). Fast time flew on those states (u1 = 5 N where the graph
    had 0 at t = 9 s); it refuses them too, and the 30 s equal the graph's bit for bit."""
    from test_graph import run_demo
    rates = ['sensors.pitch.rate:=2.0', 'sensors.moving_mass.rate:=1.0',
             'sensors.ballast.rate:=0.5', 'sensors.depth.rate:=2.0']
    out = tmp_path / 'graph'
    _, code = run_demo(launch, out, duration=30.0, extra=[a for r in rates for a in ('-p', r)])
    assert code == 0
    run = fast_time.fly(fast_time.load_flight(
        'section4', overrides=[f'simulator:{r}' for r in rates]), duration=30.0,
        out_dir=tmp_path / 'fast')
    assert assert_same_trajectory(out / 'trajectory.csv', tmp_path / 'fast' / 'trajectory.csv',
                                  'slow sensors') == 301
    refused = run.rejected['controller state']
    assert refused > 0 and np.sum(np.all(run.command == 0.0, axis=1)) >= refused


def test_an_unhealthy_estimate_is_reset_as_the_node_does_and_the_flight_goes_on(monkeypatch):
    """At 60 s the filter's estimate goes bad (the moving mass 1 m off the centre, and sure
    of it: finite, far beyond its travel). Fast time checks the step's estimate before the
    controller takes it, as the observer node does (GuardedFilter): it is reset to the last
    healthy one, counted, and the LQR flies on to the same glide. (Fast time used to hand
    such an estimate on, or end the run as lost.)"""
    from glider_dynamics.model import IX
    from glider_estimator.config import ObserverConfig
    flight = fast_time.load_flight('section4')
    base = fast_time.fly(flight)
    at = 60 * 1_000_000_000
    real = ObserverConfig.build_guarded

    def spoiled(self, *args, **kwargs):
        guarded = real(self, *args, **kwargs)
        core, update = guarded.core, guarded.core.update

        def update_then_spoil(t_ns, sensor, z, R):
            update(t_ns, sensor, z, R)
            if t_ns == at:
                x = core.x
                x[IX['rp1']] = 1.0
                core.restore(t_ns, x, np.eye(11) * 1e-8)
        core.update = update_then_spoil
        return guarded
    monkeypatch.setattr(ObserverConfig, 'build_guarded', spoiled)
    run = fast_time.fly(flight)
    assert base.resets == 0 and run.resets == 1 and run.lost is None
    k = int(np.searchsorted(run.t, 60.0))
    published = np.flatnonzero(np.isfinite(base.estimate[:k, 0]))
    assert np.array_equal(run.estimate[:k], base.estimate[:k], equal_nan=True)
    assert np.array_equal(run.estimate[k], base.estimate[published[-1]])    # the last healthy
    assert np.isfinite(run.estimate[np.isfinite(run.estimate[:, 0])]).all()
    glide = [np.degrees(np.arctan2(-r.truth[-1, IX['z']] + r.truth[-2, IX['z']],
                                   r.truth[-1, IX['x']] - r.truth[-2, IX['x']]))
             for r in (base, run)]
    print(f'final true glide: {glide[0]:.3f} deg unperturbed, {glide[1]:.3f} deg after the '
          'reset')
    assert abs(glide[1] - glide[0]) < 0.1


def test_a_measurement_the_filter_cannot_fuse_is_rejected_as_the_node_does(monkeypatch):
    """At 10 s the filter raises on the first measurement of the step (as a math domain
    error would) and its estimate stays sound: the measurement is rejected and counted, the
    step's estimate is counted as missing one (the node publishes it at once too:
    test_observer_node), no reset, and the flight goes on."""
    from glider_estimator.config import ObserverConfig
    at = 10 * 1_000_000_000
    real = ObserverConfig.build_guarded

    def failing_once(self, *args, **kwargs):
        guarded = real(self, *args, **kwargs)
        core, update = guarded.core, guarded.core.update
        failed = []

        def update_or_fail(t_ns, sensor, z, R):
            if t_ns == at and not failed:
                failed.append(sensor)
                raise ValueError('math domain error')
            update(t_ns, sensor, z, R)
        core.update = update_or_fail
        return guarded
    monkeypatch.setattr(ObserverConfig, 'build_guarded', failing_once)
    run = fast_time.fly(fast_time.load_flight('section4'), duration=20.0)
    assert run.rejected == {'measurement': 1, 'missing measurement': 1}
    assert run.resets == 0 and run.lost is None and run.t[-1] == pytest.approx(20.0)
    assert np.isfinite(run.estimate[np.isfinite(run.estimate[:, 0])]).all()


def _spoiling(monkeypatch, spoil):
    """Fly with ``spoil(t_ns, name, values) -> values`` applied to each sensor sample (after
    it is drawn: the noise stream is unchanged)."""
    from glider_sim.config import SimulatorConfig
    real = SimulatorConfig.build

    def build(self, *args, **kwargs):
        sim = real(self, *args, **kwargs)
        sample = sim.sample

        def spoiled(name):
            values, variances = sample(name)
            return spoil(sim.t_ns, name, values), variances
        sim.sample = spoiled
        return sim
    monkeypatch.setattr(SimulatorConfig, 'build', build)


def test_a_measurement_out_of_its_range_is_refused_before_the_filter_as_the_node_does(
        monkeypatch):
    """At 10 s the pitch reads 10 rad: the observer node's input checks reject it as out of
    range, before the filter, and its step counts it as missing (StepGate.refused). Fast
    time does the same: the estimate is the one of a flight whose filter refused that
    pitch itself, and only the kind of the rejection differs."""
    from glider_estimator.config import ObserverConfig
    at = 10 * 1_000_000_000
    flight = fast_time.load_flight('section4')
    _spoiling(monkeypatch, lambda t, name, v: [10.0] if (t, name) == (at, 'pitch') else v)
    checked = fast_time.fly(flight, duration=20.0)
    monkeypatch.undo()
    real = ObserverConfig.build_guarded

    def refusing(self, *args, **kwargs):
        guarded = real(self, *args, **kwargs)
        core, update = guarded.core, guarded.core.update

        def update_or_fail(t_ns, sensor, z, R):
            if (t_ns, sensor) == (at, 'pitch'):
                raise ValueError('math domain error')
            update(t_ns, sensor, z, R)
        core.update = update_or_fail
        return guarded
    monkeypatch.setattr(ObserverConfig, 'build_guarded', refusing)
    refused = fast_time.fly(flight, duration=20.0)
    assert checked.rejected == {'out of range': 1, 'missing measurement': 1}
    assert refused.rejected == {'measurement': 1, 'missing measurement': 1}
    assert checked.resets == refused.resets == 0
    assert np.array_equal(checked.estimate, refused.estimate, equal_nan=True)
    assert np.array_equal(checked.truth, refused.truth)


def test_a_depth_out_of_range_is_refused_by_the_mission_too(monkeypatch, tmp_path):
    """A depth of 10 km at 30 s: the observer and the mission node each reject it (their
    input checks), so the mission does not take it for the bottom of its dive: its legs
    are those of the unspoiled flight."""
    monkeypatch.chdir(tmp_path)
    at = 30 * 1_000_000_000
    flight = fast_time.load_flight('sawtooth')
    base = fast_time.fly(flight, duration=300.0)
    _spoiling(monkeypatch, lambda t, name, v: [1e4] if (t, name) == (at, 'depth') else v)
    run = fast_time.fly(flight, duration=300.0)
    assert run.rejected == {**base.rejected, 'out of range': 1, 'mission out of range': 1,
                            'missing measurement': 1}
    assert len(base.legs) >= 2 and run.legs == base.legs


def test_a_vehicle_that_loops_keeps_its_pitch_measured():
    """The section IV LQR on the observer's estimate from a 50 deg dive at 0.2 m/s to the
    30 deg dive (a region of attraction run): the vehicle pitches through -235 deg, one
    loop, and settles on the dive. The pitch sensor reads the angle wrapped to +-pi and the
    filter fuses its innovation wrapped, so the observer refuses none of it (it refused
    every reading past +-1.2 pi when the sensor read the unwrapped angle), and with no range
    on the estimate's pitch the estimate goes round with the vehicle: at the end it is the
    unwrapped truth, not whole turns from it."""
    from glider_dynamics import IX
    over = ['simulator:initial.glide_angle:=-50.0', 'simulator:initial.speed:=0.2',
            'simulator:initial.ballast:=.nan', 'controller:glide_path.angle:=-30.0',
            'observer:glide_path.angle:=-30.0', 'simulator:lockstep.feedback:=estimate',
            'controller:feedback:=estimate', 'controller:enable_time:=0.0']
    run = fast_time.fly(fast_time.load_flight('section4', overrides=over), seed=1,
                        duration=200.0)
    truth, est = run.truth[:, IX['theta']], run.estimate[:, IX['theta']]
    assert truth.min() < -1.2 * np.pi                       # past the measured range
    assert 'out of range' not in run.rejected and 'missing measurement' not in run.rejected
    assert abs(est[-1] - truth[-1]) < 1e-3                  # the same turn, 1 mrad
    glide = np.degrees(truth - np.arctan2(run.truth[:, IX['v3']], run.truth[:, IX['v1']]))
    assert abs(glide[-1] + 30.0) < 1.0                      # on the dive


def test_a_flight_without_a_row_has_a_real_time_factor_of_0():
    """A flight lost at its first step (the observer refused its first sample) has no row:
    its real-time factor raised IndexError (and so did fly's summary line)."""
    import dataclasses

    import numpy as np
    result = fast_time.fly(fast_time.load_flight('section4'), duration=1.0)
    assert result.real_time_factor > 0.0
    empty = dataclasses.replace(result, t=np.zeros(0), truth=result.truth[:0])
    assert empty.real_time_factor == 0.0
