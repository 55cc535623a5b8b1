"""glider_bringup.launcher (``ros2 run glider_bringup launch``, scripts/launch_nodes.py):
CLI parsing and command resolution (pure), and the real thing: printing commands,
forwarding --ros-args, stopping children, reporting dead nodes."""

import os
import re
import signal
import subprocess
import sys
import textwrap

import pytest

from glider_bringup import launcher
from glider_bringup.launcher import CommandSpec, LaunchError, LaunchOptions, NodeSpec
from ros_testing import LAUNCHER, get_parameter, pid_alive, wait_for_node, wait_until


# --- pure functions: no ROS environment, no rclpy.init() ---------------------------------

@pytest.fixture
def fake_prefix(tmp_path):
    """An install prefix with package 'pkg' that has executable 'exe' (and a non-executable)."""
    prefix = tmp_path / 'prefix'
    (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages').mkdir(parents=True)
    (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / 'pkg').touch()
    (prefix / 'lib' / 'pkg').mkdir(parents=True)
    exe = prefix / 'lib' / 'pkg' / 'exe'
    exe.write_text('#!/bin/sh\n')
    exe.chmod(0o755)
    (prefix / 'lib' / 'pkg' / 'data.txt').write_text('')
    return prefix


def test_parse_several_nodes_with_their_own_args():
    options, specs = launcher.parse_args([
        '--ns', '/glider', '--sim-time', '--stop-timeout', '3',
        'glider_sim', 'simulator', '--ros-args', '-p', 'rate:=5.0',
        '+', 'glider_estimator', 'observer',
        '+', '--cmd', 'python3', 'probe.py', '--flag'])
    assert options.ns == '/glider' and options.sim_time and options.stop_timeout == 3.0
    assert specs == [NodeSpec('glider_sim', 'simulator', ['--ros-args', '-p', 'rate:=5.0']),
                     NodeSpec('glider_estimator', 'observer', []),
                     CommandSpec(['python3', 'probe.py', '--flag'])]
    assert specs[2].default_name == 'probe'


@pytest.mark.parametrize('argv, message', [
    ([], 'nothing to launch'),
    (['glider_sim'], "package 'glider_sim' needs an executable name"),
    (['glider_sim', 'simulator', '+'], 'node 2 is empty'),
    (['a', 'b', '+', '+', 'c', 'd'], 'node 2 is empty'),
    (['--cmd'], '--cmd needs a program'),
    (['--ns'], '--ns needs a value'),
    (['--ns', 'glider', 'a', 'b'], 'absolute namespace'),
    (['--ns', '/glider/', 'a', 'b'], "--ns '/glider/' is not a ROS namespace"),
    (['--ns', '/a//b', 'a', 'b'], "--ns '/a//b' is not a ROS namespace"),
    (['--ns', '/9x', 'a', 'b'], "--ns '/9x' is not a ROS namespace"),
    (['--ns', '/a b', 'a', 'b'], "--ns '/a b' is not a ROS namespace"),
    (['--stop-timeout', 'soon', 'a', 'b'], "not 'soon'"),
    (['--stop-timeout', 'nan', 'a', 'b'], "needs a finite number of seconds, not 'nan'"),
    (['--stop-timeout', 'inf', 'a', 'b'], "needs a finite number of seconds, not 'inf'"),
    (['--params-file', '/nonexistent.yaml', 'a', 'b'], 'no such file'),
    (['--frobnicate', 'a', 'b'], "unknown option '--frobnicate'"),
    (['a', 'b', '+', '--ns', '/x'], 'launcher options go before the first node'),
])
def test_parse_errors(argv, message):
    with pytest.raises(LaunchError, match=re.escape(message)):
        launcher.parse_args(argv)


@pytest.mark.parametrize('ns', ['/', '/glider', '/a_b/c9', '/_x/Y'])
def test_valid_namespaces_are_taken(ns):
    assert launcher.parse_args(['--ns', ns, 'a', 'b'])[0].ns == ns


def test_global_ros_args():
    assert launcher.global_ros_args() == []
    assert launcher.global_ros_args('/glider', True, ['/a.yaml']) == [
        '--ros-args', '-r', '__ns:=/glider', '-p', 'use_sim_time:=true',
        '--params-file', '/a.yaml']


def test_build_command_uses_ros2_run_when_a_ros2_cli_is_on_path(tmp_path):
    (tmp_path / 'ros2').write_text('#!/bin/sh\n')
    (tmp_path / 'ros2').chmod(0o755)
    spec = NodeSpec('glider_sim', 'simulator', ['--ros-args', '-r', 'a:=b'])
    command = launcher.build_command(spec, LaunchOptions(ns='/glider'),
                                     env={'PATH': str(tmp_path)})
    assert command == ['ros2', 'run', 'glider_sim', 'simulator', '--ros-args', '-r', 'a:=b',
                       '--ros-args', '-r', '__ns:=/glider']


def test_build_command_resolves_like_ros2_run_without_cli(fake_prefix, tmp_path):
    env = {'PATH': str(tmp_path / 'empty'),
           'AMENT_PREFIX_PATH': os.pathsep.join([str(tmp_path / 'nothing'), str(fake_prefix)])}
    command = launcher.build_command(NodeSpec('pkg', 'exe', ['x']),
                                     LaunchOptions(sim_time=True), env=env)
    assert command == [str(fake_prefix / 'lib' / 'pkg' / 'exe'), 'x',
                       '--ros-args', '-p', 'use_sim_time:=true']
    # --no-ros2 wins even with a ros2 on PATH; plain commands are left alone
    assert launcher.build_command(CommandSpec(['echo', 'hi']),
                                  LaunchOptions(ns='/x'), env=env) == ['echo', 'hi']


def test_build_command_errors_name_the_problem(fake_prefix):
    env = {'PATH': '', 'AMENT_PREFIX_PATH': str(fake_prefix)}
    with pytest.raises(LaunchError, match="package 'nopkg' not found on AMENT_PREFIX_PATH"):
        launcher.build_command(NodeSpec('nopkg', 'exe'), LaunchOptions(), env=env)
    with pytest.raises(LaunchError, match=r"no executable 'exe2' .*available: exe\)"):
        launcher.build_command(NodeSpec('pkg', 'exe2'), LaunchOptions(), env=env)


def test_unique_names_for_repeated_executables(fake_prefix):
    env = {'PATH': '', 'AMENT_PREFIX_PATH': str(fake_prefix)}
    group = launcher.LaunchGroup([NodeSpec('pkg', 'exe'), NodeSpec('pkg', 'exe')],
                                 env=env)
    assert list(group.command_lines) == ['exe', 'exe-2']


# --- the CLI, for real ----------------------------------------------------------------------

def run_cli(args, env, **kwargs):
    return subprocess.run([sys.executable, str(LAUNCHER), *args], env=env,
                          capture_output=True, text=True, timeout=60, **kwargs)


class CliLaunch:
    """The launcher CLI in the background; its output in a file."""

    def __init__(self, args, env, tmp_path):
        self.out_path = tmp_path / 'launcher.out'
        self.log_dir = tmp_path / 'logs'
        with open(self.out_path, 'w') as out:
            self.proc = subprocess.Popen(
                [sys.executable, str(LAUNCHER), '--log-dir', str(self.log_dir), *args],
                env=env, stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)

    @property
    def output(self):
        return self.out_path.read_text()

    def log(self, name):
        path = self.log_dir / f'{name}.log'
        return path.read_text() if path.exists() else ''

    def details(self):
        return self.output + ''.join(f'--- {n}:\n{self.log(n)}' for n in self.pids())

    def pids(self):
        return {m.group(1): int(m.group(2))
                for m in re.finditer(r'\[launch\] started (\S+) \(pid (\d+)', self.output)}

    def wait_logged(self, name, text, timeout=30):
        wait_until(lambda: text in self.log(name), timeout,
                   message=f'{name} did not log {text!r}:\n{self.details()}')

    def wait(self, timeout=60):
        return self.proc.wait(timeout=timeout)

    def kill(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        for pid in self.pids().values():
            if pid_alive(pid):
                os.killpg(pid, signal.SIGKILL)


@pytest.fixture
def cli(ros_env, ros_workspace, tmp_path):
    started = []

    def _cli(*args, env=None):
        launch = CliLaunch(args, env or ros_env, tmp_path)
        started.append(launch)
        return launch

    yield _cli
    for launch in started:
        launch.kill()
        print(launch.details())


def test_cli_usage_error_is_one_line_and_exit_2(ros_env, ros_workspace):
    result = run_cli(['glider_sim'], ros_env)
    assert result.returncode == 2
    assert result.stderr.count('\n') == 1 and result.stderr.startswith('launch: ')
    result = run_cli(['glider_sim', 'no_such_exe'], ros_env)
    assert result.returncode == 2
    assert result.stderr.startswith(
        "launch: no executable 'no_such_exe' in package 'glider_sim' (looked in "
        f"{ros_workspace}/glider_sim/lib/glider_sim; available: ")
    assert 'simulator' in result.stderr and result.stderr.count('\n') == 1


def test_cli_unusable_log_dir_is_one_line_and_exit_2(ros_env, tmp_path):
    taken = tmp_path / 'a_file'
    taken.write_text('')
    for log_dir, problem in ((taken, f'cannot create the log folder {taken}: '),
                             (taken / 'logs', f'cannot create the log folder {taken}/logs: ')):
        result = run_cli(['--log-dir', str(log_dir), '--cmd', 'true'], ros_env)
        assert result.returncode == 2, result.stderr
        assert result.stderr.startswith(f'launch: {problem}') and \
            result.stderr.count('\n') == 1, result.stderr
    (tmp_path / 'logs' / 'true.log').mkdir(parents=True)      # a log that cannot be written
    result = run_cli(['--log-dir', str(tmp_path / 'logs'), '--cmd', 'true'], ros_env)
    assert result.returncode == 2
    assert result.stderr == f"launch: cannot write the log {tmp_path / 'logs' / 'true.log'}: " \
        'Is a directory\n'


def test_cli_dry_run_prints_resolved_commands(ros_env, ros_workspace):
    result = run_cli(['--dry-run', '--no-ros2', '--ns', '/glider', 'glider_sim', 'simulator',
                      '+', 'glider_control', 'controller'], ros_env)
    assert result.returncode == 0, result.stderr
    assert result.stdout.splitlines() == [
        f'[launch] $ {ros_workspace}/glider_sim/lib/glider_sim/simulator '
        '--ros-args -r __ns:=/glider',
        f'[launch] $ {ros_workspace}/glider_control/lib/glider_control/controller '
        '--ros-args -r __ns:=/glider']


def test_cli_prints_commands_forwards_ros_args_and_stops_on_sigterm(cli, ros_node, tmp_path):
    params = tmp_path / 'params.yaml'
    params.write_text(textwrap.dedent('''\
        /**:
          ros__parameters:
            use_sim_time: true
        '''))
    launch = cli('--ns', '/glider', '--params-file', str(params),
                 'glider_sim', 'simulator',
                 '+', 'glider_estimator', 'observer', '--ros-args', '-r', '__node:=obs')
    probe = ros_node()
    # The namespace, the node remap and the parameters file all reached the nodes.
    wait_for_node(probe, '/glider/simulator', launch.details)
    wait_for_node(probe, '/glider/obs', launch.details)
    assert get_parameter(probe, '/glider/simulator', 'use_sim_time').bool_value is True
    assert get_parameter(probe, '/glider/obs', 'use_sim_time').bool_value is True
    out = launch.output
    assert f'[launch] $ {launcher.REPO_ROOT}/ros_ws/install/glider_sim/lib/glider_sim/' \
           f'simulator --ros-args -r __ns:=/glider --params-file {params}' in out
    assert '--ros-args -r __node:=obs --ros-args -r __ns:=/glider' in out
    pids = launch.pids()
    assert set(pids) == {'simulator', 'observer'} and all(map(pid_alive, pids.values()))

    launch.proc.send_signal(signal.SIGTERM)
    assert launch.wait(timeout=30) == 0, launch.details()
    out = launch.output
    assert '[launch] received SIGTERM: stopping all nodes' in out
    assert '[launch] stopping simulator (SIGINT)' in out
    assert '[launch] simulator stopped (exit code 0)' in out
    assert '[launch] observer stopped (exit code 0)' in out
    assert not any(map(pid_alive, pids.values()))


def test_cli_exits_nonzero_when_a_node_dies(cli, ros_node):
    launch = cli('--ns', '/dies', 'glider_sim', 'simulator', '+', 'glider_control', 'controller')
    probe = ros_node()
    wait_for_node(probe, '/dies/simulator', launch.details)
    wait_for_node(probe, '/dies/controller', launch.details)
    pids = launch.pids()
    os.kill(pids['controller'], signal.SIGKILL)
    assert launch.wait(timeout=30) == 1, launch.details()
    out = launch.output
    assert '[launch] controller died (killed by SIGKILL)' in out
    assert '[launch] stopping simulator (SIGINT)' in out
    assert '[launch] failed: controller died' in out
    assert not pid_alive(pids['simulator'])


def test_cli_names_the_log_of_a_child_that_dies_at_start(cli, tmp_path):
    launch = cli('--cmd', 'sh', '-c', 'echo bad config >&2; exit 3', '+', '--cmd', 'sleep', '60')
    assert launch.wait(timeout=30) == 1, launch.details()
    assert f"[launch] sh died (exit code 3), output in {tmp_path / 'logs' / 'sh.log'}" \
        in launch.output
    assert 'bad config' in launch.log('sh')


def test_cli_leaves_no_orphan_when_a_child_ends_before_its_children(cli):
    """Like a node whose `ros2 run` wrapper ended: what is left in the child's process
    group is stopped too (SIGINT first), not left running after the launcher."""
    wrapper = ('import subprocess; p = subprocess.Popen(["sleep", "300"]); '
               'print("child", p.pid, flush=True)')
    launch = cli('--cmd', sys.executable, '-c', wrapper, '+', '--cmd', 'sleep', '300')
    name = os.path.basename(sys.executable)
    assert launch.wait(timeout=30) == 0, launch.details()
    child = int(re.search(r'child (\d+)', launch.log(name)).group(1))
    try:
        assert not pid_alive(child), launch.details()
    finally:
        if pid_alive(child):
            os.kill(child, signal.SIGKILL)
    assert f'[launch] stopping what {name} left running (SIGINT' in launch.output


def test_a_group_found_empty_after_its_child_exited_is_never_signalled_again(monkeypatch):
    """Once a child has exited and its process group is empty, the kernel may give its id
    to another process (another test's node): the stop of a group started long before
    must not probe or signal that id again."""
    proc = launcher.ManagedProcess('true', ['true'], subprocess.Popen(
        ['true'], start_new_session=True))
    proc.popen.wait(timeout=30)
    assert proc.returncode == 0 and not proc.group_alive() and proc.group_gone
    sent = []
    monkeypatch.setattr(launcher.os, 'killpg', lambda pid, sig: sent.append((pid, sig)))
    proc.signal_group(signal.SIGKILL)
    assert not proc.group_alive() and proc.returncode == 0
    assert sent == []


def test_cli_stops_its_children_when_its_output_is_gone(ros_env, tmp_path):
    """`launch ... | tee log` and a Ctrl-C that ends tee as well: the launcher's next line
    meets a closed pipe. It still stops every child (it used to die on BrokenPipeError
    and leave them running)."""
    pidfile = tmp_path / 'child.pid'
    proc = subprocess.Popen(
        [sys.executable, str(LAUNCHER), '--cmd', 'sh', '-c',
         f'echo $$ > {pidfile}; exec sleep 300'],
        env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL)
    child = None
    try:
        assert proc.stdout.readline().startswith(b'[launch] $ sh -c')
        child = int(wait_until(lambda: pidfile.exists() and pidfile.read_text().strip(), 30))
        proc.stdout.close()                         # the reader is gone
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=60) == 0
        stderr = proc.stderr.read().decode()
        assert not pid_alive(child), stderr
        assert 'Traceback' not in stderr and 'Broken pipe' not in stderr, stderr
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        if child is not None and pid_alive(child):
            os.kill(child, signal.SIGKILL)
        proc.stderr.close()


def test_cli_node_with_bad_arguments_fails_the_launch(cli):
    launch = cli('glider_sim', 'simulator', '+',
                 'glider_control', 'controller', '--ros-args', '--no-such-ros-flag')
    assert launch.wait(timeout=30) == 1
    assert re.search(r'\[launch\] controller died \(exit code [1-9]', launch.output)


def test_cli_escalates_to_sigterm_for_a_child_ignoring_sigint(cli):
    stubborn = ('import signal, time; signal.signal(signal.SIGINT, signal.SIG_IGN); '
                'print("ready", flush=True); time.sleep(120)')
    launch = cli('--stop-timeout', '1', '--cmd', sys.executable, '-c', stubborn)
    name = os.path.basename(sys.executable)
    launch.wait_logged(name, 'ready')
    pid = launch.pids()[name]
    launch.proc.send_signal(signal.SIGINT)
    assert launch.wait(timeout=30) == 1
    out = launch.output
    assert f'[launch] {name} still running: sending SIGTERM' in out
    assert f'[launch] failed: {name} did not stop cleanly' in out
    assert not pid_alive(pid)


def test_cli_finished_command_stops_the_rest_and_succeeds(cli, tmp_path):
    # The command finishes once the simulator is up: a SIGINT to a Python process that is
    # still importing ends it with a KeyboardInterrupt traceback (exit 1), which is not a
    # clean stop and not what this test is about.
    up = f"until grep -q 'lockstep pacing' {tmp_path / 'logs' / 'simulator.log'} 2>/dev/null; " \
        'do sleep 0.05; done'
    launch = cli('glider_sim', 'simulator', '+', '--cmd', 'bash', '-c', up)
    assert launch.wait(timeout=60) == 0, launch.details()
    assert '[launch] bash finished (exit code 0)' in launch.output
    assert 'simulator stopped (exit code 0)' in launch.output


def test_cli_runs_ros2_run_when_a_ros2_cli_is_on_path(cli, ros_env, ros_node, tmp_path):
    """With a `ros2` on PATH the launcher runs `ros2 run PKG EXE ...` (a stand-in here)."""
    bindir = tmp_path / 'bin'
    bindir.mkdir()
    fake = bindir / 'ros2'
    fake.write_text(textwrap.dedent('''\
        #!/usr/bin/env bash
        # Stand-in for `ros2 run PKG EXE ARGS`: resolve like ament_index and exec.
        [ "$1" = run ] || { echo "fake ros2: only 'run' is supported" >&2; exit 2; }
        pkg=$2 exe=$3
        shift 3
        IFS=: read -ra prefixes <<< "$AMENT_PREFIX_PATH"
        for p in "${prefixes[@]}"; do
            if [ -f "$p/share/ament_index/resource_index/packages/$pkg" ]; then
                echo "fake ros2: exec $p/lib/$pkg/$exe $*"
                exec "$p/lib/$pkg/$exe" "$@"
            fi
        done
        echo "fake ros2: package $pkg not found" >&2
        exit 1
        '''))
    fake.chmod(0o755)
    env = dict(ros_env, PATH=f'{bindir}{os.pathsep}{ros_env["PATH"]}')
    launch = cli('--ns', '/viacli', '--sim-time', 'glider_sim', 'simulator', env=env)
    probe = ros_node()
    wait_for_node(probe, '/viacli/simulator', launch.details)
    assert get_parameter(probe, '/viacli/simulator', 'use_sim_time').bool_value is True
    assert ('[launch] $ ros2 run glider_sim simulator --ros-args -r __ns:=/viacli '
            '-p use_sim_time:=true') in launch.output
    assert 'fake ros2: exec ' in launch.log('simulator')
    launch.proc.send_signal(signal.SIGINT)
    assert launch.wait(timeout=30) == 0, launch.details()


def test_api_group_stops_children_and_reports_clean(launch, ros_node):
    group = launch(NodeSpec('glider_sim', 'simulator', ['--ros-args', '-r', '__node:=api_sim']))
    wait_for_node(ros_node(), '/api_sim',
                  lambda: group.output('simulator'))
    pid = group.processes['simulator'].pid
    assert group.stop() is True
    assert not pid_alive(pid)
    assert group.processes['simulator'].returncode == 0
