"""Start several ROS 2 nodes the way a user would from a script, and stop them cleanly.

Usage (``ros2 run glider_bringup launch``, or ``scripts/launch_nodes.py``)::

    launch [OPTIONS] NODE [+ NODE ...]

Each NODE is one of::

    PKG EXE [ARG ...]          a package executable: run as `ros2 run PKG EXE ARG ...` when a
                               ros2 CLI is on PATH, else as the executable `ros2 run` resolves,
                               <prefix>/lib/PKG/EXE ARG ... with <prefix> the first entry of
                               AMENT_PREFIX_PATH that has PKG (ros_ws/install/PKG once
                               scripts/env.sh is sourced)
    --cmd PROGRAM [ARG ...]    a plain command, run exactly as given (e.g. a test script)

NODEs are separated by a lone ``+``. Everything after ``PKG EXE`` (or ``PROGRAM``) up to the
next ``+`` goes to that process unchanged, including its own ``--ros-args`` block.

Options (before the first NODE); the ROS ones are appended to every package node as one
extra ``--ros-args`` block (plain commands get nothing added)::

    --ns NS              push every package node into namespace NS   (-r __ns:=NS)
    --sim-time           use the simulation clock /clock              (-p use_sim_time:=true)
    --params-file FILE   load a parameters file, repeatable          (--params-file FILE)
    --log-dir DIR        write each process's stdout+stderr to DIR/NAME.log instead of the
                         terminal
    --stop-timeout SEC   after SIGINT, wait this long before SIGTERM (and as long again
                         before SIGKILL); default 30: it must cover the nodes' final
                         outputs (a bag finalized, a CSV and summary written)
    --no-ros2            never use a ros2 CLI, even if one is on PATH
    --dry-run            print the command lines and exit
    -h, --help           show this help

Example::

    launch --ns /glider --sim-time \\
        glider_sim simulator --ros-args --params-file cfg/sim.yaml \\
        + glider_estimator observer \\
        + glider_control controller --ros-args -r control/command:=cmd

Behaviour: every command line is printed (``[launch] $ ...``) before it is started. Each
child runs in its own process group. On Ctrl-C, SIGTERM or SIGHUP the launcher sends
SIGINT to every child, escalates to SIGTERM and then SIGKILL for those still running after
--stop-timeout (just before SIGKILL it sends SIGUSR1, on which a glider node writes the
stack of each of its threads to its output), and exits; a second Ctrl-C skips straight to
SIGKILL. A stop waits for each child's whole process group (and stops what a child that
ended left in it), so no process is left behind. When a child exits on its own the launcher
stops the others; one that died is reported with the path of its log.

Exit status: 0 when every child stopped cleanly on request or exited with status 0 on its
own; 1 when a child died (non-zero status or killed by a signal it did not get from the
launcher) or had to be force-stopped; 2 for bad usage or an executable that cannot be found.

Python API (standard library only)::

    from glider_bringup.launcher import NodeSpec, CommandSpec, LaunchGroup
    with LaunchGroup([NodeSpec('glider_sim', 'simulator'),
                      CommandSpec(['python3', 'probe.py'], name='probe')],
                     ns='/glider', sim_time=True, log_dir='runs/x/logs') as group:
        code = group.wait_for_exit('probe', timeout=30)
    # leaving the block stops the rest; group.stopped_cleanly tells how it went
"""

import math
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, List, Mapping, Optional, Sequence, Union


def _checkout() -> Optional[Path]:
    """The repository checkout this module is built from (``ros_ws/src`` under it), found
    from its source path (a ``--symlink-install`` links to the sources) or the current
    folder; None when neither is in one. Only for the hints of :func:`find_executable`."""
    for start in (Path(__file__).resolve(), Path.cwd().resolve()):
        for folder in (start, *start.parents):
            if (folder / 'ros_ws' / 'src').is_dir():
                return folder
    return None


