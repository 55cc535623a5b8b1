"""Input validation at one boundary (glider_ros.validation), without rclpy: the vehicle's
physical bounds, the stamp window, duplicates, frames, and the one glide-path validator of
the observer and the controller, against independent answers (the vehicle file's numbers,
steady_glide, condition (41))."""

import math

import numpy as np
import pytest

from glider_dynamics import IX, rogue, steady_glide
from glider_dynamics.vehicle import Envelope, Vehicle, VehicleParameterError
from glider_ros.validation import (
    BEFORE_CLOCK, ClockWait, DuplicateStamps, InputGuard, InputLimits, RejectedInput,
    StampWindow, glide_path_equilibrium, numeric)

NS = 1_000_000_000
PITCH, DEPTH, MM = ('theta',), ('z',), ('rp1', 'rp3')


@pytest.fixture(scope='module')
def limits():
    return InputLimits.for_vehicle(rogue())


def test_the_ranges_come_from_the_vehicle_file_widened_by_the_margin():
    vehicle = rogue()
    lim = InputLimits.for_vehicle(vehicle, margin=0.1)
    assert vehicle.envelope == Envelope(depth_max=6000.0, speed_max=1.0)   # rogue.yaml
    assert lim.ranges['z'] == pytest.approx((-600.0, 6600.0))
    assert lim.ranges['rp1'] == pytest.approx((-0.12, 0.12))               # [-0.1, 0.1]
    assert lim.ranges['rp3'] == pytest.approx((-0.008, 0.088))             # [0, 0.08]
    assert lim.ranges['mb'] == pytest.approx((-0.2, 2.2))                  # [0, 2]
    assert lim.speed_max == 1.0
    assert InputLimits.for_vehicle(vehicle, margin=0.0).ranges['z'] == (0.0, 6000.0)


def test_a_vehicle_file_without_an_envelope_gets_the_defaults_and_a_bad_one_names_the_key():
    data = rogue().to_mapping()
    del data['envelope']
    assert Vehicle.from_mapping(data).envelope == Envelope(11000.0, 3.0)
    data['envelope'] = {'depth_max': -1.0}
    with pytest.raises(VehicleParameterError, match='envelope.depth_max must be > 0'):
        Vehicle.from_mapping(data)
    data['envelope'] = {'depth': 10.0}
    with pytest.raises(VehicleParameterError, match='unknown vehicle key envelope.depth'):
        Vehicle.from_mapping(data)


@pytest.mark.parametrize('sensor, names, frame, values, variances, kind, text', [
    ('depth', DEPTH, 'map_ned', [1e300], [1e-4], 'out of range', 'z=1e+300 outside'),
    ('depth', DEPTH, 'map_ned', [-700.0], [1e-4], 'out of range', 'z=-700'),
    ('moving_mass', MM, 'base_link_frd', [0.0, 1e300], [1e-6, 1e-6], 'out of range',
     'rp3=1e+300'),
    ('pitch', PITCH, 'base_link_frd', [4.0], [1e-6], 'out of range', 'theta=4'),
    ('pitch', PITCH, 'base_link_frd', [math.nan], [1e-6], 'measurement', 'not finite'),
    ('pitch', PITCH, 'base_link_frd', [0.1], [0.0], 'measurement', 'variance must be'),
    ('pitch', PITCH, 'base_link_frd', [0.1], [math.inf], 'measurement', 'variance must be'),
    ('pitch', PITCH, 'base_link', [0.1], [1e-6], 'frame', "frame 'base_link', expected "
     "'base_link_frd'"),
    ('depth', DEPTH, 'base_link_frd', [10.0], [1e-4], 'frame', "expected 'map_ned'"),
])
def test_bad_measurements_are_rejected_naming_the_check(limits, sensor, names, frame, values,
                                                        variances, kind, text):
    bad = limits.measurement(sensor, names, frame, values, variances)
    assert bad is not None and bad.kind == kind and text in bad.message, bad
    assert not bad.ignore


