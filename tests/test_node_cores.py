"""The ROS-free cores of the nodes, and the message conversions (no rclpy.init)."""

import math
from pathlib import Path

import numpy as np
import pytest

from glider_control.core import ControllerCore
from glider_dynamics import InfeasibleGlideError, IX, paper_glides, rogue, saturate
from glider_estimator.core import GlideObserver, LateMeasurementError, van_loan
from glider_sim.core import SensorConfig, SimConfigError, SimulatorCore

NS = 1_000_000_000
VEHICLES = Path(__file__).resolve().parent.parent / 'ros_ws' / 'src' / 'glider_dynamics' \
    / 'glider_dynamics' / 'vehicles'
SENSORS = [SensorConfig('pitch', 10.0, (math.radians(0.1),)),
           SensorConfig('moving_mass', 10.0, (5e-4, 5e-4)),
           SensorConfig('ballast', 5.0, (1e-3,)),
           SensorConfig('depth', 2.0, (0.01,))]


def make_sim(seed=1, noise=(0.001, 0.001, 1e-5), start=-45):
    v = rogue()
    return SimulatorCore(v, paper_glides(v)[start].state(), 0.1, 0.02, SENSORS, seed,
                         actuator_noise=noise)


# -- simulator core ---------------------------------------------------------------------------
def test_sensor_schedule_and_noise_are_seeded():
    a, b, c = make_sim(7), make_sim(7), make_sim(8)
    due = []
    for _ in range(10):
        due.append(tuple(a.sensors_due()))
        for name in a.sensors_due():
            ma, mb, mc = a.measure(name), b.measure(name), c.measure(name)
            assert np.array_equal(ma[0], mb[0]) and not np.array_equal(ma[0], mc[0])
        for sim in (a, b, c):
            sim.advance()
    assert due[0] == ('pitch', 'moving_mass', 'ballast', 'depth')
    assert due[1] == ('pitch', 'moving_mass') and due[2] == ('pitch', 'moving_mass', 'ballast')
    assert due[5] == ('pitch', 'moving_mass', 'depth')
    assert np.array_equal(a.state, b.state) and not np.array_equal(a.state, c.state)
    assert a.t_ns == 10 * NS // 10


def test_measurement_noise_statistics():
    sim = make_sim(noise=(0, 0, 0), start=-30)
    samples = np.array([sim.measure('pitch')[0][0] for _ in range(4000)])
    assert abs(samples.mean() - sim.state[IX['theta']]) < 3 * math.radians(0.1) / 60
    assert samples.std() == pytest.approx(math.radians(0.1), rel=0.05)
    values, variances = sim.measure('moving_mass')
    assert variances.tolist() == [25e-8, 25e-8]


def test_the_pitch_sensor_reads_the_angle_wrapped_and_leaves_others_as_they_were():
    """The model's pitch is unwrapped (a vehicle that loops goes on past +-pi); a pitch
    sensor reads the angle in [-pi, pi], as an attitude sensor does. Inside it the reading
    is the unwrapped one bit for bit, so flights that do not loop are unchanged."""
    for turns in (-2, -1, 1, 3):
        a, b = make_sim(3, start=-30), make_sim(3, start=-30)
        a.state[IX['theta']] += 2.0 * math.pi * turns
        ra, rb = a.measure('pitch')[0][0], b.measure('pitch')[0][0]
        assert -math.pi <= ra <= math.pi
        assert ra == pytest.approx(rb, abs=1e-12)         # the same attitude, the same noise
    c, d = make_sim(3, start=-30), make_sim(3, start=-30)
    c.state[IX['theta']], d.state[IX['theta']] = 3.0, 0.0    # inside [-pi, pi]
    noise = d.measure('pitch')[0][0]                          # 0 + the noise draw
    assert c.measure('pitch')[0][0] == 3.0 + noise            # exactly the unwrapped reading


