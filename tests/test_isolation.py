"""Each test session runs in its own DDS domain: nodes in another domain are invisible."""

import os

import ros_testing
from glider_bringup.launcher import NodeSpec


# --- pure: choosing the domain ------------------------------------------------------------

def test_domain_from_seed_stays_in_range_and_skips_domain_0():
    values = {ros_testing.domain_from_seed(seed) for seed in range(1000)}
    assert values == set(range(ros_testing.MIN_DOMAIN_ID, ros_testing.MAX_DOMAIN_ID + 1))


def test_choose_domain_id_skips_busy_domains_and_honours_override():
    first = ros_testing.domain_from_seed(4242)
    busy = {first, ros_testing.next_domain(first)}
    chosen = ros_testing.choose_domain_id(4242, environ={}, is_free=lambda d: d not in busy)
    assert chosen == ros_testing.next_domain(first, 2)
    assert ros_testing.choose_domain_id(4242, environ={'GLIDER_TEST_DOMAIN_ID': '7'}) == 7


def test_other_domain_differs():
    for d in range(ros_testing.MIN_DOMAIN_ID, ros_testing.MAX_DOMAIN_ID + 1):
        other = ros_testing.other_domain(d)
        assert other != d
        assert ros_testing.MIN_DOMAIN_ID <= other <= ros_testing.MAX_DOMAIN_ID


def test_session_environment_is_isolated(ros_domain_id, ros_env):
    assert os.environ['ROS_DOMAIN_ID'] == str(ros_domain_id) == ros_env['ROS_DOMAIN_ID']
    assert ros_env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert ros_domain_id != 0
    assert 'ROS_STATIC_PEERS' not in ros_env


def test_the_session_uses_the_installed_fast_dds_timing(ros_env, monkeypatch):
    """Every session's processes read glider_bringup's profiles file (the timing it sets
    is measured in docs/performance.md), and a profiles file from outside is replaced."""
    import xml.etree.ElementTree as ET
    from glider_bringup import domains
    path = domains.dds_profiles_file()
    assert path and path.endswith('share/glider_bringup/config/fastdds.xml')
    assert all(ros_env[name] == path for name in domains.DDS_PROFILE_VARS)
    assert os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'] == path      # this process's nodes
    ns = {'d': 'http://www.eprosima.com'}
    root = ET.parse(path).getroot()
    beat = root.find('d:profiles/d:data_writer/d:times/d:heartbeatPeriod', ns)
    assert (beat.find('d:sec', ns).text, beat.find('d:nanosec', ns).text) == ('0', '100000000')
    outside = domains.isolated_ros_env(5, {'FASTRTPS_DEFAULT_PROFILES_FILE': '/elsewhere.xml'})
    assert outside['FASTRTPS_DEFAULT_PROFILES_FILE'] == path


# --- for real -------------------------------------------------------------------------------

def node_names(node):
    return {name for name, _ in node.get_node_names_and_namespaces()}


def test_node_in_another_domain_is_not_seen(launch, ros_node, ros_domain_id, ros_env,
                                            wait_until):
    other_id = ros_testing.other_domain(ros_domain_id)
    same = f'iso_same_{os.getpid()}'
    other = f'iso_other_{os.getpid()}'
    launch(NodeSpec('glider_sim', 'simulator', ['--ros-args', '-r', f'__node:={same}'],
                    name='same'),
           NodeSpec('glider_sim', 'simulator', ['--ros-args', '-r', f'__node:={other}'],
                    name='other', env={'ROS_DOMAIN_ID': str(other_id)}))
    here = ros_node(domain_id=ros_domain_id)
    there = ros_node(domain_id=other_id)

    # Both nodes are up and discoverable in their own domain ...
    wait_until(lambda: same in node_names(here), 30,
               message=f'{same} not discovered in domain {ros_domain_id}')
    wait_until(lambda: other in node_names(there), 30,
               message=f'{other} not discovered in domain {other_id}')
    # ... and stay invisible from the other one (observed over a window, not a sleep for
    # synchronisation: discovery of the visible nodes has already completed).
    try:
        wait_until(lambda: other in node_names(here) or same in node_names(there), 2.0)
    except AssertionError:
        pass
    else:
        raise AssertionError(f'cross-domain discovery: domain {ros_domain_id} sees '
                             f'{node_names(here)}, domain {other_id} sees {node_names(there)}')
    assert other not in node_names(here)
    assert same not in node_names(there)
