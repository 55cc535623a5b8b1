"""The observer's health protocol, ROS-free (glider_estimator.health.GuardedFilter), as the
observer node and fast time run it: a measurement the filter cannot fuse is rejected and the
estimate checked, an unhealthy estimate is reset to the last healthy one it published (or,
before one, to the steady glide), and a measurement far newer than the estimate
re-initialises it."""

import math

import numpy as np
import pytest

from glider_dynamics.model import IX
from glider_estimator.config import ObserverConfig

NS = 1_000_000_000


@pytest.fixture
def guarded():
    events = []
    cfg = ObserverConfig.from_parameters({}, strict=True)
    g = cfg.build_guarded(on_reset=lambda *args: events.append(('reset', *args)),
                          on_reject=lambda *args: events.append(('reject', *args)))
    g.events = events
    g.prior = cfg.glide.state(x=cfg.x0)
    return g


def _depth(g, t_ns, z=None):
    z = g.core.x[IX['z']] if z is None else z
    return g.fuse(t_ns, 'depth', [z], [1e-4])


def _resets(g):
    return [e[1:] for e in g.events if e[0] == 'reset']


def test_a_healthy_estimate_is_the_filters_and_is_remembered(guarded):
    assert _depth(guarded, NS)
    x, P = guarded.estimate(NS)
    assert np.array_equal(x, guarded.core.x) and np.array_equal(P, guarded.core.P)
    assert guarded.health.last_good.t_ns == NS
    assert np.array_equal(guarded.health.last_good.x, x)
    assert guarded.health.resets == 0 and guarded.events == []


def test_a_late_measurement_is_rejected_and_changes_nothing(guarded):
    assert _depth(guarded, 2 * NS)
    x = guarded.core.x
    assert not _depth(guarded, NS)
    [(what, kind, message)] = guarded.events
    assert what == 'reject' and kind == 'late measurement' and 'older' in message
    assert np.array_equal(guarded.core.x, x) and guarded.health.resets == 0


def test_an_unhealthy_estimate_is_reset_to_the_last_healthy_one(guarded):
    """A moving mass 1 m off the centre, with a covariance sure of it, is finite but far
    beyond its travel: the estimate checked before it is published is reset to the one
    published before, with the initial covariance, counted and reported once."""
    _depth(guarded, NS)
    good, _ = guarded.estimate(NS)
    _depth(guarded, 2 * NS)
    bad = guarded.core.x
    bad[IX['rp1']] = 1.0
    guarded.core.restore(2 * NS, bad, np.eye(11) * 1e-8)       # and sure of it
    x, P = guarded.estimate(2 * NS)
    assert np.array_equal(x, good)
    assert np.array_equal(P, guarded.health.P0)
    assert guarded.health.resets == 1
    [(t_ns, problem, source, reinit)] = _resets(guarded)
    assert t_ns == 2 * NS and not reinit and 'rp1' in problem
    assert source == 'the last healthy estimate (t = 1.000 s)'
    assert guarded.health.last_good.t_ns == 2 * NS        # the reset estimate, published


def test_a_filter_that_fails_on_a_measurement_is_checked_and_reset(guarded, monkeypatch):
    """The filter raises (as a math domain error would) after its estimate went bad: the
    measurement is rejected naming the sensor, then the estimate is checked and reset at
    once; before any healthy estimate was published, to the steady glide of the glide
    path."""
    core = guarded.core

    def failing(t_ns, sensor, z, R):
        x = core.x
        x[IX['mb']] = -1e3                  # finite, far beyond the tank
        core.restore(t_ns, x, np.eye(11) * 1e-8)
        raise ValueError('math domain error')
    monkeypatch.setattr(core, 'update', failing)
    assert not _depth(guarded, NS, z=10.0)
    (what, kind, message), (then, *reset) = guarded.events      # rejected, then reset
    assert what == 'reject' and kind == 'measurement'
    assert message == 'depth: ValueError: math domain error'
    assert then == 'reset' and reset[2] == 'the steady glide'
    assert guarded.health.resets == 1
    assert np.array_equal(core.x, guarded.prior)


