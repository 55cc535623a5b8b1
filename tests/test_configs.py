"""The config objects of the cores (no rclpy): defaults from one schema, validation with
fallbacks (non-strict) or a ConfigError naming the key (strict), the shipped parameter
files read without ROS, and one construction path for every core."""

import math
import re

import numpy as np
import pytest

from glider_control.config import ControllerConfig, MissionConfig
from glider_dynamics import PAPER_Q, PAPER_R, rogue, steady_glide
from glider_estimator.config import ObserverConfig
from glider_ros.config import ConfigError, number_list
from glider_ros.param_files import ParameterFileError, node_parameters
from glider_sim.config import SimulatorConfig
from ros_testing import REPO_ROOT

SRC = REPO_ROOT / 'ros_ws' / 'src'
CONFIGS = (SimulatorConfig, ObserverConfig, ControllerConfig, MissionConfig)


# -- the list check -----------------------------------------------------------------------------
def test_one_list_check():
    check = number_list(3, 0.0)
    assert check([0.0, 1, 2.5]) is None
    assert check([1.0, 2.0]) == 'must be 3 finite numbers >= 0'
    assert check([1.0, math.nan, 2.0]) == 'must be 3 finite numbers >= 0'
    assert check([1.0, -1.0, 2.0]) == 'must be 3 finite numbers >= 0'
    assert check([True, 1.0, 2.0]) is not None                  # a bool is no number
    assert number_list(2, 0.0, inclusive=False)([0.0, 1.0]) == 'must be 2 finite numbers > 0'
    assert number_list(2)([-5.0, 1e9]) is None


# -- defaults and fallbacks ---------------------------------------------------------------------
@pytest.mark.parametrize('cls', CONFIGS)
def test_defaults_are_valid_and_every_schema_key_is_unique(cls):
    names = [p.name for p in cls.SCHEMA]
    assert len(names) == len(set(names))
    config = cls.from_parameters({}, strict=True)
    assert config.problems == ()
    assert all(p.check is None or p.check(p.default) is None for p in cls.SCHEMA)


@pytest.mark.parametrize('cls, key, value, expect', [
    (SimulatorConfig, 'step', -1.0, 'step=-1.0: must be a time in 1e-09..2147483647 s'),
    (SimulatorConfig, 'sensors.depth.rate', 3.0, 'sensors.depth.rate=3.0: rate 3.0 Hz is not'),
    (SimulatorConfig, 'actuator.noise', [0.1, -0.1, 0.0], 'must be 3 finite numbers >= 0'),
    (SimulatorConfig, 'pacing', 'fast', 'pacing=\'fast\': must be one of lockstep, realtime'),
    (SimulatorConfig, 'initial.glide_angle', -5.0, 'initial glide (initial.glide_angle=-5'),
    (SimulatorConfig, 'vehicle_file', '/no/such.yaml', 'cannot read vehicle file'),
    (SimulatorConfig, 'seed', 1.5, 'seed=1.5: must be a whole number'),
    (ObserverConfig, 'input_noise', [1.0], 'input_noise=[1.0]: must be 3 finite numbers'),
    (ObserverConfig, 'model', 'magic', "model='magic': must be one of linear, extended"),
    (ObserverConfig, 'glide_path.angle', -5.0, 'glide path (glide_path.angle=-5'),
    (ControllerConfig, 'lqr.R', [1.0, 0.0, 1.0], 'lqr.R=[1.0, 0.0, 1.0]: must be 3 finite '
                                                 'numbers > 0'),
    (ControllerConfig, 'lqr.integral', [1.0, 0.0], 'needs both weights > 0'),
    (ControllerConfig, 'transition.rate_fraction', 1.5, 'must be <= 1'),
    (ControllerConfig, 'glide_path.angle', -5.0, 'glide path (glide_path.angle=-5'),
    (ControllerConfig, 'feedback', 3, 'feedback=3: must be a string'),
    (MissionConfig, 'plan.yos', 0, 'yos must be a whole number >= 1'),
])
def test_a_bad_value_falls_back_or_raises_naming_the_key(cls, key, value, expect):
    config = cls.from_parameters({key: value})
    problems = list(config.problems) + ([config.plan_error] if cls is MissionConfig else [])
    assert len([p for p in problems if p]) == 1 and expect in ''.join(problems), problems
    named = key.split('.')[-1] if cls is MissionConfig else key
    with pytest.raises(ConfigError, match=re.escape(named)):
        cls.from_parameters({key: value}, strict=True)