def test_actuator_limits_are_physical():
    v = rogue()
    sim = make_sim(noise=(0, 0, 0), start=-30)
    sim.set_command([100.0, 0.0, 1.0])
    report = sim.advance()
    assert report.applied[0] == v.actuators.u1_max and report.applied[2] == v.actuators.u4_max
    assert {'u1', 'u4'} <= set(report.saturated)
    for _ in range(200):
        sim.advance()
    assert sim.state[IX['mb']] == v.actuators.mb_max
    assert v.actuators.rp1_min <= sim.state[IX['rp1']] <= v.actuators.rp1_max
    assert sim.saturation_counts['mb'] > 0 and sim.saturation_counts['u1'] == 201
    with pytest.raises(ValueError):
        sim.set_command([math.nan, 0, 0])


def test_actuator_errors_change_the_applied_input():
    sim = make_sim(noise=(0.01, 0.01, 1e-4))
    sim.set_command([0.1, 0.0, 0.0])
    applied = np.array([sim.advance().applied for _ in range(2000)])
    assert applied[:, 0].mean() == pytest.approx(0.1, abs=0.001)
    assert applied[:, 0].std() == pytest.approx(0.01, rel=0.1)
    biased = SimulatorCore(rogue(), paper_glides(rogue())[-30].state(),
                           actuator_bias=(0.0, 0.0, 1e-3))
    assert biased.advance().applied[2] == pytest.approx(1e-3)


@pytest.mark.parametrize('model', ['2d', '3d'])
def test_a_mass_hold_beyond_the_travel_is_held_at_its_end(model):
    """A hold of the moving mass (the command's HOLD) beyond the mass's travel is held at
    the end of the travel, as the servo at its stop: without noise, a hold at 1e6 m raised
    ZeroDivisionError out of advance() (uncaught: the simulator node would die) and one at
    1e300 m drove the plant out of the model (PlantDivergedError: the run ended)."""
    from glider_sim.config import SimulatorConfig
    params = {'actuator.noise': [0.0, 0.0, 0.0]}
    if model == '3d':
        params.update(model='3d', vehicle_file=str(VEHICLES / 'slocum.yaml'))
    cfg = SimulatorConfig.from_parameters(params, strict=True)
    lim = cfg.true_vehicle.actuators
    rp3 = lim.rp3_nominal
    end = cfg.build()
    end.set_mass_hold((lim.rp1_max, rp3))
    for _ in range(20):
        end.advance()
    with pytest.raises(ValueError, match='finite'):
        cfg.build().set_mass_hold((math.inf, rp3))
    for hold in [(1e6, rp3), (1e300, rp3)]:
        sim = cfg.build()
        sim.set_mass_hold(hold)
        for _ in range(20):
            sim.advance()
        assert np.array_equal(sim.state, end.state), hold
        assert lim.rp1_min <= sim.state[IX['rp1']] <= lim.rp1_max
    if model == '2d':                           # the planar hold of rp3 too
        low, sim = cfg.build(), cfg.build()
        low.set_mass_hold((0.0, lim.rp3_min))
        sim.set_mass_hold((0.0, -1e300))
        for _ in range(20):
            low.advance()
            sim.advance()
        assert np.array_equal(sim.state, low.state)


@pytest.mark.parametrize('kwargs, match', [
    (dict(sensors=[SensorConfig('pitch', 3.0, (0.01,))]), 'not the step rate'),
    (dict(sensors=[SensorConfig('sonar', 1.0, (0.01,))]), 'unknown sensor'),
    (dict(sensors=[SensorConfig('depth', 1.0, (0.01, 0.02))]), 'noise needs 1'),
    (dict(step=0.0), 'step must be > 0'),
    (dict(actuator_noise=(-1, 0, 0)), 'actuator_noise'),
])
def test_bad_simulator_settings(kwargs, match):
    args = dict(vehicle=rogue(), s0=paper_glides(rogue())[-30].state())
    args.update(kwargs)
    with pytest.raises(SimConfigError, match=match):
        SimulatorCore(**args)


