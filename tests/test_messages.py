"""glider_msgs: definitions, serialization, and a pub/sub + service round trip of every
type between two processes started by the launcher."""

import math
import subprocess
import sys

import pytest

import ros_testing

EXPECTED_MESSAGES = {
    'Pitch': ['header', 'theta', 'variance'],
    'MovingMass': ['header', 'rp1', 'rp3', 'variance_rp1', 'variance_rp3'],
    'Ballast': ['header', 'mb', 'variance'],
    'Depth': ['header', 'z', 'variance'],
    'ActuatorCommand': ['header', 'u1', 'u3', 'u4', 'roll_angle', 'rudder', 'mass_mode', 'rp1',
                        'rp3'],
    'GlidePath': ['header', 'xi_d', 'v_d', 'rp3_d', 'mode'],
    'GliderState': ['header', 'x', 'z', 'theta', 'omega2', 'v1', 'v3', 'rp1', 'rp3', 'pp1',
                    'pp3', 'mb', 'covariance'],
    'PositionFix': ['header', 'x', 'variance', 'y', 'variance_y'],
    'StepMeasurements': ['header', 'measurements'],
    'Heading': ['header', 'heading', 'variance'],
    'Roll': ['header', 'roll', 'variance'],
    'Course': ['header', 'course', 'active'],
    'Navigation': ['header', 'x', 'y', 'z', 'variance_x', 'variance_y', 'heading',
                   'heading_rate', 'variance_heading', 'roll', 'speed', 'current_x',
                   'current_y', 'current_valid', 'fixes', 'at_surface'],
    'MissionProgress': ['header', 'leg', 'waypoint', 'phase', 'distance_to_go', 'bearing',
                        'cross_track', 'speed_made_good', 'eta'],
    'WaterDensity': ['header', 'rho', 'variance'],
    'BuoyancyChange': ['header', 'volume', 'variance'],
}
EXPECTED_SERVICES = ['SetGlidePath']


@pytest.fixture
def samples(ros_workspace):
    import msg_samples
    return msg_samples


def test_generated_interfaces_are_exactly_the_documented_ones(samples):
    messages, services = samples.interfaces()
    assert messages == sorted(EXPECTED_MESSAGES)
    assert services == EXPECTED_SERVICES


@pytest.mark.parametrize('name', sorted(EXPECTED_MESSAGES))
def test_message_fields_and_types(samples, name):
    fields = samples.message_class(name).get_fields_and_field_types()
    assert list(fields) == EXPECTED_MESSAGES[name]
    assert fields['header'] == 'std_msgs/Header'
    for field in EXPECTED_MESSAGES[name][1:]:
        expected = {'covariance': 'sequence<double>', 'measurements': 'uint32',
                    'mode': 'uint8', 'active': 'boolean', 'current_valid': 'boolean',
                    'at_surface': 'boolean', 'fixes': 'uint32', 'leg': 'uint32',
                    'waypoint': 'string', 'phase': 'string', 'mass_mode': 'uint8'}.get(
                        field, 'double')
        assert fields[field] == expected, field


def test_set_glide_path_service_definition(samples):
    cls = samples.service_class('SetGlidePath')
    assert cls.Request.get_fields_and_field_types() == {'path': 'glider_msgs/GlidePath'}
    assert cls.Response.get_fields_and_field_types() == {'success': 'boolean',
                                                         'message': 'string'}


@pytest.mark.parametrize('name', sorted(EXPECTED_MESSAGES))
def test_serialization_round_trip_without_rclpy_init(samples, name):
    from rclpy.serialization import deserialize_message, serialize_message
    cls = samples.message_class(name)
    msg = samples.fill(cls(), seed=3.0)
    assert msg != cls()
    assert deserialize_message(serialize_message(msg), cls) == msg


def test_glider_state_covariance_is_11x11_row_major_and_empty_by_default(samples):
    from glider_msgs.msg import GliderState
    assert len(GliderState().covariance) == 0
    state_fields = EXPECTED_MESSAGES['GliderState'][1:-1]
    assert len(state_fields) == 11
    cov = [float(10 * i + j) for i in range(11) for j in range(11)]
    msg = GliderState(covariance=cov)
    # entry (i, j) at i * 11 + j, i/j in the field order x, z, theta, ..., mb
    assert msg.covariance[state_fields.index('theta') * 11 + state_fields.index('mb')] == 20 + 10


def test_glide_path_convention_negative_is_downward(samples):
    from glider_msgs.msg import GlidePath
    path = GlidePath(xi_d=math.radians(-30.0), v_d=0.3, rp3_d=0.05)
    assert path.xi_d < 0


def test_every_type_round_trips_between_two_launched_processes(launch, samples):
    from glider_bringup.launcher import CommandSpec
    ns = '/msgtest'
    echo = CommandSpec([sys.executable, str(ros_testing.TEST_NODES_DIR / 'msg_echo.py'),
                        '--ros-args', '-r', f'__ns:={ns}'])
    check = CommandSpec([sys.executable, str(ros_testing.TEST_NODES_DIR / 'msg_check.py'),
                         '--timeout', '30', '--ros-args', '-r', f'__ns:={ns}'])
    lines = []
    group = launch(echo, check, echo=lines.append)
    assert lines[0].startswith('[launch] $ ') and 'msg_echo.py' in lines[0]
    code = group.wait_for_exit('msg_check', timeout=90)
    out = group.output('msg_check')
    assert code == 0, out
    messages, services = samples.interfaces()
    for name in messages + services:
        assert f'msg_check: OK {name}' in out
    n = len(EXPECTED_MESSAGES)
    assert f'msg_check: all {n} message types and 1 service(s) round-tripped' in out
    assert group.processes['msg_echo'].returncode is None, 'msg_echo died'
    assert group.stop() is True
    assert f'echoing {len(EXPECTED_MESSAGES)} message types' in group.output('msg_echo')


def test_messages_work_after_sourcing_only_install_setup_bash(
        repo_root, ros_workspace, ros_domain_id):
    """A shell without env.sh: `source ros_ws/install/setup.bash` alone is enough."""
    script = r'''
source ros_ws/install/setup.bash
python - <<'PY'
import rclpy
from rclpy.context import Context
from rclpy.serialization import deserialize_message, serialize_message
from glider_msgs.msg import GliderState
from glider_msgs.srv import SetGlidePath
state = GliderState(theta=0.25, covariance=[1.0] * 121)
assert deserialize_message(serialize_message(state), GliderState) == state
ctx = Context()
rclpy.init(context=ctx)
node = rclpy.create_node('setup_bash_probe', context=ctx)
node.create_publisher(GliderState, 'truth/state', 1)
node.create_client(SetGlidePath, 'control/set_glide_path')
print('OK', rclpy.get_rmw_implementation_identifier())
node.destroy_node()
ctx.try_shutdown()
PY
'''
    env = {'PATH': '/usr/local/bin:/usr/bin:/bin', 'HOME': '/tmp',
           'ROS_DOMAIN_ID': str(ros_domain_id),
           'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    result = subprocess.run(['bash', '-c', script], cwd=repo_root, env=env,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
    assert result.stdout.strip().endswith('OK rmw_fastrtps_cpp')