#: The repository checkout, if any (see :func:`_checkout`).
REPO_ROOT = _checkout()
#: Grace after SIGINT [s]; the glider nodes finish their outputs within it (they treat
#: SIGTERM as SIGINT, so the escalation gives them twice this before SIGKILL).
DEFAULT_STOP_TIMEOUT = 30.0
POLL_INTERVAL = 0.05
#: Sent to a child that is still running after SIGTERM, just before SIGKILL: the glider
#: nodes write every thread's Python stack on it (glider_ros.node_tools.spin); a command
#: without a handler for it just ends there.
STACKS_SIGNAL = signal.SIGUSR1
#: How long [s] a child gets to write its stacks before SIGKILL.
STACKS_WAIT = 1.0
# Exit statuses that count as a clean stop after the launcher sent SIGINT (or SIGTERM):
# 0, killed by that very signal, or the shell convention 128 + signal.
CLEAN_STOP_CODES = {0, -signal.SIGINT, 128 + signal.SIGINT, -signal.SIGTERM,
                    128 + signal.SIGTERM}


#: A valid absolute ROS namespace (rmw_validate_namespace): ``/`` or ``/name[/name...]``.
NAMESPACE = re.compile(r'/|(/[A-Za-z_][A-Za-z0-9_]*)+')


class LaunchError(Exception):
    """A problem that prevents launching (bad usage, executable not found)."""


@dataclass
class NodeSpec:
    """A package executable, started like ``ros2 run package executable *args``."""

    package: str
    executable: str
    args: Sequence[str] = ()
    name: Optional[str] = None
    env: Optional[Mapping[str, str]] = None  # extra environment variables for this child

    @property
    def default_name(self) -> str:
        return self.executable


@dataclass
class CommandSpec:
    """A plain command line, run exactly as given."""

    argv: Sequence[str]
    name: Optional[str] = None
    env: Optional[Mapping[str, str]] = None

    @property
    def default_name(self) -> str:
        if not self.argv:
            raise LaunchError('empty command')
        prog = Path(self.argv[0]).name
        if prog.startswith('python') and len(self.argv) > 1 and not self.argv[1].startswith('-'):
            prog = Path(self.argv[1]).stem
        return prog


Spec = Union[NodeSpec, CommandSpec]


@dataclass
class LaunchOptions:
    """Options applied to every package node, plus launcher behaviour."""

    ns: Optional[str] = None
    sim_time: bool = False
    params_files: Sequence[str] = ()
    stop_timeout: float = DEFAULT_STOP_TIMEOUT
    use_ros2_cli: Optional[bool] = None  # None: use it when `ros2` is on PATH
    log_dir: Optional[str] = None
    dry_run: bool = False


def global_ros_args(ns: Optional[str] = None, sim_time: bool = False,
                    params_files: Sequence[str] = ()) -> List[str]:
    """The ``--ros-args`` block that the launcher appends to every package node."""
    args: List[str] = []
    if ns:
        args += ['-r', f'__ns:={ns}']
    if sim_time:
        args += ['-p', 'use_sim_time:=true']
    for path in params_files:
        args += ['--params-file', str(path)]
    return ['--ros-args'] + args if args else []


def package_prefix(package: str, ament_prefix_path: Optional[str]) -> Optional[Path]:
    """First prefix on AMENT_PREFIX_PATH that registers ``package`` (as ament_index does)."""
    for prefix in (ament_prefix_path or '').split(os.pathsep):
        if prefix and (Path(prefix) / 'share' / 'ament_index' / 'resource_index' / 'packages'
                       / package).is_file():
            return Path(prefix)
    return None


def find_executable(package: str, executable: str,
                    ament_prefix_path: Optional[str]) -> Path:
    """Resolve ``<prefix>/lib/<package>/<executable>`` like ``ros2 run`` does."""
    prefix = package_prefix(package, ament_prefix_path)
    if prefix is None:
        hint = ''
        if REPO_ROOT is None:
            pass
        elif (REPO_ROOT / 'ros_ws' / 'install' / package).is_dir():
            hint = ' (it is built in ros_ws/install: source scripts/env.sh first)'
        elif (REPO_ROOT / 'ros_ws' / 'src' / package).is_dir():
            hint = ' (build it with ./scripts/setup.sh, then source scripts/env.sh)'
        raise LaunchError(f"package '{package}' not found on AMENT_PREFIX_PATH{hint}")
    libdir = prefix / 'lib' / package
    path = libdir / executable
    if not (path.is_file() and os.access(path, os.X_OK)):
        available = sorted(p.name for p in libdir.iterdir()
                           if p.is_file() and os.access(p, os.X_OK)) if libdir.is_dir() else []
        raise LaunchError(
            f"no executable '{executable}' in package '{package}' (looked in {libdir}; "
            f"available: {', '.join(available) or 'none'})")
    return path