# -- observer core ----------------------------------------------------------------------------
def test_van_loan_against_integration():
    rng = np.random.default_rng(5)
    A = rng.normal(size=(3, 3)) - 2 * np.eye(3)
    B = rng.normal(size=(3, 1))
    Qc = np.diag([0.3, 0.1, 0.2])
    F, G, Qd = van_loan(A, B, Qc, 0.2)
    from scipy.linalg import expm
    taus = np.linspace(0, 0.2, 2001)
    integrand = [expm(A * t) @ Qc @ expm(A * t).T for t in taus]
    assert np.allclose(Qd, np.trapezoid(integrand, taus, axis=0), rtol=1e-5, atol=1e-9)
    assert np.allclose(F, expm(A * 0.2))
    assert np.allclose(G, np.trapezoid([expm(A * t) @ B for t in taus], taus, axis=0), rtol=1e-5)


def observer(**kwargs):
    v = rogue()
    return GlideObserver(v, paper_glides(v)[-30], **kwargs)


def test_an_estimate_whole_turns_on_is_predicted_as_the_same_attitude():
    """The model is periodic in the pitch: from an estimate one or two turns from the glide
    path (a vehicle that looped) the prediction is the one from the glide's own attitude,
    whole turns on, for the linear model (which deviates from the glide by the nearest
    pitch of the estimate) and the extended one alike; other states are the same."""
    v = rogue()
    x0 = paper_glides(v)[-30].state()
    x0[IX['theta']] += 0.2                       # off the glide, so the prediction moves
    x0[IX['v1']] += 0.03
    for model in ('linear', 'extended'):
        base = GlideObserver(v, paper_glides(v)[-30], x0=x0, model=model)
        base.set_input(0, np.array([0.02, -0.01, 0.0005]))
        base.predict_to(3 * NS)
        for turns in (-2, 1):
            x = x0.copy()
            x[IX['theta']] += 2.0 * math.pi * turns
            looped = GlideObserver(v, paper_glides(v)[-30], x0=x, model=model)
            looped.set_input(0, np.array([0.02, -0.01, 0.0005]))
            looped.predict_to(3 * NS)
            shift = np.zeros(11)
            shift[IX['theta']] = 2.0 * math.pi * turns
            assert np.allclose(looped.x, base.x + shift, rtol=0, atol=1e-9), model
            assert np.allclose(looped.P, base.P, rtol=1e-9, atol=1e-15)


def test_same_stamp_measurements_fuse_in_any_order():
    a, b = observer(), observer()
    batch = {'pitch': ([-0.41], [3e-6]), 'moving_mass': ([0.005, 0.04], [2.5e-7, 2.5e-7]),
             'ballast': ([1.35], [1e-6]), 'depth': ([0.2], [1e-4])}
    t = NS // 10
    for name in batch:
        a.update(t, name, *batch[name])
    for name in reversed(list(batch)):
        b.update(t, name, *batch[name])
    assert np.array_equal(a.x, b.x) and np.array_equal(a.P, b.P)
    b.update(t, 'depth', *batch['depth'])          # a repeat replaces, it does not add
    assert np.array_equal(a.x, b.x)


def test_missing_sensor_lets_the_covariance_grow():
    obs = observer()
    eq = paper_glides(rogue())[-30]
    t = 0
    for _ in range(100):
        t += NS // 10
        obs.update(t, 'pitch', [eq.theta], [3e-6])
        obs.update(t, 'moving_mass', [eq.rp1, eq.rp3], [2.5e-7, 2.5e-7])
        obs.update(t, 'ballast', [eq.mb], [1e-6])
    pz = [obs.P[IX['z'], IX['z']]]
    for _ in range(50):                         # no depth sensor: z is dead-reckoned
        t += NS // 10
        obs.update(t, 'pitch', [eq.theta], [3e-6])
        pz.append(obs.P[IX['z'], IX['z']])
    assert np.all(np.diff(pz) > 0)
    px = obs.P[IX['x'], IX['x']]
    obs.predict_to(t + 10 * NS)                 # nothing at all: the filter still predicts
    assert obs.P[IX['x'], IX['x']] > px and np.all(np.isfinite(obs.x))