def test_a_filter_that_fails_but_stays_healthy_is_not_reset(guarded, monkeypatch):
    x = guarded.core.x

    def failing(t_ns, sensor, z, R):
        raise np.linalg.LinAlgError('singular matrix')
    monkeypatch.setattr(guarded.core, 'update', failing)
    assert not _depth(guarded, NS)
    [(what, kind, message)] = guarded.events
    assert what == 'reject' and kind == 'measurement'
    assert 'LinAlgError: singular matrix' in message
    assert guarded.health.resets == 0
    assert np.array_equal(guarded.core.x, x)


def test_a_prediction_that_fails_resets_the_filter_at_the_stamp(guarded, monkeypatch):
    """The prediction to a new stamp raises (the extended model held on an absurd mass hold
    divides by zero): the measurement is rejected as a ``prediction``, the filter is reset
    at its stamp (counted, reported) and goes on from there, for a measurement and for an
    estimate alike. Before, the filter stayed at its old time, healthy, and refused every
    later measurement the same way without a reset: nothing more was fused, and the
    estimates published under the new stamps were the old time's."""
    assert _depth(guarded, NS)
    guarded.estimate(NS)
    core = guarded.core
    predict = core._predict

    def failing(dt_ns, held):
        raise ZeroDivisionError('float division by zero')
    monkeypatch.setattr(core, '_predict', failing)
    assert not _depth(guarded, 2 * NS)
    [(what, kind, message), (then, *reset)] = guarded.events
    assert (what, kind, then) == ('reject', 'prediction', 'reset')
    assert message == 'prediction to 2.000 s: ZeroDivisionError: float division by zero'
    assert core.t_ns == 2 * NS and guarded.health.resets == 1
    x, _ = guarded.estimate(3 * NS)                 # every measurement of 3 s refused
    assert core.t_ns == 3 * NS and guarded.health.resets == 2
    assert np.isfinite(x).all()
    monkeypatch.setattr(core, '_predict', predict)
    assert _depth(guarded, 3 * NS)                  # the stamp reset to takes measurements
    assert _depth(guarded, 4 * NS) and core.t_ns == 4 * NS