def build_command(spec: Spec, options: LaunchOptions, *,
                  env: Optional[Mapping[str, str]] = None) -> List[str]:
    """The command line that starts ``spec`` (pure: inspects only the file system and env)."""
    env = os.environ if env is None else env
    if isinstance(spec, CommandSpec):
        if not spec.argv:
            raise LaunchError('--cmd needs a program to run')
        return list(spec.argv)
    extra = global_ros_args(options.ns, options.sim_time, options.params_files)
    use_cli = options.use_ros2_cli
    if use_cli is None:
        use_cli = shutil.which('ros2', path=env.get('PATH', os.defpath)) is not None
    if use_cli:
        return ['ros2', 'run', spec.package, spec.executable, *spec.args, *extra]
    exe = find_executable(spec.package, spec.executable, env.get('AMENT_PREFIX_PATH'))
    return [str(exe), *spec.args, *extra]


def parse_args(argv: Sequence[str]):
    """Parse the CLI into (LaunchOptions, [Spec]). Raises LaunchError on bad usage."""
    options = LaunchOptions()
    params: List[str] = []
    argv = list(argv)
    i = 0

    def value(opt):
        nonlocal i
        if i + 1 >= len(argv) or argv[i + 1] == '+':
            raise LaunchError(f'{opt} needs a value')
        i += 1
        return argv[i]

    while i < len(argv) and argv[i].startswith('-') and argv[i] != '--cmd':
        opt = argv[i]
        if opt in ('-h', '--help'):
            print(__doc__)
            raise SystemExit(0)
        elif opt == '--ns':
            options.ns = value(opt)
            if not options.ns.startswith('/'):
                raise LaunchError(f"--ns must be an absolute namespace like /glider, not "
                                  f"'{options.ns}'")
            if not NAMESPACE.fullmatch(options.ns):
                # rcl would refuse it: every node would die at its start
                raise LaunchError(f"--ns '{options.ns}' is not a ROS namespace (names of "
                                  f"letters, digits and _, not starting with a digit, "
                                  f"joined by single /, no / at the end)")
        elif opt == '--sim-time':
            options.sim_time = True
        elif opt == '--params-file':
            path = value(opt)
            if not Path(path).is_file():
                raise LaunchError(f"--params-file: no such file '{path}'")
            params.append(str(Path(path).resolve()))
        elif opt == '--log-dir':
            options.log_dir = value(opt)
        elif opt == '--stop-timeout':
            raw = value(opt)
            try:
                options.stop_timeout = float(raw)
            except ValueError:
                raise LaunchError(f"--stop-timeout needs a number of seconds, not '{raw}'")
            if not math.isfinite(options.stop_timeout):
                # nan would never expire (a stop would wait for ever): a number of seconds
                raise LaunchError(f"--stop-timeout needs a finite number of seconds, not "
                                  f"'{raw}'")
            if options.stop_timeout < 0:
                raise LaunchError('--stop-timeout must not be negative')
        elif opt == '--no-ros2':
            options.use_ros2_cli = False
        elif opt == '--dry-run':
            options.dry_run = True
        elif opt == '--':
            i += 1
            break
        else:
            raise LaunchError(f"unknown option '{opt}' (see --help)")
        i += 1
    options.params_files = params

    segments: List[List[str]] = [[]]
    for token in argv[i:]:
        if token == '+':
            segments.append([])
        else:
            segments[-1].append(token)
    if segments == [[]]:
        raise LaunchError('nothing to launch: give PKG EXE [ARG ...] or --cmd PROGRAM '
                          '[ARG ...], several separated by + (see --help)')
    specs: List[Spec] = []
    for n, seg in enumerate(segments, 1):
        if not seg:
            raise LaunchError(f'node {n} is empty (two + in a row, or a + at the start or end)')
        if seg[0] == '--cmd':
            if len(seg) < 2:
                raise LaunchError(f'node {n}: --cmd needs a program to run')
            specs.append(CommandSpec(seg[1:]))
        elif seg[0].startswith('-'):
            raise LaunchError(f"node {n}: expected PKG EXE or --cmd, got option '{seg[0]}' "
                              f"(launcher options go before the first node)")
        elif len(seg) < 2 or seg[1].startswith('-'):
            raise LaunchError(f"node {n}: package '{seg[0]}' needs an executable name "
                              f"(PKG EXE [ARG ...])")
        else:
            specs.append(NodeSpec(seg[0], seg[1], seg[2:]))
    return options, specs