def test_good_measurements_pass_including_noise_beyond_the_travel(limits):
    assert limits.measurement('depth', DEPTH, 'map_ned', [3000.0], [1e-4]) is None
    assert limits.measurement('depth', DEPTH, 'map_ned', [-0.05], [1e-4]) is None   # noise
    assert limits.measurement('moving_mass', MM, 'base_link_frd', [0.1005, 0.0], [1e-6] * 2) \
        is None
    # A sensor the planar ranges do not know (the 3-D heading) is only checked to be finite.
    assert limits.measurement('heading', ('heading',), 'base_link_frd', [12.0], [1e-4]) is None


def test_the_one_pass_check_decides_as_the_itemised_checks(limits):
    """InputLimits.measurement passes a good message in one pass (``_measurement_ok``) and
    names a bad one with the itemised checks: on 2000 messages, spoiled at random (values
    beyond the ranges, non-finite values or variances, zero or negative variances, the
    wrong frame), both decide alike."""
    itemised = InputLimits.for_vehicle(rogue())
    object.__setattr__(itemised, '_measurement_ok', lambda *args: False)
    rng = np.random.default_rng(3)
    cases = [('pitch', PITCH, 0.5), ('depth', DEPTH, 3000.0), ('moving_mass', MM, 0.05),
             ('heading', ('heading',), 1.0), ('ballast', ('mb',), 1.0)]
    spoils = [lambda v, s: (v * 50.0, s), lambda v, s: (v + 1e3, s),
              lambda v, s: (math.nan, s), lambda v, s: (math.inf, s),
              lambda v, s: (v, 0.0), lambda v, s: (v, -s), lambda v, s: (v, math.nan),
              lambda v, s: (v, math.inf), lambda v, s: (v * 1.1, s * 1e4)]
    verdicts = {True: 0, False: 0}
    for _ in range(2000):
        sensor, names, scale = cases[rng.integers(len(cases))]
        values = list(scale * rng.uniform(-1.2, 1.2, len(names)))
        variances = list(10.0 ** rng.uniform(-8, -2, len(names)))
        for k in range(len(names)):
            if rng.random() < 0.3:
                spoil = spoils[rng.integers(len(spoils))]
                values[k], variances[k] = spoil(values[k], variances[k])
        frame = limits.sensor_frame(sensor) if rng.random() < 0.9 else 'base_link'
        fast = limits.measurement(sensor, names, frame, values, variances)
        slow = itemised.measurement(sensor, names, frame, values, variances)
        assert (fast is None) == (slow is None), (sensor, frame, values, variances, slow)
        verdicts[fast is None] += 1
    assert min(verdicts.values()) > 400            # both verdicts well represented


def test_a_narrow_travel_is_widened_by_five_sigma_of_the_measurement_and_the_estimate():
    """The 3-D Slocum's r_p3 travels 2 mm (margin 0.2 mm) and its sensor's noise is 1 mm:
    the 3-D graph rejected a sample in five as out of range and waited 2 s for it each
    time (10x real time, and not the fast-time flight). 5 sigma of the message's own
    noise, or of the estimate's covariance, is allowed beyond the range; more is not."""
    from glider_dynamics import shipped_vehicle
    from glider_estimator.health import EstimatorHealth
    slocum = InputLimits.for_vehicle(shipped_vehicle('slocum'))
    lo, hi = slocum.ranges['rp3']
    sigma = 1e-3
    assert slocum.measurement('moving_mass', MM, 'base_link_frd', [0.0, lo - 4.9 * sigma],
                              [1e-6, sigma ** 2]) is None
    bad = slocum.measurement('moving_mass', MM, 'base_link_frd', [0.0, lo - 5.1 * sigma],
                             [1e-6, sigma ** 2])
    assert bad.kind == 'out of range' and '(+- 5 sigma)' in bad.message
    eq = steady_glide(shipped_vehicle('slocum'), -math.radians(26.0), speed=0.35)
    x = eq.state()
    x[IX['rp3']] = hi + 3 * sigma
    P = np.eye(11) * 1e-8
    health = EstimatorHealth(slocum, P)
    assert 'rp3' in health.check(x, P)                  # a confident estimate beyond: bad
    assert 'rp3' in slocum.state('map_ned', x, P).message      # the controller's check
    P[IX['rp3'], IX['rp3']] = sigma ** 2
    assert health.check(x, P) is None                   # 3 sigma of its own covariance
    assert slocum.state('map_ned', x, P) is None


