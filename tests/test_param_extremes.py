"""Every time, period and timeout parameter at an extreme value: rejected by its config's
``from_parameters`` (a problem naming it, the default used; strict: a ConfigError naming
it), so no node dies later on nanoseconds that do not fit an int64 (or a /clock stamp's
int32 seconds), a period of 0 ns, or a step that never ends."""

import math

import pytest

from glider_ros.config import ConfigError

NS = 1_000_000_000
#: Not a time of the project: nanoseconds beyond an int64 (or inf), or below 1 ns.
TOO_LONG = (1e300, 1e10, 2**63, 10**30)
TOO_SHORT = (1e-300,)


def _configs():
    from glider_control.config import ControllerConfig
    from glider_estimator.config import ObserverConfig
    from glider_sim.config import SimulatorConfig
    return {'simulator': SimulatorConfig, 'observer': ObserverConfig,
            'controller': ControllerConfig}


#: (config, parameter, bad values): every one is rejected.
CASES = [
    ('simulator', 'duration', TOO_LONG + (2.0**31, -1e300)),
    ('simulator', 'step', TOO_LONG + TOO_SHORT + (2.0**31, 0.0)),
    ('simulator', 'substep', TOO_SHORT + (1e-9,)),
    ('simulator', 'lockstep.stall_timeout', TOO_LONG + TOO_SHORT),
    ('simulator', 'lockstep.clock_again', TOO_LONG),
    ('simulator', 'sensors.position_fix.ttff', TOO_LONG[:1]),
    ('simulator', 'diagnostics.peer_timeout', TOO_LONG + TOO_SHORT),
    ('simulator', 'validation.max_future', TOO_LONG),
    ('simulator', 'validation.max_age', TOO_LONG),
    ('observer', 'lockstep.wait_timeout', TOO_LONG + TOO_SHORT),
    ('observer', 'noise_period', TOO_LONG + TOO_SHORT),
    ('observer', 'health.reinit_gap', TOO_LONG + TOO_SHORT),
    ('observer', 'diagnostics.peer_timeout', TOO_LONG + TOO_SHORT),
    ('observer', 'validation.max_age', TOO_LONG),
    ('controller', 'enable_time', TOO_LONG),
    ('controller', 'safety.stale_after', TOO_LONG + TOO_SHORT),
    ('controller', 'diagnostics.peer_timeout', TOO_LONG + TOO_SHORT),
    ('controller', 'validation.max_future', TOO_LONG),
]


@pytest.mark.parametrize('config, name, values', CASES,
                         ids=[f'{c}-{n}' for c, n, _ in CASES])
def test_extreme_time_is_rejected(config, name, values):
    cls = _configs()[config]
    for value in values:
        cfg = cls.from_parameters({name: value})
        assert any(p.startswith(f'{name}=') for p in cfg.problems), (value, cfg.problems)
        cfg.build()
        with pytest.raises(ConfigError, match=name.replace('.', r'\.')):
            cls.from_parameters({name: value}, strict=True)


@pytest.mark.parametrize('name, value', [
    ('duration', 2.0**31 - 1), ('step', 1e-9), ('lockstep.clock_again', 0.0),
    ('validation.max_age', 0.0), ('diagnostics.peer_timeout', 9223372036.0)])
def test_extreme_but_valid_time_is_taken(name, value):
    from glider_sim.config import SimulatorConfig
    cfg = SimulatorConfig.from_parameters({name: value}, strict=True)
    assert not cfg.problems


@pytest.mark.parametrize('factor', TOO_SHORT + (1e300,))
def test_a_realtime_factor_with_no_timer_period_is_rejected_in_realtime_pacing(factor):
    """The realtime pacing's timer period is step / realtime_factor: 0 ns, or beyond an
    int64, killed the node at startup. Lockstep pacing does not use the factor, so there
    it is taken."""
    from glider_sim.config import SimulatorConfig
    cfg = SimulatorConfig.from_parameters({'pacing': 'realtime', 'realtime_factor': factor})
    assert cfg.problems and cfg.problems[0].startswith(f'realtime_factor={factor!r}')
    assert cfg.realtime_factor == 1.0
    with pytest.raises(ConfigError, match='realtime_factor'):
        SimulatorConfig.from_parameters({'pacing': 'realtime', 'realtime_factor': factor},
                                        strict=True)
    assert not SimulatorConfig.from_parameters({'realtime_factor': factor}).problems


