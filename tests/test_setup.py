"""scripts/setup.sh and scripts/env.sh: clear one-line failures for missing prerequisites,
fast idempotent reruns, and environments that work from any directory."""

import os
import shutil
import subprocess
import sys

import pytest

from ros_testing import REPO_ROOT

SETUP = REPO_ROOT / 'scripts' / 'setup.sh'
ENV_SH = REPO_ROOT / 'scripts' / 'env.sh'


def run_setup(env, *args, timeout=60):
    return subprocess.run(['bash', str(SETUP), *args], env=env, capture_output=True,
                          text=True, timeout=timeout, stdin=subprocess.DEVNULL)


def base_env(**overrides):
    env = {k: v for k, v in os.environ.items()
           if k not in ('CMAKE_COMMAND', 'CC', 'CXX', 'GLIDER_PYTHON', 'GLIDER_SETUP_FORCE')}
    env.update(overrides)
    return env


def path_without(tmp_path, tool):
    """PATH equal to the current one, minus every ``tool`` on it (dirs are shadowed with
    symlink farms that lack it)."""
    parts = []
    for n, entry in enumerate(os.environ['PATH'].split(os.pathsep)):
        if not entry or not os.path.isdir(entry):
            continue
        if not os.path.exists(os.path.join(entry, tool)):
            parts.append(entry)
            continue
        shadow = tmp_path / f'path{n}'
        shadow.mkdir()
        for name in os.listdir(entry):
            if name != tool:
                os.symlink(os.path.join(entry, name), shadow / name)
        parts.append(str(shadow))
    path = os.pathsep.join(parts)
    assert shutil.which(tool, path=path) is None
    return path


def assert_one_clear_line(result, expected):
    assert result.returncode != 0
    assert result.stdout == ''
    assert result.stderr == expected + '\n'
    assert 'CMake Error' not in result.stderr and 'Traceback' not in result.stderr


def stamps():
    paths = [REPO_ROOT / '.venv' / '.glider-requirements.stamp',
             REPO_ROOT / 'ros_ws' / 'build' / '.glider-workspace.stamp']
    return {p: p.stat().st_mtime_ns for p in paths if p.exists()}


def test_missing_cmake_on_path_is_one_line_naming_the_fix(tmp_path):
    before = stamps()
    result = run_setup(base_env(PATH=path_without(tmp_path, 'cmake')))
    assert_one_clear_line(
        result, "setup.sh: cmake not found ('cmake'): install it with 'apt-get install cmake'")
    assert stamps() == before, 'a failed prerequisite check must not touch anything'


def test_missing_cmake_via_cmake_command_override():
    result = run_setup(base_env(CMAKE_COMMAND='/nonexistent/cmake'))
    assert_one_clear_line(
        result,
        "setup.sh: cmake not found ('/nonexistent/cmake'): install it with "
        "'apt-get install cmake'")


def test_missing_python_311():
    result = run_setup(base_env(GLIDER_PYTHON='/nonexistent/python3.11'))
    assert_one_clear_line(
        result,
        "setup.sh: Python 3.11 not found ('/nonexistent/python3.11'): install it with "
        "'apt-get install python3.11 python3.11-venv python3.11-dev' (or pyenv), or set "
        "GLIDER_PYTHON=/path/to/python3.11")


def test_wrong_python_version(tmp_path):
    fake = tmp_path / 'python3.10'
    fake.write_text('#!/bin/sh\n'
                    'case "$*" in *platform*) echo 3.10.12; exit 0 ;; esac\n'
                    'exit 1\n')
    fake.chmod(0o755)
    result = run_setup(base_env(GLIDER_PYTHON=str(fake)))
    assert_one_clear_line(
        result,
        f"setup.sh: '{fake}' is Python 3.10.12, but the ROS 2 wheels need Python 3.11: "
        "install python3.11 or set GLIDER_PYTHON=/path/to/python3.11")


def test_missing_c_compiler():
    result = run_setup(base_env(CC='/nonexistent/cc'))
    assert_one_clear_line(
        result,
        "setup.sh: C compiler not found (/nonexistent/cc): install one with "
        "'apt-get install build-essential'")