def test_a_state_is_checked_for_frame_ranges_and_speed(limits):
    eq = steady_glide(rogue(), -math.pi / 6, speed=0.3)
    s = eq.state(x=5.0, z=20.0)
    assert limits.state('map_ned', s) is None
    assert limits.state('base_link_frd', s).kind == 'frame'
    fast = s.copy()
    fast[4] = 5.0                                           # v1 = 5 m/s > 1.1 m/s
    assert 'speed' in limits.state('map_ned', fast).message
    deep = s.copy()
    deep[1] = 1e300
    assert 'z=1e+300' in limits.state('map_ned', deep).message
    nan = s.copy()
    nan[2] = math.nan
    assert 'non-finite' in limits.state('map_ned', nan).message
    P = np.eye(11) * 1e-6
    assert limits.state('map_ned', s, P) is None
    P[IX['v1'], IX['v1']] = -1e-6                           # not a covariance: refused
    bad = limits.state('map_ned', s, P)
    assert bad.kind == 'state' and 'negative variances (v1=-1e-06)' in bad.message


def test_a_states_pitch_has_no_range_and_a_measured_one_is_wrapped(limits):
    """A vehicle that loops is in the attitude it had: the model's pitch is unwrapped, so a
    state (the controller's check) or an estimate (the observer's health) has no range on
    it; a pitch sensor reads it wrapped to +-pi, and a reading beyond the range is refused
    (the region of attraction's runs that loop: the observer refused their pitch)."""
    from glider_estimator.health import EstimatorHealth
    eq = steady_glide(rogue(), -math.pi / 6, speed=0.3)
    looped = eq.state(x=5.0, z=20.0)
    looped[IX['theta']] -= 4.0 * math.pi                      # two loops on
    P = np.eye(11) * 1e-6
    assert 'theta' in limits.ranges and 'theta' not in limits.state_ranges
    assert limits.state('map_ned', looped, P) is None
    assert EstimatorHealth(limits, P).check(looped, P) is None
    theta = float(looped[IX['theta']])
    bad = limits.measurement('pitch', PITCH, 'base_link_frd', [theta], [1e-6])
    assert bad.kind == 'out of range' and 'theta' in bad.message
    wrapped = math.remainder(theta, 2.0 * math.pi)
    assert wrapped == pytest.approx(eq.theta, abs=1e-12)     # the attitude of the glide
    assert limits.measurement('pitch', PITCH, 'base_link_frd', [wrapped], [1e-6]) is None
    beyond = looped.copy()
    beyond[IX['rp1']] = 1.0                                    # other states keep theirs
    assert 'rp1' in limits.state('map_ned', beyond, P).message
    assert 'rp1' in EstimatorHealth(limits, P).check(beyond, P)