def test_runaway_substeps_fall_back():
    """A substep of 1e-300 s would be 1e299 RK4 steps in each step: one step never ends."""
    from glider_sim.config import MAX_SUBSTEPS, SimulatorConfig
    cfg = SimulatorConfig.from_parameters({'substep': 1e-300})
    assert cfg.substep == 0.02 and cfg.problems[0].startswith('substep=1e-300')
    core = cfg.build()
    assert core.n_sub == 5
    core.advance()
    # A step so long that even the default substep is too many: step / MAX_SUBSTEPS.
    cfg = SimulatorConfig.from_parameters({'step': 10000.0, 'sensors.pitch.rate': 0.0,
                                           'sensors.moving_mass.rate': 0.0,
                                           'sensors.ballast.rate': 0.0,
                                           'sensors.depth.rate': 0.0,
                                           'sensors.position_fix.rate': 0.0})
    assert cfg.substep == 10000.0 / MAX_SUBSTEPS and cfg.build().n_sub == MAX_SUBSTEPS


def test_simulator_node_lives_with_an_endless_duration(rclpy_context):
    """duration:=1e300 was taken (finite, >= 0), and the first step's end check,
    int(round(duration * NS)), raised OverflowError: the node died mid-run."""
    from rclpy.parameter import Parameter

    from glider_ros.node_tools import destroy_nodes
    from glider_sim.simulator_node import SimulatorNode
    node = SimulatorNode(context=rclpy_context(), parameter_overrides=[
        Parameter('duration', value=1e300), Parameter('use_sim_time', value=True)])
    try:
        node.finish_step()              # was: OverflowError (float infinity to integer)
        node.finish_step()
        assert node.core.k == 2
        assert node.config.duration == 0.0 and node.rejections.counts['parameter'] == 1
    finally:
        destroy_nodes([node])


@pytest.mark.parametrize('name, value', [
    ('discovery_period', 1e10), ('discovery_period', 1e300), ('discovery_period', 1e-300),
    ('flush_period', 1e300), ('flush_period', 1e10), ('split.max_duration', 1e300),
    ('drain_timeout', 1e300)])
def test_recorder_node_lives_with_an_extreme_time(rclpy_context, tmp_path, name, value):
    """The recorder's timers and split duration: rclpy cannot make a timer whose
    nanoseconds do not fit an int64 (OverflowError, TypeError), nor int(inf) be taken."""
    from rclpy.parameter import Parameter

    from glider_bag.recorder_node import RecorderNode
    from glider_ros.node_tools import destroy_nodes
    node = RecorderNode(context=rclpy_context(), parameter_overrides=[
        Parameter('output_dir', value=str(tmp_path)), Parameter('file_name', value='x.mcap'),
        Parameter(name, value=value)])
    try:
        assert node.rejections.counts['parameter'] == 1
        node.flush()
    finally:
        node.on_shutdown()
        destroy_nodes([node])
    assert (tmp_path / 'x.mcap').exists()


def _config(config):
    from glider_estimator.flight import FlightObserverConfig
    return dict(_configs(), flight_observer=FlightObserverConfig)[config]


#: (config, parameter, value, the start of its problem): each raised at from_parameters or
#: build (a node died at startup); now a problem naming it, the default used, and a core.
ESCAPING = [
    # an exception out of the glide's solution: OverflowError (speed**2), or no glide at
    # all for the fallback dive on the mismatched vehicle (InfeasibleGlideError)
    ('simulator', 'initial.speed', 1e300, 'initial glide (initial.glide_angle'),
    ('simulator', 'mismatch.K_D', 1e10, 'mismatch.K_D=10000000000.0: the true vehicle'),
    ('simulator', 'mismatch.K_L', 1e-300, 'mismatch.K_L=1e-300: the true vehicle'),
    # a standard deviation whose square (the variance) overflows
    ('simulator', 'sensors.position_fix.noise', 1e300, 'sensors.position_fix.noise=1e+300'),
    ('observer', 'initial.x_std', 1e300, 'initial.x_std=1e+300'),
    ('flight_observer', 'trim_std', 1e300, 'trim_std=1e+300'),
    ('flight_observer', 'surface_speed_std', 1e300, 'surface_speed_std=1e+300'),
    ('flight_observer', 'depth_std', 1e300, 'depth_std=1e+300'),
    # a speed whose square underflows to 0: "the Jacobian is undefined at zero speed"
    ('observer', 'glide_path.speed', 1e-300, 'glide path (glide_path.angle'),
    ('controller', 'glide_path.speed', 1e-300, 'glide path (glide_path.angle'),
]