def test_bad_argument_is_usage_error():
    result = run_setup(base_env(), '--frobnicate')
    assert result.returncode == 2
    assert result.stderr.count('\n') == 1
    assert result.stderr.startswith("setup.sh: unknown argument '--frobnicate'")


def test_rerun_changes_nothing():
    """Once set up, setup.sh only checks its stamps: it installs and builds nothing. How
    long that takes (acceptance: well under 30 s) is bench/setup_rerun.py's
    ``setup_rerun_s``, not a timed test."""
    check = run_setup(base_env(), '--check')
    if check.returncode == 3:
        pytest.skip('sources changed since the last setup.sh (someone is editing): '
                    + check.stdout.strip().replace('\n', '; '))
    assert check.returncode == 0, check.stdout + check.stderr
    before = stamps()
    assert len(before) == 2, before
    result = run_setup(base_env())
    assert result.returncode == 0, result.stdout + result.stderr
    assert 'Python environment up to date' in result.stdout
    assert 'workspace up to date' in result.stdout
    assert 'colcon' not in result.stdout
    assert stamps() == before, 'a rerun must not rebuild or reinstall anything'


def clean_shell_env():
    return {'PATH': '/usr/local/bin:/usr/bin:/bin', 'HOME': os.environ.get('HOME', '/tmp'),
            'ROS_DOMAIN_ID': os.environ.get('ROS_DOMAIN_ID', '0'),
            'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}


def test_env_sh_from_any_directory_under_set_u(tmp_path, ros_workspace):
    script = f'''
set -euo pipefail
cd /
source {ENV_SH}
cd {tmp_path}
echo "VENV=$VIRTUAL_ENV"
echo "RMW=$RMW_IMPLEMENTATION"
echo "ROOT=$GLIDER_ROOT"
python - <<'PY'
import sys
import rclpy
import glider_msgs.msg
import glider_sim, glider_estimator, glider_control
from ament_index_python.packages import get_package_prefix
for pkg, exe in [('glider_sim', 'simulator'), ('glider_estimator', 'observer'),
                 ('glider_control', 'controller')]:
    print('EXE', f'{{get_package_prefix(pkg)}}/lib/{{pkg}}/{{exe}}')
print('PY', sys.executable)
PY
'''
    result = subprocess.run(['bash', '-c', script], env=clean_shell_env(),
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stdout + result.stderr
    out = result.stdout.splitlines()
    assert f'VENV={REPO_ROOT}/.venv' in out
    assert 'RMW=rmw_fastrtps_cpp' in out
    assert f'ROOT={REPO_ROOT}' in out
    assert f'PY {REPO_ROOT}/.venv/bin/python' in out
    for pkg, exe in [('glider_sim', 'simulator'), ('glider_estimator', 'observer'),
                     ('glider_control', 'controller')]:
        path = f'{ros_workspace}/{pkg}/lib/{pkg}/{exe}'
        assert f'EXE {path}' in out
        assert os.access(path, os.X_OK)


def test_env_sh_without_setup_names_the_fix(tmp_path):
    fake_root = tmp_path / 'clone'
    (fake_root / 'scripts').mkdir(parents=True)
    shutil.copy(ENV_SH, fake_root / 'scripts' / 'env.sh')
    result = subprocess.run(['bash', '-c', f'source {fake_root}/scripts/env.sh'],
                            env=clean_shell_env(), capture_output=True, text=True, timeout=30)
    assert result.returncode == 1
    assert result.stderr == (f'env.sh: no Python environment at {fake_root}/.venv: run '
                             f'{fake_root}/scripts/setup.sh first\n')


def test_venv_is_python_311_with_pinned_requirements():
    result = subprocess.run([str(REPO_ROOT / '.venv' / 'bin' / 'python'), '-m', 'pip', 'check'],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
    assert sys.version_info[:2] == (3, 11)
    pins = {}
    for line in (REPO_ROOT / 'requirements.txt').read_text().splitlines():
        line = line.split('#', 1)[0].strip()
        if line:
            assert '==' in line, f'not pinned exactly: {line}'
            name, version = line.split('==')
            pins[name.split('[')[0].lower()] = version
    from importlib.metadata import version
    for name, pinned in pins.items():
        assert version(name) == pinned, name