def test_fallbacks_are_the_defaults():
    sim = SimulatorConfig.from_parameters({'step': -1.0, 'sensors.depth.rate': 3.0,
                                           'initial.glide_angle': -5.0})
    assert sim.step == 0.1 and dict((s.name, s.rate) for s in sim.sensors)['depth'] == 10.0
    assert math.degrees(sim.initial_glide_angle) == pytest.approx(-30.0)
    assert len(sim.problems) == 3
    ctl = ControllerConfig.from_parameters({'lqr.R': [1.0, 0.0, 1.0], 'lqr.integral': [1, 0]})
    assert ctl.R == tuple(np.diag(PAPER_R)) and ctl.integral is None
    obs = ObserverConfig.from_parameters({'model': 'magic', 'input_noise': [1.0]})
    assert obs.model == 'linear' and obs.input_noise == (0.001, 0.001, 1e-5)


def test_unknown_keys_are_problems_but_ros_own_are_not():
    config = ObserverConfig.from_parameters({'use_sim_time': True, 'modle': 'extended'})
    assert config.problems == ("unknown parameter 'modle'; ignored",)
    with pytest.raises(ConfigError, match="^unknown parameter 'modle'$"):   # not 'ignored'
        ObserverConfig.from_parameters({'modle': 'extended'}, strict=True)


def test_integers_for_floats_and_lists_are_taken():
    sim = SimulatorConfig.from_parameters({'realtime_factor': 2, 'disturbance.current': [0, 1]},
                                          strict=True)
    assert sim.realtime_factor == 2.0 and isinstance(sim.realtime_factor, float)
    assert sim.current == (0.0, 1.0)


def test_the_simulator_config_applies_the_mismatch_and_solves_the_initial_glide():
    sim = SimulatorConfig.from_parameters({'mismatch.K_D': 1.2, 'initial.glide_angle': -45.0,
                                           'initial.speed': math.nan, 'initial.ballast': 1.3541,
                                           'initial.z': 3.0}, strict=True)
    v = rogue()
    assert sim.vehicle == v and sim.true_vehicle.K_D == pytest.approx(1.2 * v.K_D)
    assert sim.true_vehicle.K_D0 == pytest.approx(1.2 * v.K_D0)
    assert sim.true_vehicle.K_L == v.K_L and sim.mismatch == (('K_D', 1.2),)
    eq = steady_glide(sim.true_vehicle, math.radians(-45.0), ballast=1.3541)
    assert np.array_equal(sim.initial_state, eq.state(z=3.0))
    core = sim.build()
    assert np.array_equal(core.state, eq.state(z=3.0)) and core.vehicle is sim.true_vehicle
    # Another vehicle file's vehicle: mismatched in the same way, initial glide solved again.
    other = v.replace(name='heavier', m_h=v.m_h + 0.5)
    core = sim.build(vehicle=other, seed=7)
    assert core.vehicle.m_h == other.m_h and core.vehicle.K_D == pytest.approx(1.2 * v.K_D)
    assert not np.array_equal(core.state, eq.state(z=3.0))


def test_the_controller_config_designs_for_the_initial_path():
    ctl = ControllerConfig.from_parameters({'glide_path.angle': 30.0, 'lqr.integral': [1, 1]},
                                           strict=True)
    core = ctl.build()
    assert math.degrees(core.eq.xi) == pytest.approx(30.0) and core.integral_gain.shape == (3, 2)
    assert np.array_equal(core.Q, PAPER_Q) and np.array_equal(core.R, PAPER_R)


def test_a_mission_config_with_a_bad_plan_does_not_fly():
    config = MissionConfig.from_parameters({'plan.top_depth': 30.0, 'plan.bottom_depth': 2.0})
    assert config.plan is None and 'depth limits inverted' in config.plan_error
    with pytest.raises(ConfigError, match='no valid plan'):
        config.build()
    ok = MissionConfig.from_parameters({'plan_file': str(
        SRC / 'glider_control' / 'plans' / 'sawtooth_plan.yaml')}, strict=True)
    assert ok.plan.yos == 3 and ok.rp3 == rogue().actuators.rp3_nominal
    assert ok.build().start()[0] == 'dive'


# -- parameter files ----------------------------------------------------------------------------
def test_node_parameters_reads_the_node_sections_later_files_winning(tmp_path):
    a = tmp_path / 'a.yaml'
    a.write_text('/**:\n  ros__parameters:\n    use_sim_time: true\n'
                 '/**/observer:\n  ros__parameters:\n    model: linear\n'
                 '    lockstep: {wait_for_commands: true, wait_timeout: 2.0}\n'
                 '/**/controller:\n  ros__parameters:\n    period: 0.2\n')
    b = tmp_path / 'b.yaml'
    b.write_text('/glider/observer:\n  ros__parameters:\n    model: extended\n'
                 '/other/observer:\n  ros__parameters:\n    model: nope\n')
    params = node_parameters([a, b], 'observer', ['lockstep.wait_timeout:=3', 'x:=.nan'])
    assert params['use_sim_time'] is True and params['model'] == 'extended'
    assert params['lockstep.wait_for_commands'] is True and params['lockstep.wait_timeout'] == 3
    assert math.isnan(params['x']) and 'period' not in params
    assert node_parameters([a, b], 'observer', namespace='/other')['model'] == 'nope'
    assert node_parameters(a, 'mission') == {'use_sim_time': True}