def test_inputs_hold_between_stamps_and_late_data_is_refused():
    obs = observer()
    eq = paper_glides(rogue())[-30]
    obs.update(NS, 'pitch', [eq.theta], [3e-6])
    obs.set_input(NS, [0.2, 0.0, 0.0])
    x1 = obs.x
    obs.predict_to(2 * NS)
    # P_p1 integrates u1 = dP_p1/dt: +0.2 N for 1 s.
    assert obs.x[IX['pp1']] - x1[IX['pp1']] == pytest.approx(0.2, rel=1e-6)
    assert obs.set_input(NS, [0.0, 0.0, 0.0]) is False       # late: applied from now
    with pytest.raises(LateMeasurementError):
        obs.update(NS, 'pitch', [eq.theta], [3e-6])
    with pytest.raises(ValueError):
        obs.update(3 * NS, 'pitch', [math.nan], [3e-6])
    with pytest.raises(ValueError):
        obs.update(3 * NS, 'pitch', [0.1], [0.0])


def test_estimates_velocity_from_what_is_measured():
    """The paper's point: v1, v3, P_p are estimated from (theta, rp1, rp3, mb, z)."""
    sim = make_sim(seed=3, start=-45)
    v = rogue()
    ctl = ControllerCore(v, 0.1)
    ctl.set_glide_path(math.radians(-30), 0.3, 0.04)
    x0 = paper_glides(v)[-30].state()
    x0[IX['v1']] += 0.05                              # start 5 cm/s off
    obs = GlideObserver(v, paper_glides(v)[-30], x0=x0)
    for _ in range(300):
        for name in sim.sensors_due():
            obs.update(sim.t_ns, name, *sim.measure(name))
        u, _ = ctl.command(sim.t_ns, sim.state)       # truth feedback: the plant is flown
        obs.set_input(sim.t_ns, u)
        sim.set_command(u)
        sim.advance()
    err = sim.state - obs.x
    assert abs(err[IX['v1']]) < 0.002 and abs(err[IX['v3']]) < 0.002
    assert abs(err[IX['pp1']]) < 0.01


def test_position_fix_resets_x():
    obs = observer()
    obs.predict_to(100 * NS)
    obs.reset_x(12.5, 4.0)
    assert obs.x[IX['x']] == 12.5 and obs.P[IX['x'], IX['x']] == 4.0
    assert np.all(obs.P[IX['x'], :IX['x']] == 0)


# -- controller core --------------------------------------------------------------------------
def test_controller_core_enable_time_and_saturation():
    v = rogue()
    ctl = ControllerCore(v, 0.1, enable_time=5.0)
    ctl.set_glide_path(math.radians(-30), 0.3, 0.04)
    s = paper_glides(v)[-45].state()
    u, mode = ctl.command(4 * NS, s)
    assert mode == 'off' and np.all(u == 0)
    u, mode = ctl.command(5 * NS, s)
    limits = [v.actuators.u1_max, v.actuators.u3_max, v.actuators.u4_max]
    assert mode == 'feedback' and np.all(np.abs(u) <= limits)
    s_far = s.copy()
    s_far[IX['v1']] += 5.0
    u, _ = ctl.command(6 * NS, s_far)
    assert max(abs(u[0]) / v.actuators.u1_max, abs(u[2]) / v.actuators.u4_max) == 1.0
    with pytest.raises(ValueError):
        ctl.command(6 * NS, np.full(11, math.nan))


def test_controller_keeps_the_previous_path_on_an_infeasible_one():
    ctl = ControllerCore(rogue(), 0.1)
    ctl.set_glide_path(math.radians(-30), 0.3, 0.04)
    K = ctl.gain.copy()
    with pytest.raises(InfeasibleGlideError, match='condition'):
        ctl.set_glide_path(math.radians(-5), 0.3, 0.04)
    with pytest.raises(InfeasibleGlideError, match='actuator limits'):
        ctl.set_glide_path(math.radians(-30), 3.0, 0.04)
    assert np.array_equal(ctl.gain, K) and ctl.eq.xi == pytest.approx(math.radians(-30))


