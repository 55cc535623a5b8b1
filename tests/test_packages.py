"""Packaging of the workspace: manifests, dependencies, installed executables and config."""

import configparser
import re

import pytest

from ros_testing import REPO_ROOT

SRC = REPO_ROOT / 'ros_ws' / 'src'
NODE_PACKAGES = {'glider_sim': 'simulator', 'glider_estimator': 'observer',
                 'glider_control': 'controller'}
MY_PACKAGES = ['glider_msgs', *NODE_PACKAGES, 'glider_bringup']
BRINGUP_EXECUTABLES = ('launch', 'compose', 'demo', 'plot_bag', 'plot_plan_view',
                       'live_view_figure', 'real_flight', 'speed_through_water')


def manifest(pkg):
    from catkin_pkg.package import parse_package
    return parse_package(str(SRC / pkg / 'package.xml'))  # validates it, too


def names(deps):
    return {d.name for d in deps}


@pytest.mark.parametrize('pkg', MY_PACKAGES)
def test_manifest_is_valid_format_3_apache(pkg):
    package = manifest(pkg)
    assert package.package_format == 3
    assert package.name == pkg
    assert package.licenses == ['Apache-2.0']
    assert [m.email for m in package.maintainers] == ['maintainers@glider-ros.org']


def test_glider_msgs_is_a_rosidl_package():
    package = manifest('glider_msgs')
    assert package.get_build_type() == 'ament_cmake'
    assert {'ament_cmake', 'rosidl_default_generators'} <= names(package.buildtool_depends)
    assert 'rosidl_default_runtime' in names(package.exec_depends)
    assert 'rosidl_interface_packages' in [g.name for g in package.member_of_groups]


@pytest.mark.parametrize('pkg', NODE_PACKAGES)
def test_node_packages_depend_on_model_and_messages(pkg):
    package = manifest(pkg)
    assert package.get_build_type() == 'ament_python'
    assert {'rclpy', 'glider_dynamics', 'glider_msgs'} <= names(package.exec_depends)


def test_controller_does_not_depend_on_the_simulator():
    package = manifest('glider_control')
    all_deps = (package.build_depends + package.exec_depends + package.build_export_depends
                + package.test_depends + package.buildtool_depends)
    assert 'glider_sim' not in names(all_deps)
    for source in (SRC / 'glider_control').rglob('*.py'):
        assert not re.search(r'^\s*(from|import)\s+glider_sim\b', source.read_text(), re.M), \
            f'{source} imports glider_sim'


@pytest.mark.parametrize('pkg', NODE_PACKAGES)
def test_setup_cfg_installs_scripts_where_ros2_run_looks(pkg):
    config = configparser.ConfigParser()
    config.read(SRC / pkg / 'setup.cfg')
    assert config['develop']['script_dir'] == f'$base/lib/{pkg}'
    assert config['install']['install_scripts'] == f'$base/lib/{pkg}'
    assert (SRC / pkg / 'resource' / pkg).is_file()


@pytest.mark.parametrize('pkg, exe', NODE_PACKAGES.items())
def test_installed_executable_marker_and_config(ros_workspace, pkg, exe):
    prefix = ros_workspace / pkg
    assert (prefix / 'lib' / pkg / exe).is_file()
    assert (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / pkg).is_file()
    configs = sorted(p.name for p in (prefix / 'share' / pkg / 'config').iterdir())
    assert f'{exe}.yaml' in configs


@pytest.mark.parametrize('pkg, exe', NODE_PACKAGES.items())
def test_config_files_are_ros_parameter_files(pkg, exe):
    import yaml
    for path in (SRC / pkg / 'config').glob('*.yaml'):
        data = yaml.safe_load(path.read_text())
        assert isinstance(data, dict) and data, path
        for node, section in data.items():
            assert 'ros__parameters' in section, f'{path}: {node} has no ros__parameters'


def test_bringup_package_installs_its_commands(ros_workspace):
    """glider_bringup: ament_python, depends on the node packages it starts and composes,
    installs its console entry points where ``ros2 run`` looks; scripts/ has wrappers only."""
    package = manifest('glider_bringup')
    assert package.get_build_type() == 'ament_python'
    assert {'glider_sim', 'glider_estimator', 'glider_control', 'glider_bag', 'glider_ros',
            'glider_dynamics', 'rclpy'} <= names(package.exec_depends)
    config = configparser.ConfigParser()
    config.read(SRC / 'glider_bringup' / 'setup.cfg')
    assert config['install']['install_scripts'] == '$base/lib/glider_bringup'
    lib = ros_workspace / 'glider_bringup' / 'lib' / 'glider_bringup'
    assert sorted(p.name for p in lib.iterdir()) == sorted(BRINGUP_EXECUTABLES)
    for path in (REPO_ROOT / 'scripts').glob('*.py'):
        code = [line for line in path.read_text().splitlines()
                if line.strip() and not line.startswith(('#', '"""', 'import ', 'from '))]
        assert code == ['sys.exit(main())'], f'{path} is more than a wrapper'
