"""Vehicle files: ROGUE ships as the default, bad files are rejected naming the key."""

import math
import os
import subprocess
import sys

import pytest

from glider_dynamics import Vehicle, VehicleParameterError, rogue, rogue_path

HERE = os.path.dirname(os.path.abspath(__file__))
TEST_VEHICLE = os.path.join(HERE, 'data', 'testglider.yaml')


def test_import_without_rclpy():
    """glider_dynamics is ROS-free: it imports with rclpy made unimportable."""
    code = (
        'import sys\n'
        'class Block:\n'
        '    def find_spec(self, name, path=None, target=None):\n'
        '        if name.split(".")[0] in ("rclpy", "glider_msgs", "rosidl_runtime_py"):\n'
        '            raise ImportError("blocked " + name)\n'
        'sys.meta_path.insert(0, Block())\n'
        'import glider_dynamics, glider_dynamics.cli, glider_dynamics.paper\n'
        'v = glider_dynamics.rogue()\n'
        'assert not any(m.startswith("rclpy") for m in sys.modules)\n'
        'print(v.name)\n')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=False)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == 'ROGUE'


def test_rogue_matches_section_iii_c():
    v = rogue()
    assert (v.m, v.m_h, v.m_bar, v.m_f1, v.m_f3, v.J2) == (11.22, 8.22, 2.0, 2.0, 14.0, 0.1)
    assert (v.K_D0, v.K_D, v.K_L0, v.K_L, v.K_M0, v.K_M) == (18, 109, 0, 306, 0, -36.5)
    assert v.g == 9.81
    assert v.neutral_ballast == pytest.approx(1.0)
    assert os.path.isfile(rogue_path())


def test_round_trip_through_mapping():
    v = Vehicle.from_yaml(TEST_VEHICLE)
    assert Vehicle.from_mapping(v.to_mapping()) == v
    assert v.name == 'testglider' and v.K_L0 == 1.5


def _mapping():
    return rogue().to_mapping()


@pytest.mark.parametrize('mutate, key', [
    (lambda d: d.update(m_foo=1.0), 'm_foo'),
    (lambda d: d.pop('K_M'), 'K_M'),
    (lambda d: d.pop('actuators'), 'actuators'),
    (lambda d: d['actuators'].pop('u4_max'), 'actuators.u4_max'),
    (lambda d: d['actuators'].update(pump=1), 'actuators.pump'),
    (lambda d: d.update(m_h=-1.0), 'm_h'),
    (lambda d: d.update(m_f3=-0.5), 'm_f3'),
    (lambda d: d.update(m_bar=11.22), 'm_bar'),
    (lambda d: d.update(m_bar=20.0), 'm_bar'),
    (lambda d: d.update(J2=math.nan), 'J2'),
    (lambda d: d.update(K_L=math.inf), 'K_L'),
    (lambda d: d.update(g=0.0), 'g'),
    (lambda d: d.update(K_D='a lot'), 'K_D'),
    (lambda d: d.update(K_D=True), 'K_D'),
    (lambda d: d.update(m_bar=10 ** 400), 'm_bar'),      # a YAML integer beyond the floats
    (lambda d: d['actuators'].update(u4_max=-10 ** 400), 'actuators.u4_max'),
    (lambda d: d['actuators'].update(mb_min=2.5), 'actuators.mb_min'),
    (lambda d: d['actuators'].update(u1_max=0.0), 'actuators.u1_max'),
    (lambda d: d['actuators'].update(rp3_nominal=0.5), 'actuators.rp3_nominal'),
])
def test_bad_mapping_names_the_key(mutate, key):
    data = _mapping()
    mutate(data)
    with pytest.raises(VehicleParameterError) as err:
        Vehicle.from_mapping(data)
    assert err.value.key == key
    assert key.split('.')[-1] in str(err.value)
    assert isinstance(err.value, ValueError)


def test_bad_yaml_file(tmp_path):
    path = tmp_path / 'broken.yaml'
    path.write_text('m: [1, 2\n')
    with pytest.raises(VehicleParameterError, match='not valid YAML'):
        Vehicle.from_yaml(path)
    path.write_text('- just\n- a list\n')
    with pytest.raises(VehicleParameterError, match='must be a mapping'):
        Vehicle.from_yaml(path)
    with pytest.raises(VehicleParameterError, match='cannot read'):
        Vehicle.from_yaml(tmp_path / 'missing.yaml')
    with open(rogue_path(), encoding='utf-8') as stream:
        text = stream.read()
    path.write_text(text.replace('m_bar: 2.0', 'm_bar: 2' + '0' * 400))
    with pytest.raises(VehicleParameterError, match="'m_bar' must be finite"):
        Vehicle.from_yaml(path)
    for value in ('2' + '0' * 5000, '2024-13-45'):      # beyond what the YAML types hold
        path.write_text(text.replace('m_bar: 2.0', 'm_bar: ' + value))
        with pytest.raises(VehicleParameterError, match='has a value YAML cannot read'):
            Vehicle.from_yaml(path)