def test_bad_parameter_files_are_named(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**:\n  ros__parameters:\n    period: [0.1\n')
    with pytest.raises(ParameterFileError, match='bad.yaml is not valid YAML'):
        node_parameters(bad, 'controller')
    with pytest.raises(ParameterFileError, match='no such file'):
        node_parameters(tmp_path / 'none.yaml', 'controller')
    bad.write_bytes(b'\xff\xfe')
    with pytest.raises(ParameterFileError, match='cannot be read'):
        node_parameters(bad, 'controller')
    bad.write_text('[1, 2]\n')
    with pytest.raises(ParameterFileError, match='not a ROS parameter file'):
        node_parameters(bad, 'controller')


@pytest.mark.parametrize('cls, package, files, node', [
    (SimulatorConfig, 'glider_sim', ['simulator.yaml'], 'simulator'),
    (ObserverConfig, 'glider_estimator', ['observer.yaml'], 'observer'),
    (ControllerConfig, 'glider_control', ['controller.yaml'], 'controller'),
    (MissionConfig, 'glider_control', ['mission.yaml'], 'mission'),
])
def test_the_shipped_files_are_valid_strictly(cls, package, files, node):
    paths = [SRC / package / 'config' / f for f in files]
    if node in ('observer', 'controller'):
        paths.append(SRC / 'glider_control' / 'config' / 'sawtooth.yaml')
    config = cls.from_parameters(node_parameters(paths, node), strict=True)
    assert config.problems == ()


def test_demo_node_parameters_is_the_library_one():
    from glider_bringup import demo
    assert getattr(demo, 'node_parameters', node_parameters) is node_parameters


# -- one construction path ----------------------------------------------------------------------
CORES = ('SimulatorCore', 'SimulatorCore3D', 'SurfaceSimulatorCore', 'GlideObserver',
         'Navigator', 'FlightObserver', 'ControllerCore', 'HeadingController', 'MissionCore',
         'WaypointMission')
#: Where a core may be constructed: its config's factory, and the core's own tests.
FACTORIES = {'SimulatorCore': 'ros_ws/src/glider_sim/glider_sim/config.py',
             'SimulatorCore3D': 'ros_ws/src/glider_sim/glider_sim/config.py',
             'SurfaceSimulatorCore': 'ros_ws/src/glider_sim/glider_sim/config.py',
             'GlideObserver': 'ros_ws/src/glider_estimator/glider_estimator/config.py',
             'Navigator': 'ros_ws/src/glider_estimator/glider_estimator/navigation.py',
             'FlightObserver': 'ros_ws/src/glider_estimator/glider_estimator/flight.py',
             'ControllerCore': 'ros_ws/src/glider_control/glider_control/config.py',
             'HeadingController': 'ros_ws/src/glider_control/glider_control/config.py',
             'MissionCore': 'ros_ws/src/glider_control/glider_control/config.py',
             'WaypointMission': 'ros_ws/src/glider_control/glider_control/config.py'}
OWN_TESTS = {core: set() for core in CORES}
OWN_TESTS.update({'SimulatorCore': {'tests/test_node_cores.py'},
                  'GlideObserver': {'tests/test_node_cores.py'},
                  'ControllerCore': {'tests/test_node_cores.py'},
                  'MissionCore': {'tests/test_mission.py'}})


def test_one_construction_path():
    """No core constructor call outside its config's factory and the core's own tests."""
    pattern = re.compile(r'(?<![\w.])(?:\w+\.)?(' + '|'.join(CORES) + r')\(')
    roots = [REPO_ROOT / d for d in ('ros_ws/src', 'scripts', 'bench', 'tests')]
    found = {}
    for root in roots:
        for path in root.rglob('*.py'):
            rel = path.relative_to(REPO_ROOT).as_posix()
            for n, line in enumerate(path.read_text(encoding='utf-8').splitlines(), 1):
                code = line.split('#', 1)[0]
                if code.lstrip().startswith('class '):
                    continue
                for m in pattern.finditer(code):
                    found.setdefault(m.group(1), []).append((rel, n))
    stray = {core: [(f, n) for f, n in calls
                    if f != FACTORIES[core] and f not in OWN_TESTS[core]]
             for core, calls in found.items()}
    assert all(not v for v in stray.values()), stray
    for core in CORES:                  # the factory is found, so the search works
        assert any(f == FACTORIES[core] for f, _ in found.get(core, [])), core