@dataclass
class ManagedProcess:
    """One started child."""

    name: str
    argv: List[str]
    popen: subprocess.Popen
    log_path: Optional[Path] = None
    stop_requested: bool = False
    force_stopped: bool = False
    exit_reported: bool = field(default=False, repr=False)
    #: The child exited and its process group was then found empty: its id may since be
    #: another process's (the kernel reuses a pid once no group holds it), so it is never
    #: probed or signalled again.
    group_gone: bool = field(default=False, repr=False)

    @property
    def pid(self) -> int:
        return self.popen.pid

    @property
    def returncode(self) -> Optional[int]:
        code = self.popen.poll()
        if code is not None and not self.group_gone:
            self.group_alive()          # found empty as early as the exit is seen
        return code

    def signal_group(self, sig: int) -> None:
        if self.group_gone:
            return
        try:
            os.killpg(self.popen.pid, sig)
        except ProcessLookupError:
            pass
        except PermissionError:
            self.popen.send_signal(sig)

    def group_alive(self) -> bool:
        """The child runs, or something it started is left in its process group (a node
        whose ``ros2 run`` wrapper ended, a command's background job)."""
        if self.group_gone:
            return False
        if self.popen.poll() is None:
            return True
        try:
            os.killpg(self.popen.pid, 0)
        except (ProcessLookupError, PermissionError):
            self.group_gone = True
            return False
        return True

    @property
    def clean(self) -> bool:
        """Ended well: stopped on request with a clean status, or exited 0 by itself."""
        code = self.returncode
        if code is None or self.force_stopped:
            return False
        return code in CLEAN_STOP_CODES if self.stop_requested else code == 0


def describe_exit(code: int) -> str:
    if code < 0:
        try:
            return f'killed by {signal.Signals(-code).name}'
        except ValueError:
            return f'killed by signal {-code}'
    return f'exit code {code}'


def print_line(line: str, file=None) -> None:
    """Print ``line`` to ``file`` (stdout), flushed; once its reader is gone (a closed pipe:
    ``launch ... | head``, or a ``| tee`` ended by the same Ctrl-C) what is left of that
    stream goes to /dev/null instead (Python's advice for a closed pipe), and the caller
    goes on. Flushed, so that the closed pipe is met here: a line left in a pipe's buffer
    met it at exit ('Exception ignored ... BrokenPipeError', exit 120), unless
    PYTHONUNBUFFERED (scripts/env.sh) was set. The launcher's lines and the demo's."""
    stream = sys.stdout if file is None else file
    try:
        print(line, file=stream, flush=True)
    except BrokenPipeError:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, stream.fileno())
        os.close(devnull)