def test_the_stamp_window_of_the_node_clock():
    w = StampWindow(max_future_ns=NS // 2, max_age_ns=5 * NS)
    now = 100 * NS
    assert w.check('pitch', now, now) is None
    assert w.check('pitch', now + NS // 2, now) is None     # the edge is inside
    for ahead in (NS, 3600 * NS):                           # 1 s and 1 h ahead
        bad = w.check('pitch', now + ahead, now)
        assert bad.kind == 'future stamp' and not bad.ignore
        assert f'{ahead / NS:.3f} s ahead of the clock' in bad.message
    assert w.start_ns == now
    # Older than the window and than the node's start: late-joiner history, ignored.
    history = w.check('pitch', now - 10 * NS, now)
    assert history.kind == 'history' and history.ignore
    # Older than the start but inside the window: history too (a restarted node's).
    assert w.check('pitch', now - NS, now).kind == 'history'
    # Older than the window but after the start: an old stamp, rejected.
    later = now + 60 * NS
    old = w.check('pitch', now + NS, later)
    assert old.kind == 'old stamp' and not old.ignore
    assert w.check('pitch', later - 4 * NS, later) is None
    # A node outside the lockstep loop (the mission) takes what is inside the window.
    lagging = StampWindow(NS // 2, 5 * NS, all_history=False)
    assert lagging.check('depth', now, now) is None
    assert lagging.check('depth', now - NS, now) is None
    assert lagging.check('depth', now - 10 * NS, now).kind == 'history'


def test_before_the_clock_runs_a_run_starts_at_zero_and_later_stamps_are_history():
    w = StampWindow(NS // 2, 5 * NS)
    assert w.check('pitch', 0, 0) is None                   # a run's first step
    assert w.check('pitch', NS // 10, 0) is None
    bad = w.check('pitch', 5000 * NS, 0)                    # a restarted node's history
    assert bad.kind == 'before clock' and bad.ignore
    assert w.start_ns is None


def test_a_node_that_took_the_first_step_before_its_clock_ran_is_no_late_joiner():
    """The observer fused the sensors of t = 0 (its /clock not heard yet: a clock of 0 does
    not run) and heard /clock = 0.1 s before the command answering t = 0: that command is
    the run's, not history (seen once in a loaded graph run: 'missing command' at 0 s)."""
    w = StampWindow(NS // 2, 5 * NS)
    assert w.check('pitch', 0, 0) is None
    assert w.check('command', 0, NS // 10) is None and w.start_ns == 0
    # A restarted node whose clock runs at once still ignores what came before it,
    late = StampWindow(NS // 2, 5 * NS)
    assert late.check('command', 0, NS // 10).kind == 'history'
    # and so does one that took the early history of a young run before its clock ran.
    young = StampWindow(NS // 2, 5 * NS)
    assert young.check('pitch', 0, 0) is None
    assert young.check('pitch', 26 * NS, 30 * NS).kind == 'history' and young.start_ns == 30 * NS


def test_a_zero_bound_turns_its_side_of_the_window_off():
    w = StampWindow(0, 0, all_history=False)
    assert w.check('x', 10 ** 18, NS) is None and w.check('x', 0, 10 ** 18) is None
    # History (older than the node's start) is its own check.
    assert StampWindow(0, 0).check('x', 10 ** 18, NS) is None


def test_a_duplicate_stamp_is_rejected_and_the_first_kept():
    d = DuplicateStamps()
    assert d.check('pitch', 5) is None
    d.taken('pitch', 5)
    bad = d.check('pitch', 5)
    assert bad.kind == 'duplicate' and 'the first one is kept' in bad.message
    assert d.check('depth', 5) is None and d.check('pitch', 6) is None
    d.forget()
    assert d.check('pitch', 5) is None
    # The same message again (a lockstep step asked again) is a repeat: ignored, no error.
    d.taken('pitch', 7, ((0.1,), (1e-6,)))
    again = d.check('pitch', 7, ((0.1,), (1e-6,)))
    assert again.kind == 'repeat' and again.ignore
    assert d.check('pitch', 7, ((0.2,), (1e-6,))).kind == 'duplicate'


def test_inputs_before_the_clock_are_held_and_given_back_in_order():
    w = StampWindow(NS // 2, 0)
    wait = ClockWait(depth=2)
    calls = []
    early = w.check('state', NS // 10, 0)
    assert early is None and wait.keep(early, calls.append, 'a') is None and len(wait) == 0
    for name, t in (('b', 6 * NS // 10), ('c', 7 * NS // 10), ('d', 8 * NS // 10)):
        bad = w.check('state', t, 0)
        assert wait.keep(bad, calls.append, name) is bad and bad.kind == BEFORE_CLOCK
    assert len(wait) == 2                               # the newest two
    for callback, args in wait.release():
        callback(*args)
    assert calls == ['c', 'd'] and len(wait) == 0 and wait.release() == []
    # Judged again once the clock runs at their step: inside the window.
    assert w.check('state', 8 * NS // 10, 8 * NS // 10) is None


def test_the_guard_judges_one_message_per_sensor_and_stamp(limits):
    """The first message of a sensor's stamp is judged, taken or refused for what it holds;
    the same one again is a repeat; another good one a duplicate and another bad one
    refused (the first is kept either way). Only the first is ``arrived`` (its step waits
    for it no longer), so a lockstep step counts one message per sensor; a stamp outside
    the window is not judged."""
    g = InputGuard(limits)
    now = 10 * NS
    ok = ('pitch', PITCH, 'base_link_frd', now)
    assert g.measurement(*ok, [0.1], [1e-6], now) is None
    assert g.measurement(*ok, [0.2], [1e-6], now).kind == 'duplicate'
    assert g.measurement(*ok, [0.1], [1e-6], now).kind == 'repeat'
    assert not g.measurement(*ok, [10.0], [1e-6], now).arrived     # out of range, second
    # A refused message is judged too: a second one with its stamp is a duplicate when it
    # is good, refused when it is not, and neither counts for the step again.
    t = now + NS // 10
    bad = g.measurement('pitch', PITCH, 'base_link', t, [0.1], [1e-6], now)
    assert bad.kind == 'frame' and bad.arrived
    for values, kind in (([0.1], 'duplicate'), ([10.0], 'out of range')):
        again = g.measurement('pitch', PITCH, 'base_link_frd', t, values, [1e-6], now)
        assert again.kind == kind and not again.arrived
    # Outside the window a stamp is not judged: the same message again is as old again.
    old = ('pitch', PITCH, 'base_link_frd', 0, [0.1], [1e-6], now)
    assert g.measurement(*old).kind == 'history' and g.measurement(*old).kind == 'history'
    assert g.stamped('command', 'base_link_frd', 'base_link_frd', now + NS, now).kind == \
        'future stamp'
    assert g.stamped('fix', 'map_ned', 'map_ned', now, now, source='fix') is None
    assert g.stamped('fix', 'map_ned', 'map_ned', now, now, source='fix').kind == 'duplicate'


def test_a_refused_message_sent_again_is_a_repeat_not_a_second_rejection(limits):
    """A step asked again after a stall sends its sensor messages again: one refused for its
    content the first time (out of range, wrong frame, not finite: the observer and the
    mission give the guard non-finite values too) is then the same message again, ignored
    as a repeat, so ``rejected.<kind>`` counts it once."""
    g = InputGuard(limits)
    now = 10 * NS
    for values, kind in (([10.0], 'out of range'), ([math.nan], 'measurement')):
        bad = ('pitch', PITCH, 'base_link_frd', now, values, [1e-6], now)
        assert g.measurement(*bad).kind == kind
        again = g.measurement(*bad)
        assert again.kind == 'repeat' and again.ignore and 'refused' in again.message
        now += NS // 10
    wrong = ('pitch', PITCH, 'base_link', now, [0.1], [1e-6], now)
    assert g.measurement(*wrong).kind == 'frame'
    assert g.measurement(*wrong).kind == 'repeat'
    # A refused message of one sensor says nothing about another's, even with the same
    # stamp, frame and values: that one is judged on its own.
    assert g.measurement('ballast', ('mb',), 'base_link', now, [0.1], [1e-6], now).kind == \
        'frame'
    # Non-finite values are judged before the stamp (as a command's content is): a NaN
    # pitch with an unset stamp is a bad measurement (not one its step waits for), where a
    # good one is history.
    nan = g.measurement('pitch', PITCH, 'base_link_frd', 0, [math.nan], [1e-6], now)
    assert nan.kind == 'measurement' and nan.message == 'pitch: non-finite value [nan]'
    assert not nan.arrived
    assert g.measurement('depth', ('z',), 'map_ned', 0, [1.0], [1e-4], now).kind == 'history'
    # A standard message that cannot be read: its stamp is judged as a refused one's.
    unread = g.unreadable('depth', 'pressure', 'fluid_pressure nan', now, now)
    assert unread.kind == 'pressure' and unread.arrived
    assert g.unreadable('depth', 'pressure', 'fluid_pressure nan', now, now).kind == 'repeat'
    assert g.measurement('depth', ('z',), 'map_ned', now, [1.0], [1e-4], now).kind == \
        'duplicate'
    assert not g.unreadable('depth', 'pressure', 'no', now + 3600 * NS, now).arrived


@pytest.mark.parametrize('xi_deg, v, rp3, text', [
    (-30.0, 1e300, None, 'speed 1e+300 m/s outside (0, 1]'),
    (-30.0, 0.0, None, 'speed 0 m/s outside'),
    (-30.0, 0.3, 1e300, 'rp3 1e+300 m outside the travel [0.0, 0.08]'),
    (-30.0, math.inf, None, 'non-finite'),
    (-90.0, 0.3, None, 'strictly between -90 and 90'),
    (-5.0, 0.3, 0.04, 'condition (41) fails'),
    (-30.0, 0.99, None, 'outside the actuator limits'),
])
def test_bad_glide_paths_are_rejected_by_the_one_validator(xi_deg, v, rp3, text):
    with pytest.raises(RejectedInput, match=re_escape(text)) as info:
        glide_path_equilibrium(rogue(), math.radians(xi_deg), v, rp3)
    assert info.value.kind == 'glide path'


def re_escape(text):
    import re
    return re.escape(text)


def test_a_good_glide_path_is_the_steady_glide():
    vehicle = rogue()
    eq = glide_path_equilibrium(vehicle, -math.pi / 6, 0.3, math.nan)
    assert eq == steady_glide(vehicle, -math.pi / 6, speed=0.3)
    assert eq.limit_violations(vehicle) == []


def test_the_unvalidated_path_of_the_issue_overflows_and_numeric_makes_it_a_rejection():
    # What the observer and controller nodes used to call on v_d = 1e300:
    with pytest.raises(OverflowError):
        steady_glide(rogue(), -math.pi / 6, speed=1e300)
    with pytest.raises(RejectedInput, match='OverflowError'):
        with numeric('glide path'):
            steady_glide(rogue(), -math.pi / 6, speed=1e300)
    with pytest.raises(RejectedInput, match='LinAlgError'):
        with numeric('filter'):
            np.linalg.inv(np.zeros((2, 2)))


def test_the_controller_and_observer_configs_reject_the_same_initial_paths():
    from glider_control.config import ControllerConfig
    from glider_estimator.config import ObserverConfig
    for params in ({'glide_path.speed': 1e300}, {'glide_path.rp3': 1e300},
                   {'glide_path.speed': 0.99}):
        c = ControllerConfig.from_parameters(params)
        o = ObserverConfig.from_parameters(params)
        assert len(c.problems) == 1 and len(o.problems) == 1, (params, c.problems, o.problems)
        assert c.glide_path == o.glide_path == (-math.pi / 6, 0.3, None)


def test_the_validation_parameters_reach_the_limits_through_the_configs():
    from glider_estimator.config import ObserverConfig
    cfg = ObserverConfig.from_parameters({'validation.max_future': 2.0,
                                          'validation.max_age': 0.0,
                                          'validation.margin': 0.0, 'world_frame': 'map'})
    assert cfg.limits.max_future_ns == 2 * NS and cfg.limits.max_age_ns == 0
    assert cfg.limits.ranges['z'] == (0.0, 6000.0) and cfg.limits.world_frame == 'map'
    bad = ObserverConfig.from_parameters({'validation.max_future': -1.0})
    assert bad.problems and bad.limits.max_future_ns == NS // 2


def test_non_utf8_vehicle_and_plan_files_are_one_clear_error(tmp_path):
    from glider_control.mission import MissionPlanError, YoPlan
    bad = tmp_path / 'latin1.yaml'
    bad.write_bytes('name: caf\xe9\n'.encode('latin-1'))
    with pytest.raises(VehicleParameterError, match='is not UTF-8 text'):
        Vehicle.from_yaml(bad)
    with pytest.raises(MissionPlanError, match='is not UTF-8 text'):
        YoPlan.from_yaml(bad, rogue())


def test_a_parameters_file_problem_is_named_missing_unreadable_not_utf8_or_malformed(tmp_path):
    from glider_ros.param_files import params_file_problem
    assert params_file_problem(str(tmp_path / 'no.yaml')).endswith('no.yaml not found')
    latin = tmp_path / 'latin1.yaml'
    latin.write_bytes(b'/**:\n  ros__parameters:\n    a: "caf\xe9"\n')
    assert 'is not UTF-8 text' in params_file_problem(str(latin))
    broken = tmp_path / 'broken.yaml'
    broken.write_text('/**:\n  ros__parameters:\n    period: [0.1\n')
    assert params_file_problem(str(broken)).startswith('malformed parameters file')