@pytest.mark.parametrize('config, name, value, problem', ESCAPING,
                         ids=[f'{c}-{n}-{v!r}' for c, n, v, _ in ESCAPING])
def test_value_that_raised_out_of_the_config_is_rejected(config, name, value, problem):
    cls = _config(config)
    cfg = cls.from_parameters({name: value})
    assert any(p.startswith(problem) for p in cfg.problems), cfg.problems
    cfg.build()
    with pytest.raises(ConfigError):
        cls.from_parameters({name: value}, strict=True)


@pytest.mark.parametrize('name, value', [
    ('sensors.pitch.noise', [0.0]), ('sensors.pitch.noise', [1e300]),
    ('sensors.moving_mass.noise', [5e-4, 1e-300])])
def test_a_sensor_noise_that_is_no_variance_is_a_parameter_problem(name, value):
    """A sensor noise whose square is no variance the observer takes was taken: 0 (a
    perfect sensor), 1e300 (the square overflows) or 1e-300 (it underflows to 0); the
    observer then rejected every message of that sensor and flew without it (in fast time
    201 of 201 in 20 s). It is a parameter problem, the default noise used (strict: an
    error), and that flight fuses every sample."""
    from glider_sim import fast_time
    from glider_sim.config import DEFAULT_SENSORS, SimulatorConfig
    cfg = SimulatorConfig.from_parameters({name: value})
    assert any(p.startswith(f'{name}={value!r}') for p in cfg.problems), cfg.problems
    sensor = name.split('.')[1]
    config, = [c for c in cfg.sensors if c.name == sensor]
    assert list(config.noise) == DEFAULT_SENSORS[sensor][1]
    override = f'simulator:{name}:={value!r}'
    with pytest.raises(ConfigError, match=name):
        fast_time.load_flight('section4', overrides=[override])
    flight = fast_time.load_flight('section4', overrides=[override], strict=False)
    assert fast_time.fly(flight, duration=20.0).rejected == {}


def test_a_float_setting_beyond_the_travel_is_a_parameter_problem():
    """float.rp1:=0.5 on ROGUE (travel +-0.1 m) was taken: floating, the controller held the
    mass at 0.5 m, against its stop, and the observer's model of that hold put its r_p1
    estimate beyond the travel (0.121 m at the end of the sawtooth's float). It is a
    parameter problem, the default used (strict: an error)."""
    from glider_control.config import ControllerConfig
    cfg = ControllerConfig.from_parameters({'float.rp1': 0.5})
    assert cfg.problems == ("float.rp1=0.5: outside the moving mass's travel [-0.1, 0.1] m "
                            'of ROGUE; using the default 0.0',)
    core = cfg.build()
    core.set_float()
    core.command(0, core.eq.state())
    assert core.hold[0] == 0.0
    assert ControllerConfig.from_parameters({'float.rp1': -0.1}).problems == ()
    with pytest.raises(ConfigError, match='float.rp1'):
        ControllerConfig.from_parameters({'float.rp1': 0.5}, strict=True)


@pytest.mark.parametrize('name, value', [
    ('period', 1e10), ('period', 1e-300), ('lqr.R', [1e300] * 3), ('lqr.R', [1e10] * 3),
    ('lqr.integral', [1e300, 1e300]), ('lqr.integral', [1e-300, 1e-300])])