def test_switching_dive_to_climb_is_a_transition_then_a_blend():
    v = rogue()
    ctl = ControllerCore(v, 0.1, blend=10.0)
    ctl.set_glide_path(math.radians(-30), 0.3, 0.04)
    s = paper_glides(v)[-30].state()
    assert ctl.command(0, s)[1] == 'feedback'
    ctl.set_glide_path(math.radians(-35), 0.3, 0.04)          # small change: no transition
    assert ctl.command(NS, s)[1] == 'feedback' and ctl.transitions == 0
    ctl.set_glide_path(math.radians(30), 0.3, 0.04)
    u, mode = ctl.command(2 * NS, s)
    assert mode == 'transition' and ctl.transitions == 1
    tr = ctl.transition
    # The pump profile uses at most 80 % of the pump limit, and starts from where m_b is.
    assert tr.duration == pytest.approx(
        abs(ctl.eq.mb - s[IX['mb']]) * math.pi / 2 / (0.8 * v.actuators.u4_max))
    rates = [tr.reference(2.0 + k * tr.duration / 50)[1][0] for k in range(51)]
    assert max(abs(r) for r in rates) <= 0.8 * v.actuators.u4_max + 1e-12
    assert ctl.mode(int((2.0 + tr.duration + 5.0) * NS)) == 'blend'
    assert ctl.mode(int((2.0 + tr.duration + 10.5) * NS)) == 'feedback'
    no_ff = ControllerCore(v, 0.1, feedforward=False)
    no_ff.set_glide_path(math.radians(-30), 0.3, 0.04)
    no_ff.set_glide_path(math.radians(30), 0.3, 0.04)
    assert no_ff.command(0, s)[1] == 'feedback' and no_ff.transitions == 0


def _dive_to_climb():
    """ROGUE on the 30 deg dive at 0.3 m/s, its controller just told to climb at 30 deg:
    ``(vehicle, model, controller, state)``."""
    from glider_dynamics import GliderModel, steady_glide
    v = rogue()
    down = steady_glide(v, math.radians(-30), speed=0.3)
    ctl = ControllerCore(v, 0.1)
    ctl.set_glide_path(down.xi, 0.3, None)
    ctl.set_glide_path(math.radians(30), 0.3, None)
    return v, GliderModel(v), ctl, down.state()