@pytest.mark.filterwarnings('ignore::RuntimeWarning')      # numpy's overflows on the way
def test_an_absurd_mass_hold_does_not_wedge_the_extended_filter():
    """The extended model on a mass held 1e20 m away divides by zero in its prediction:
    each measurement is rejected and the filter reset at its stamp (counted), rather than
    left at the time before the hold refusing everything without a reset."""
    cfg = ObserverConfig.from_parameters({'model': 'extended'}, strict=True)
    rejected = []
    g = cfg.build_guarded(on_reject=lambda kind, message: rejected.append(kind))
    assert g.measurement(NS // 10, 'pitch', [-0.4], [1e-6])
    g.estimate(NS // 10)
    g.core.set_input(NS // 10, np.zeros(3), (1e20, 0.0))
    for k in range(2, 5):
        g.measurement(k * NS // 10, 'pitch', [-0.4], [1e-6])
        x, P = g.estimate(k * NS // 10)
        assert g.core.t_ns == k * NS // 10 and np.isfinite(x).all()
    assert g.health.resets == 3 and 'prediction' in rejected


@pytest.mark.parametrize('name, value', [
    ('navigation.heading_accel', 1e300), ('navigation.speed_std', 1e300),
    ('navigation.current_drift', 1e300), ('input_noise', [1e300, 0.001, 1e-5]),
    ('state_noise', [0.0] * 5 + [1e160] + [0.0] * 5)])
def test_a_noise_whose_square_overflows_is_a_parameter_problem(name, value):
    """A noise level whose square (the variance the filters use) overflows is refused and
    the default used. Before, it was taken: a heading acceleration or a speed std of 1e300
    raised OverflowError out of the navigator at the first heading or step (the observer
    node's callback: it died), and a process noise of 1e300 (or 1e160) made every estimate
    non-finite, so that the filter was reset at every step."""
    from glider_ros.config import ConfigError
    params = {name: value, 'navigation.enabled': True}
    cfg = ObserverConfig.from_parameters(params)
    assert len(cfg.problems) == 1 and cfg.problems[0].startswith(f'{name}=')
    with pytest.raises(ConfigError, match=name):
        ObserverConfig.from_parameters(params, strict=True)
    nav = cfg.build_navigator()
    g = cfg.build_guarded(nav=nav)
    z = cfg.glide.state()[IX['z']]
    for k in range(1, 11):
        assert g.measurement(k * NS, 'heading', [0.1], [1e-4])
        assert g.measurement(k * NS, 'depth', [z + 0.15 * k], [1e-4])
        x, _ = g.estimate(k * NS)
        nav.step(k * NS, x)
    assert g.health.resets == 0 and np.isfinite(nav.position).all()


def test_a_measurement_far_newer_than_the_estimate_reinitialises_it(guarded):
    _depth(guarded, NS)
    guarded.estimate(NS)
    gap = guarded.reinit_gap_ns
    assert not guarded.catch_up(NS + gap)                 # within health.reinit_gap
    assert guarded.catch_up(NS + gap + 1)
    [(t_ns, problem, source, reinit)] = _resets(guarded)
    assert reinit and t_ns == NS + gap + 1 and source == 'the steady glide'
    assert 'newer than the estimate' in problem
    assert guarded.core.t_ns == NS + gap + 1
    assert np.array_equal(guarded.core.x, guarded.prior)
    assert guarded.health.reinits == 1 and guarded.health.resets == 0
    assert guarded.health.last_good is None      # of another time: never reset back to it


def test_the_guard_of_another_vehicle_checks_that_vehicles_ranges():
    """Fast time builds the whole graph on a campaign's vehicle: the health ranges are that
    vehicle's, not the parameter file's."""
    from glider_dynamics import shipped_vehicle
    cfg = ObserverConfig.from_parameters({}, strict=True)
    slocum = shipped_vehicle('slocum')
    assert cfg.vehicle.name != slocum.name
    g = cfg.build_guarded(vehicle=slocum)
    assert g.core.vehicle is slocum
    assert g.health.limits.ranges['rp1'] != cfg.limits.ranges['rp1']
    for name in ('max_future_ns', 'max_age_ns', 'margin', 'body_frame', 'world_frame'):
        assert getattr(g.health.limits, name) == getattr(cfg.limits, name)
    lim = slocum.actuators
    span = lim.rp1_max - lim.rp1_min
    assert g.health.limits.ranges['rp1'] == pytest.approx(
        (lim.rp1_min - cfg.limits.margin * span, lim.rp1_max + cfg.limits.margin * span))


def test_the_fast_check_decides_as_the_itemised_one(guarded):
    """check() first runs all its conditions in few operations (every step's estimate is
    checked); the itemised path, which names the problem, must agree on every estimate:
    sound ones, and ones spoiled in each way that makes one unhealthy, at and about its
    edges."""
    health = guarded.health
    rng = np.random.default_rng(7)
    _depth(guarded, NS)
    x0, P0 = guarded.core.x, guarded.core.P
    lo, hi = health.limits.ranges['rp1']
    std_rp1 = math.sqrt(P0[IX['rp1'], IX['rp1']])
    cases = [(x0, P0)]
    for _ in range(400):
        x, P = x0.copy(), P0.copy()
        k, j = rng.integers(11, size=2)
        kind = rng.integers(8)
        if kind == 0:
            x[k] = rng.choice([math.nan, math.inf, -math.inf])
        elif kind == 1:
            P[k, j] = P[j, k] = rng.choice([math.nan, math.inf, -math.inf])
        elif kind == 2:
            P[k, k] = rng.choice([0.0, -1e-12, -1.0])
        elif kind == 3:
            P[k, k] = health.max_variance * rng.uniform(0.5, 2.0)
        elif kind == 4 and k != j:
            P[k, j] = P[j, k] = math.sqrt(P[k, k] * P[j, j]) * rng.uniform(0.9, 1.1)
        elif kind == 5:                  # r_p1 about its range's edge, widened by 5 sigma
            x[IX['rp1']] = hi + 5.0 * std_rp1 * rng.uniform(0.99, 1.01)
        elif kind == 6:
            x[IX['rp1']] = lo - 5.0 * std_rp1 * rng.uniform(0.99, 1.01)
        else:
            x[k] += rng.normal() * 10.0 ** rng.integers(-3, 4)
        cases.append((x, P))
    healthy = 0
    for x, P in cases:
        fast = health.check(x, P)
        health._healthy = lambda x, P: False           # the itemised path alone
        itemised = health.check(x, P)
        del health._healthy
        assert (fast is None) == (itemised is None), (x, np.diag(P), itemised)
        healthy += itemised is None
    print(f'{healthy} healthy of {len(cases)}')
    assert 20 < healthy < len(cases) - 100                 # both kinds well represented


def test_heading_and_roll_go_to_the_navigator_and_a_bad_one_is_rejected():
    cfg = ObserverConfig.from_parameters({'navigation.enabled': True}, strict=True)
    events = []
    nav = cfg.build_navigator()
    g = cfg.build_guarded(on_reject=lambda *args: events.append(args), nav=nav)
    x = g.core.x
    assert g.fuse(NS, 'heading', [0.5], [1e-4]) and nav.heading is not None
    assert not g.fuse(NS, 'heading', [math.nan], [1e-4])
    assert events == [('measurement', 'a heading needs a finite value and a variance > 0')]
    assert np.array_equal(g.core.x, x) and g.health.resets == 0     # the filter untouched


def test_a_fix_waits_for_the_first_fused_measurement_newer_than_it(guarded, monkeypatch):
    """Position fixes are held by the guarded filter (the observer node and fast time give
    it theirs): applied before the first measurement newer than the fix that the filter
    fuses, not before one it refuses, and a fix newer than the measurement waits."""
    applied = []
    guarded.on_fix = lambda fix, what: applied.append((fix, what))
    assert guarded.measurement(NS, 'depth', [guarded.core.x[IX['z']]], [1e-4])
    guarded.add_fix((NS, 7.0, 1e-6))
    guarded.add_fix((3 * NS, 9.0, 1e-6))
    update = guarded.core.update

    def refuse_once(t_ns, sensor, z, R):
        monkeypatch.setattr(guarded.core, 'update', update)
        raise ValueError('math domain error')
    monkeypatch.setattr(guarded.core, 'update', refuse_once)
    # Refused at 2 s: the fix of 1 s is applied before it (it is older), and kept applied.
    assert not guarded.measurement(2 * NS, 'depth', [guarded.core.x[IX['z']]], [1e-4])
    assert [f for f, _ in applied] == [(NS, 7.0, 1e-6)] and guarded.core.x[IX['x']] == 7.0
    assert applied[0][1].startswith('x reset from ') and applied[0][1].endswith('to 7.00 m')
    # The fix of 3 s waits for a newer measurement than 2 s: fused at 2 s, no fix; then 4 s.
    assert guarded.measurement(2 * NS, 'depth', [guarded.core.x[IX['z']]], [1e-4])
    assert len(applied) == 1 and guarded.fixes == [(3 * NS, 9.0, 1e-6)]
    assert guarded.measurement(4 * NS, 'depth', [guarded.core.x[IX['z']]], [1e-4])
    assert [f for f, _ in applied] == [(NS, 7.0, 1e-6), (3 * NS, 9.0, 1e-6)]
    assert guarded.fixes == [] and guarded.fixes_applied == 2 and guarded.last_fused == 4 * NS
    # Reset at the filter's time (2 s), then 2 s of glide (0.1-0.5 m/s) to the 4 s stamp.
    assert 9.0 + 2 * 0.1 < guarded.core.x[IX['x']] < 9.0 + 2 * 0.5


def test_a_fix_the_filter_cannot_take_is_rejected_not_raised(guarded):
    """A held planar fix with a NaN x (what a NavSatFix with a longitude of 1e308 deg gave)
    is rejected when it comes due and the measurement is fused; before, reset_x's
    ValueError went out of the measurement (the observer's subscription callback)."""
    assert guarded.measurement(NS, 'depth', [guarded.core.x[IX['z']]], [1e-4])
    guarded.add_fix((NS, math.nan, 4.0))
    assert guarded.measurement(2 * NS, 'depth', [guarded.core.x[IX['z']]], [1e-4])
    assert guarded.events == [('reject', 'position fix',
                               'a position fix needs a finite x and a variance > 0')]
    assert guarded.fixes == [] and guarded.fixes_applied == 0
    assert np.isfinite(guarded.core.x).all()


def test_a_planar_fix_older_than_the_last_one_applied_is_rejected_as_late(guarded):
    """A planar fix delivered after a newer one was applied (a late GPS message) would
    reset x to where the glider was seconds ago: rejected as a ``late fix``, as the
    navigator rejects one, and the estimate is the one without it; a fix of the same
    stamp is still taken. Before, x was pulled back to the old fix (by 10 m here) without
    a word."""
    twin = ObserverConfig.from_parameters({}, strict=True).build_guarded()
    z = guarded.core.x[IX['z']]
    for g in (guarded, twin):
        assert g.measurement(9 * NS, 'depth', [z], [1e-4])
        g.add_fix((10 * NS, 100.0, 1.0))
        assert g.measurement(11 * NS, 'depth', [z + 0.3], [1e-4])
    guarded.add_fix((5 * NS, 90.0, 1.0))
    for g in (guarded, twin):
        assert g.measurement(12 * NS, 'depth', [z + 0.45], [1e-4])
    [(what, kind, message)] = guarded.events
    assert (what, kind) == ('reject', 'late fix') and 'out of order' in message
    assert guarded.fixes_applied == 1
    assert np.array_equal(guarded.core.x, twin.core.x)
    guarded.add_fix((10 * NS, 101.0, 1.0))
    assert guarded.measurement(13 * NS, 'depth', [z + 0.6], [1e-4])
    assert guarded.fixes_applied == 2


def test_navigating_fixes_that_came_out_of_order_are_applied_in_stamp_order():
    """Two GPS fixes delivered late and out of order before the next measurement: applied
    oldest first (the position is the newest fix's); one older than a fix already applied
    is rejected as a late fix, not applied (nor called submerged)."""
    cfg = ObserverConfig.from_parameters({'navigation.enabled': True}, strict=True)
    events, applied = [], []
    nav = cfg.build_navigator()
    g = cfg.build_guarded(on_reject=lambda *args: events.append(args), nav=nav,
                          on_fix=lambda fix, what: applied.append(fix[0]))
    z = g.core.x[IX['z']]
    assert g.measurement(NS, 'depth', [z], [1e-4])
    g.add_fix((3 * NS, 30.0, 3.0, 4.0))
    g.add_fix((2 * NS, 20.0, 2.0, 4.0))
    assert g.measurement(4 * NS, 'depth', [z], [1e-4])
    assert applied == [2 * NS, 3 * NS] and events == []
    assert nav.last_fix_ns == 3 * NS and nav.position.tolist() == [30.0, 3.0]
    g.add_fix((2 * NS + 1, 21.0, 2.0, 4.0))
    assert g.measurement(5 * NS, 'depth', [z], [1e-4])
    assert applied == [2 * NS, 3 * NS] and [e[0] for e in events] == ['late fix']
    assert nav.position.tolist() == [30.0, 3.0]
