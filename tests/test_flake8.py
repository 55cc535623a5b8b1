"""Style: flake8 (config in .flake8, 99 columns) over the workspace sources, scripts,
benchmarks and tests."""

import configparser
import subprocess
import sys

from ros_testing import REPO_ROOT


def test_flake8_config_is_99_columns():
    config = configparser.ConfigParser()
    config.read(REPO_ROOT / '.flake8')
    assert config['flake8']['max-line-length'] == '99'


def test_flake8_clean():
    result = subprocess.run(
        [sys.executable, '-m', 'flake8', 'ros_ws/src', 'scripts', 'bench', 'tests'],
        cwd=REPO_ROOT, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, f'flake8 found problems:\n{result.stdout}{result.stderr}'