def test_transition_flies_the_pure_model_from_dive_to_climb():
    """The feedforward alone (ballast and moving-mass profiles, no attitude feedback)
    turns the 30 deg dive into the 30 deg climb; the blended LQR then holds it."""
    from glider_dynamics import apply_limits, saturate
    v, model, ctl, s = _dive_to_climb()
    for k in range(1200):                          # 120 s at 10 Hz
        u, _ = ctl.command(k * NS // 10, s)
        for _ in range(5):
            s = apply_limits(v, model.step(s, saturate(v, s, u), 0.02))[0]
    xi = math.degrees(s[IX['theta']] - math.atan2(s[IX['v3']], s[IX['v1']]))
    assert abs(xi - 30.0) < 0.05 and abs(math.hypot(s[IX['v1']], s[IX['v3']]) - 0.3) < 1e-3


def test_a_small_change_during_a_transition_goes_on_as_a_transition():
    """A path changed a little (0.3 to 0.31 m/s on the climb) while the dive-to-climb
    transition is under way is flown as a transition from where the vehicle is: it ended
    the transition and switched to the new climb's LQR in mid-pitch-over, and the vehicle,
    outside that LQR's reach, ended 300 s later on no climb near 30 deg at 0.31 m/s, with
    the moving mass on its stops."""
    from glider_dynamics import apply_limits, saturate
    v, model, ctl, s = _dive_to_climb()
    stops = 0
    for k in range(3000):                          # 300 s at 10 Hz
        if k == 60:                                # 6 s into the transition
            assert ctl.mode(k * NS // 10) == 'transition'
            ctl.set_glide_path(math.radians(30), 0.31, None)
        u, mode = ctl.command(k * NS // 10, s)
        if k == 60:
            assert mode == 'transition' and ctl.transitions == 2
        for _ in range(5):
            s, hit = apply_limits(v, model.step(s, saturate(v, s, u), 0.02))
            stops += bool(hit)
    xi = math.degrees(s[IX['theta']] - math.atan2(s[IX['v3']], s[IX['v1']]))
    assert abs(xi - 30.0) < 0.05 and abs(math.hypot(s[IX['v1']], s[IX['v3']]) - 0.31) < 1e-3
    assert stops == 0


def test_integral_action_integrates_per_stamp_and_holds_outside_feedback():
    v = rogue()
    eq = paper_glides(v)[-30]
    with pytest.raises(ValueError, match='integral weights'):
        ControllerCore(v, 0.1, integral=(1.0, 0.0))
    plain, ctl = ControllerCore(v, 0.1), ControllerCore(v, 0.1, integral=(1.0, 1.0))
    for c in (plain, ctl):
        c.set_glide_path(eq.xi, 0.3, None)
    assert plain.integral_gain is None and ctl.integral_gain.shape == (3, 2)
    s = eq.state()
    s[IX['v1']] += 0.01                                # 1 cm/s fast, r_p3 2 mm low
    s[IX['rp3']] -= 0.002
    dv = math.hypot(s[IX['v1']], s[IX['v3']]) - 0.3
    u0, _ = ctl.command(0, s)
    assert np.all(ctl.q == 0.0)
    assert not np.allclose(u0, plain.command(0, s)[0])     # the gain on x differs too
    # Forward Euler over whole stamps, from the last state of each stamp: extra calls at a
    # stamp (the observer publishes one estimate per measurement) change nothing.
    other = s.copy()
    other[IX['v1']] += 0.05
    ctl.command(0, s)
    ctl.command(NS, other)
    ctl.command(NS, s)
    assert ctl.q == pytest.approx([2 * 0.0 + dv * 1.0, -0.002 * 1.0])
    u, _ = ctl.command(2 * NS, s)
    assert ctl.q == pytest.approx([2 * dv, -0.004])
    assert np.allclose(u, saturate(v, s, u0 - ctl.integral_gain @ ctl.q))
    # A saturated stamp adds nothing.
    far = s.copy()
    far[IX['v1']] += 5.0
    ctl.command(3 * NS, far)
    ctl.command(4 * NS, s)
    assert ctl.q == pytest.approx([3 * dv, -0.006])
    # Held during a transition and the blend; zero on every new glide path.
    ctl.set_glide_path(math.radians(30), 0.3, None)
    assert np.all(ctl.q == 0.0)
    t = 5.0
    while ctl.mode(int(t * NS)) != 'feedback':
        assert ctl.command(int(t * NS), s)[1] in ('transition', 'blend')
        t += 0.1
    assert np.all(ctl.q == 0.0)


def test_the_integrals_hold_over_the_states_not_flown_on():
    """A spell of states the node refused (answered with the safe command, the core not
    asked) was integrated as a whole stamp of the last outputs: 20 s of them took the speed
    integral from 0.004 to 0.4 and the first command after it saturated the pump. With
    ControllerCore.skip at each refused stamp the integrals take the last outputs up to the
    first refused stamp, then hold until the next state flown on."""
    v = rogue()
    s0 = paper_glides(v)[-30].state()
    s0[IX['v1']] += 0.02                                  # 0.02 m/s fast
    th, v1, v3 = s0[IX['theta']], s0[IX['v1']], s0[IX['v3']]

    def state(t):                                         # gliding on at that velocity
        s = s0.copy()
        s[IX['x']] = (v1 * math.cos(th) + v3 * math.sin(th)) * t
        s[IX['z']] = (-v1 * math.sin(th) + v3 * math.cos(th)) * t
        return s
    cores = [ControllerCore(v, 0.1, integral=[1.0, 1.0]) for _ in range(2)]
    for core in cores:
        core.set_glide_path(math.radians(-30), 0.3, 0.04)
        for k in range(3):
            first, _ = core.command(k * NS // 10, state(k / 10))
    held, plain = cores
    for k in range(3, 200):                               # refused from 0.3 s to 19.9 s
        held.skip(k * NS // 10)
    e = math.hypot(v1, v3) - held.eq.speed
    u, _ = held.command(20 * NS, state(20.0))
    assert held.q[0] == pytest.approx(3 * 0.1 * e, rel=1e-12) and held.q[1] == 0.0
    assert abs(u[2]) < 2 * abs(first[2]) and held.position_jumps == 0
    u, _ = plain.command(20 * NS, state(20.0))            # without skip: windup
    assert plain.q[0] == pytest.approx(20.0 * e, rel=1e-12)
    assert abs(u[2]) == v.actuators.u4_max


def test_a_position_fix_moves_the_line_with_the_estimate():
    """z' integrates the glide-angle error; a GPS fix that moves the estimated x by 3 m
    does not make it jump (the vehicle is flown along the line through its new x)."""
    v = rogue()
    eq = paper_glides(v)[30]
    ctl = ControllerCore(v, 0.1, integral=(1.0, 1.0))
    ctl.set_glide_path(eq.xi, 0.3, None)
    s = eq.state()
    rate = eq.speed * math.cos(eq.xi)                      # dx/dt on the glide
    zp = []
    for k in range(20):
        s[IX['x']], s[IX['z']] = rate * k * 0.1, -0.3 * math.sin(eq.xi) * k * 0.1
        if k >= 10:
            s[IX['x']] -= 3.0                              # the fix at k = 10
        ctl.command(k * NS // 10, s)
        zp.append(ctl.controller.error(s)[0])
    assert ctl.position_jumps == 1
    assert np.max(np.abs(zp)) < 1e-9                       # on the line throughout
    before = ctl.controller.origin
    s[IX['x']] += 0.02                                     # dead-reckoning corrections:
    ctl.command(20 * NS // 10, s)                          # no jump
    assert ctl.position_jumps == 1 and ctl.controller.origin == before


# -- control latency instrumentation ----------------------------------------------------------
def test_control_latency_one_answer_answers_every_message_of_its_stamp():
    from glider_sim.core import ControlLatency
    lat = ControlLatency(keep_stamps=2)
    lat.sent(100, 1_000_000)
    lat.sent(100, 1_500_000)
    assert lat.answered(100, 3_000_000) == 2_000_000        # from the first message
    assert lat.samples_ns == [2_000_000, 1_500_000] and lat.samples_k == [0, 1]
    assert lat.answered(100, 3_500_000) is None             # a second answer: nothing left
    lat.sent(100, 3_600_000)                                # too late: already answered
    assert lat.answered(100, 4_000_000) is None
    assert lat.pending == 0
    lat.sent(200, 5_000_000)
    lat.sent(300, 6_000_000)                                # stamp 100 is forgotten
    assert lat.pending == 2                                 # what the end of a run waits for
    assert lat.answered(100, 7_000_000) is None
    assert lat.answered(300, 7_000_000) == 1_000_000
    assert lat.pending == 1
    summary = lat.summary()
    assert summary['n'] == 3 and summary['unpaired'] == 3
    assert summary['p50'] == pytest.approx(1.5) and summary['max'] == pytest.approx(2.0)
    assert lat.summary(last=1)['p99'] == pytest.approx(1.0)
    assert [r['n'] for r in summary['by_rank']] == [2, 1]     # two first messages, one second
    assert ControlLatency().summary() == {'n': 0, 'unpaired': 0}


def test_control_latency_keeps_a_bounded_seeded_uniform_reservoir():
    """However many samples arrive, at most max_samples are kept: a uniform sample of all
    of them (Kolmogorov-Smirnov against the uniform law of the sample ranks), the same
    for the same seed; the last ``recent`` are exact."""
    from scipy.stats import kstest

    from glider_sim.core import ControlLatency
    n, size = 200_000, 2000

    def fill(seed):
        lat = ControlLatency(max_samples=size, recent=100, seed=seed)
        for i in range(n):
            lat.sent(i, 0)
            lat.answered(i, i)                  # the i-th sample's latency is i ns
        return lat
    lat = fill(7)
    kept = np.array(lat.samples_ns)
    assert lat.count == n and len(kept) == size and len(set(kept.tolist())) == size
    assert kstest(kept / n, 'uniform').pvalue > 1e-3
    assert lat.samples_ns == fill(7).samples_ns and lat.samples_ns != fill(8).samples_ns
    recent = lat.summary(last=100)
    assert recent['n'] == 100 and recent['max'] == pytest.approx((n - 1) / 1e6)
    assert recent['p50'] == pytest.approx(np.percentile(np.arange(n - 100, n), 50) / 1e6)
    assert lat.summary()['n'] == size and lat.summary()['seen'] == n