class LaunchGroup:
    """Start a set of nodes/commands, watch them, and stop them all cleanly.

    ``specs``: NodeSpec / CommandSpec items. Keyword arguments are the LaunchOptions
    fields (ns, sim_time, params_files, stop_timeout, use_ros2_cli, log_dir), plus
    ``env`` (the base environment of every child, default os.environ) and ``echo`` (called
    with each line the launcher prints; default prints to stdout).
    """

    def __init__(self, specs: Sequence[Spec], *, options: Optional[LaunchOptions] = None,
                 env: Optional[Mapping[str, str]] = None,
                 echo: Optional[Callable[[str], None]] = None, **option_fields):
        self.specs = list(specs)
        if not self.specs:
            raise LaunchError('nothing to launch')
        self.options = options or LaunchOptions(**option_fields)
        self.env = dict(os.environ if env is None else env)
        show = echo or print_line

        def safe_echo(line):
            # What is printed never stops the launcher from stopping its children.
            try:
                show(line)
            except (OSError, ValueError):
                pass
        self.echo = safe_echo
        self.processes: Dict[str, ManagedProcess] = {}
        self.died: List[str] = []
        self._stop_signal: Optional[int] = None
        self._force = False
        self._commands = self._resolve()

    # -- setup -------------------------------------------------------------------------
    def _resolve(self):
        """Resolve every command first, so that nothing starts if one cannot be found."""
        commands = []
        used = set()
        for spec in self.specs:
            name = spec.name or spec.default_name
            base, k = name, 2
            while name in used:
                name, k = f'{base}-{k}', k + 1
            used.add(name)
            env = dict(self.env)
            if spec.env:
                env.update(spec.env)
            env.setdefault('PYTHONUNBUFFERED', '1')
            commands.append((name, build_command(spec, self.options, env=env), env))
        return commands

    @property
    def command_lines(self) -> Dict[str, List[str]]:
        return {name: argv for name, argv, _ in self._commands}

    def start(self) -> 'LaunchGroup':
        log_dir = Path(self.options.log_dir) if self.options.log_dir else None
        if log_dir:
            try:
                log_dir.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                problem = 'not a folder' if isinstance(exc, FileExistsError) else exc.strerror
                raise LaunchError(f'cannot create the log folder {log_dir}: {problem}') from None
        try:
            for name, argv, env in self._commands:
                self.echo(f'[launch] $ {shlex.join(argv)}')
                log_path = log_dir / f'{name}.log' if log_dir else None
                try:
                    out = open(log_path, 'wb') if log_path else None
                except OSError as exc:
                    raise LaunchError(f'cannot write the log {log_path}: '
                                      f'{exc.strerror}') from None
                try:
                    popen = subprocess.Popen(
                        argv, env=env, stdin=subprocess.DEVNULL, stdout=out,
                        stderr=subprocess.STDOUT if out else None, start_new_session=True)
                except OSError as exc:
                    raise LaunchError(f"cannot start {name} ({argv[0]}): {exc.strerror}")
                finally:
                    if out:
                        out.close()
                self.processes[name] = ManagedProcess(name, argv, popen, log_path)
                where = f', output in {log_path}' if log_path else ''
                self.echo(f'[launch] started {name} (pid {popen.pid}{where})')
        except BaseException:
            self.stop()
            raise
        return self

    # -- watching ------------------------------------------------------------------------
    def running(self) -> List[str]:
        return [n for n, p in self.processes.items() if p.returncode is None]

    def check(self) -> List[str]:
        """Report children that exited on their own since the last call; return their names."""
        ended = []
        for name, proc in self.processes.items():
            code = proc.returncode
            if code is None or proc.exit_reported:
                continue
            proc.exit_reported = True
            if proc.stop_requested:
                continue
            ended.append(name)
            if code == 0:
                self.echo(f'[launch] {name} finished (exit code 0)')
            else:
                self.died.append(name)
                where = f', output in {proc.log_path}' if proc.log_path else ''
                self.echo(f'[launch] {name} died ({describe_exit(code)}){where}')
        return ended

    def wait_for_exit(self, name: str, timeout: float) -> int:
        """Wait until child ``name`` exits; return its status. TimeoutError after timeout."""
        proc = self.processes[name]
        try:
            code = proc.popen.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            raise TimeoutError(f'{name} still running after {timeout} s') from None
        self.check()
        return code

    def output(self, name: str) -> str:
        """What child ``name`` has written so far (needs log_dir)."""
        path = self.processes[name].log_path
        if path is None:
            raise ValueError('output() needs the group to be started with log_dir')
        return path.read_text(errors='replace') if path.exists() else ''

    # -- stopping ------------------------------------------------------------------------
    def _wait_all(self, procs: List[ManagedProcess], timeout: float) -> List[ManagedProcess]:
        deadline = time.monotonic() + timeout
        while True:
            alive = [p for p in procs if p.group_alive()]
            if not alive or self._force or time.monotonic() >= deadline:
                return alive
            time.sleep(POLL_INTERVAL)

    def stop(self) -> bool:
        """SIGINT every running child, escalate after stop_timeout; True if all were clean."""
        self.check()
        alive = [p for p in self.processes.values() if p.returncode is None]
        for proc in alive:
            proc.stop_requested = True
            proc.exit_reported = True
            self.echo(f'[launch] stopping {proc.name} (SIGINT)')
            proc.signal_group(signal.SIGINT)
        # A child that ended by itself may have left processes in its group (a node whose
        # `ros2 run` wrapper was killed): they are stopped too, never left orphaned.
        left = [p for p in self.processes.values() if p not in alive and p.group_alive()]
        for proc in left:
            self.echo(f'[launch] stopping what {proc.name} left running (SIGINT to its '
                      f'process group {proc.pid})')
            proc.signal_group(signal.SIGINT)
        timeout = self.options.stop_timeout
        alive = self._wait_all(alive + left, timeout)
        for sig in (signal.SIGTERM, signal.SIGKILL):
            if not alive:
                break
            if sig == signal.SIGKILL:
                alive = self._ask_for_stacks(alive)
            for proc in alive:
                proc.force_stopped = True
                self.echo(f'[launch] {self._what(proc)} still running: sending {sig.name}')
                proc.signal_group(sig)
            alive = self._wait_all(alive, timeout if sig == signal.SIGTERM else 5.0)
        for proc in self.processes.values():
            # Kill what may be left of a child's process group (grandchildren).
            if proc.stop_requested or proc.group_alive():
                proc.signal_group(signal.SIGKILL)
        for proc in self.processes.values():
            if proc.stop_requested and proc.returncode is not None:
                state = 'stopped' if proc.clean else 'stopped uncleanly'
                self.echo(f'[launch] {proc.name} {state} ({describe_exit(proc.returncode)})')
        return self.stopped_cleanly

    def _ask_for_stacks(self, procs: List[ManagedProcess]) -> List[ManagedProcess]:
        """Send :data:`STACKS_SIGNAL` to the process group of each child in ``procs``
        before it is killed (a node started by ``ros2 run`` is the wrapper's child): a glider
        node writes where each of its threads is to its output. Returns the children still
        running after at most :data:`STACKS_WAIT`."""
        for proc in procs:
            proc.force_stopped = True
            self.echo(f'[launch] {self._what(proc)} still running: asking for its stacks '
                      f'({STACKS_SIGNAL.name}, written to its output)')
            proc.signal_group(STACKS_SIGNAL)
        return self._wait_all(procs, STACKS_WAIT)

    @staticmethod
    def _what(proc: ManagedProcess) -> str:
        return proc.name if proc.returncode is None else f'what {proc.name} left'

    @property
    def stopped_cleanly(self) -> bool:
        return bool(self.processes) and all(p.clean for p in self.processes.values())

    def __enter__(self) -> 'LaunchGroup':
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    # -- CLI main loop -------------------------------------------------------------------
    def _on_signal(self, signum, _frame):
        if self._stop_signal is None:
            self._stop_signal = signum
        else:
            self._force = True

    def run(self) -> int:
        """Start everything, wait for a signal or a child exit, stop, return the exit status."""
        previous = {}
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            previous[sig] = signal.signal(sig, self._on_signal)
        try:
            self.start()
            while self._stop_signal is None:
                if self.check():
                    break
                time.sleep(POLL_INTERVAL)
            if self._stop_signal is not None:
                self.echo(f'[launch] received {signal.Signals(self._stop_signal).name}: '
                          f'stopping all nodes')
            else:
                self.echo('[launch] a process exited: stopping the others')
            self.stop()
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)
        if self.died:
            self.echo(f'[launch] failed: {", ".join(self.died)} died')
            return 1
        if not self.stopped_cleanly:
            bad = [n for n, p in self.processes.items() if not p.clean]
            self.echo(f'[launch] failed: {", ".join(bad)} did not stop cleanly')
            return 1
        return 0


def main(argv: Optional[Sequence[str]] = None) -> int:
    """The CLI (module docstring); errors are one line on stderr, prefixed with the name
    the command was called by (``launch``, ``launch_nodes.py``)."""
    prog = Path(sys.argv[0]).name or 'launch'
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        options, specs = parse_args(argv)
        group = LaunchGroup(specs, options=options)
        if options.dry_run:
            for command in group.command_lines.values():
                print(f'[launch] $ {shlex.join(command)}')
            return 0
        return group.run()
    except LaunchError as exc:
        print(f'{prog}: {exc}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