def test_controller_without_an_lqr_design_falls_back(name, value):
    """Each passed its check, and the node's build (the LQR design for the initial glide
    path) raised ConfigError at startup: the controller died."""
    import warnings

    from glider_control.config import ControllerConfig
    with warnings.catch_warnings(record=True) as caught:    # said once, as the problem
        warnings.simplefilter('always')
        cfg = ControllerConfig.from_parameters({name: value})
    assert [str(w.message) for w in caught] == []
    assert cfg.problems and cfg.problems[-1].startswith(f'{name}={value!r}: no LQR design')
    assert cfg.problems[-1].endswith(f'; using the default {name}')
    assert cfg.period == 0.1 and cfg.integral is None
    core = cfg.build()
    assert core.eq is not None
    with pytest.raises(ConfigError, match='no LQR design') as strict:
        ControllerConfig.from_parameters({name: value}, strict=True)
    assert 'using the default' not in str(strict.value)     # strict: refused, not replaced


def test_controller_node_lives_without_an_lqr_design(rclpy_context):
    from rclpy.parameter import Parameter

    from glider_control.controller_node import ControllerNode
    from glider_ros.node_tools import destroy_nodes
    node = ControllerNode(context=rclpy_context(), parameter_overrides=[
        Parameter('period', value=1e10), Parameter('use_sim_time', value=True)])
    try:
        assert node.core.period == 0.1 and node.rejections.counts['parameter'] == 1
    finally:
        destroy_nodes([node])


def test_mission_plan_with_an_overflowing_speed_is_a_plan_error():
    """plan.speed:=1e300 raised OverflowError out of MissionConfig.from_parameters."""
    from glider_control.config import MissionConfig
    cfg = MissionConfig.from_parameters({'plan.speed': 1e300})
    assert cfg.plan is None and 'out of range' in cfg.plan_error
    with pytest.raises(ConfigError, match='plan: '):
        MissionConfig.from_parameters({'plan.speed': 1e300}, strict=True)


@pytest.mark.parametrize('weights, problem', [
    ([1e300, 1e300], 'must be 2 angles > 0 [deg] whose costs'),     # was: OverflowError
    ([1e-300, 1e-300], 'must be 2 angles > 0 [deg] whose costs'),   # was: ZeroDivisionError
    ([1e-150, 1e-150], 'no heading design')])                       # was: ConfigError
def test_heading_weights_without_a_design_fall_back(weights, problem):
    """With heading.enabled on a 3-D vehicle, the controller node's build_heading raised
    at startup for these."""
    from glider_control.config import ControllerConfig
    params = {'vehicle_file': 'slocum', 'heading.enabled': True, 'heading.weights': weights}
    cfg = ControllerConfig.from_parameters(params)
    assert cfg.problems[-1].startswith(f'heading.weights={weights!r}: {problem}')
    assert cfg.build_heading() is not None
    with pytest.raises(ConfigError, match='heading.weights'):
        ControllerConfig.from_parameters(params, strict=True)


@pytest.mark.parametrize('name', ['accel_noise', 'trim_noise', 'speed_rel_std'])
def test_flight_observer_noise_whose_square_overflows_is_rejected(name):
    """1e300 passed non_negative, and the first predictions (or the published covariance)
    raised OverflowError, which the flight observer node does not take as a bad input: it
    died mid-run. Now refused; the flight is the default's."""
    from glider_estimator.flight import FlightObserverConfig
    cfg = FlightObserverConfig.from_parameters({name: 1e300})
    obs = cfg.build()
    t0 = 1_400_000_000 * NS
    for k in range(30):             # a steady dive at 1 Hz, as the node gives it
        t = t0 + k * NS
        obs.set_pitch(t, -0.45)
        obs.set_buoyancy_change(t, -2.0e-4)
        obs.set_density(t, 1004.0)
        obs.update_depth(t, 2.0 + 0.167 * k, 1e-4)
        obs.speed()                 # the published speed and its std
    speed, speed_std = obs.speed()
    assert 0.0 < speed < 1.0 and math.isfinite(speed_std)
    assert cfg.problems and cfg.problems[0].startswith(f'{name}=1e+300: must be a number >= 0')
    with pytest.raises(ConfigError, match=name):
        FlightObserverConfig.from_parameters({name: 1e300}, strict=True)
