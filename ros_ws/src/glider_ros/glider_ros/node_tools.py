"""Parameters that survive bad values, bad-input accounting, and the node entry point.

A node never dies on a bad parameter, a malformed parameters file or a bad message: it
rejects the input, logs it, counts it and keeps going. And Ctrl-C never crashes it:
:func:`spin` handles SIGINT and SIGTERM itself (see there).
"""

import collections
import faulthandler
import functools
import signal
import sys
import time

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.clock import JumpThreshold
from rclpy.duration import Duration
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.time_source import TimeSource

from glider_ros.config import coerce
from glider_ros.param_files import addressed_parameters, params_file_problem, ros_arguments
from glider_ros.config import non_negative, one_of, positive  # noqa: F401 (re-exported)
from glider_ros.executor import make_executor
from glider_ros.fastdds import DETACH_TIMEOUT, detach_participant_listener
from glider_ros.inputs import InputSubscriptions
from glider_ros.validation import ClockWait


class Rejections:
    """Counts rejected inputs by kind; logs the first ten of each kind, then the 100th,
    1000th and every 10000th, so that a flood of bad input cannot flood the log."""

    def __init__(self, logger):
        self.counts = collections.Counter()
        self.ignored = collections.Counter()
        self._logger = logger

    def reject(self, kind, message):
        """Count a rejected input of ``kind`` and log ``message`` (thinned per kind)."""
        self.counts[kind] += 1
        n = self.counts[kind]
        if n <= 10 or n in (100, 1000) or n % 10000 == 0:
            self._logger.error(f'rejected {kind} (#{n}): {message}')

    def ignore(self, kind, message):
        """Count an input of ``kind`` that is not an error but is not used (late-joiner
        history of a restarted node); the first is logged (then the 100th, 1000th, ...)."""
        self.ignored[kind] += 1
        n = self.ignored[kind]
        if n == 1 or n in (100, 1000) or n % 10000 == 0:
            self._logger.warn(f'ignored {kind} (#{n}): {message}')

    def refuse(self, rejection) -> bool:
        """Count and log a :class:`glider_ros.validation.Rejection` (ignored or rejected);
        False for None (the input passed)."""
        if rejection is None:
            return False
        if rejection.ignore:
            self.ignore(rejection.kind, rejection.message)
        else:
            self.reject(rejection.kind, rejection.message)
        return True

    @property
    def total(self):
        return sum(self.counts.values())


def clock_wait(node, depth: int = 64) -> ClockWait:
    """A :class:`glider_ros.validation.ClockWait` whose held inputs go to their callbacks
    again at the first tick of ``node``'s clock that makes it run (a clock jump callback)."""
    wait = ClockWait(depth)
    clock = node.get_clock()

    def released(_jump):
        if not wait or clock.now().nanoseconds <= 0:
            return
        for callback, args in wait.release():
            try:
                callback(*args)
            except Exception as exc:        # noqa: BLE001 (a jump callback must not raise)
                node.get_logger().error(f'an input held until the clock ran failed: {exc!r}')

    wait.handle = clock.create_jump_callback(
        JumpThreshold(min_forward=Duration(nanoseconds=1), min_backward=None),
        post_callback=released)
    return wait


class Parameters:
    """Declares a node's parameters so that a bad value never stops the node.

    A value of the wrong type, or one that fails its check, is rejected (logged and
    counted) and the default is used instead. Parameters are read-only after start-up:
    ``ros2 param set`` on them is refused with a reason (a rejected parameter, counted).
    """

    def __init__(self, node, rejections):
        self._node = node
        self._rejections = rejections
        self._read_only = set()
        node.add_on_set_parameters_callback(self._on_set)

    def _on_set(self, params):
        from rcl_interfaces.msg import SetParametersResult
        for param in params:
            if param.name in self._read_only:
                reason = f'{param.name} is read-only after start-up'
                self._rejections.reject('parameter', f'set {param.name}={param.value!r} '
                                        f'refused: {reason}')
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def declare(self, name, default, description='', check=None):
        """Declare ``name`` and return its value, or ``default`` when the value is bad.

        Parameters
        ----------
        name : str
        default : bool, int, float, str or list
            Default value; its type is the parameter's type (an integer given for a float
            parameter is accepted).
        description : str
        check : callable, optional
            ``check(value)`` returns an error string for an invalid value, or None.
        """
        node = self._node
        # Declared with dynamic typing, so that an override of another type does not fail
        # the declaration: it is converted to the default's type here (an integer given for
        # a float is taken, as ROS parameter files are written by hand), or rejected.
        descriptor = ParameterDescriptor(description=description, dynamic_typing=True)
        try:
            value = node.declare_parameter(name, default, descriptor).value
        except (ParameterException, TypeError, ValueError) as exc:
            why = ' '.join(str(exc).split())
            self._rejections.reject('parameter', f'{name}: {why}; using the default {default!r}')
            value = node.declare_parameter(name, default, descriptor,
                                           ignore_override=True).value
        try:
            coerced = coerce(value, default)
        except TypeError as exc:
            self._rejections.reject(
                'parameter', f'{name}={value!r}: {exc}; using the default {default!r}')
            coerced = default
        if type(coerced) is not type(value) or coerced is default and value != default:
            node.set_parameters([rclpy.parameter.Parameter(name, value=coerced)])
        value = coerced
        error = check(value) if check is not None else None
        if error:
            self._rejections.reject(
                'parameter', f'{name}={value!r}: {error}; using the default {default!r}')
            node.set_parameters([rclpy.parameter.Parameter(name, value=default)])
            value = default
        self._read_only.add(name)
        return value

    def show(self, fallbacks) -> None:
        """Set each parameter of ``fallbacks`` (``(name, value used)``: a config's
        ``fallbacks``, the values its checks across parameters fell back to after the
        declaration, e.g. a ``substep`` too small for the ``step``, or the default LQR
        design) to the value the node runs with, so that ``ros2 param get`` shows it, as
        it does for a value :meth:`declare` rejected. A value ROS cannot hold is left as
        given (logged)."""
        node = self._node
        for name, value in fallbacks:
            if not node.has_parameter(name) or node.get_parameter(name).value == value:
                continue
            self._read_only.discard(name)
            try:
                node.set_parameters([rclpy.parameter.Parameter(name, value=value)])
            except (ParameterException, TypeError, ValueError) as exc:
                node.get_logger().warn(f'parameter {name} cannot show the value used '
                                       f'{value!r}: {exc}')
            finally:
                self._read_only.add(name)

    def declare_all(self, schema):
        """Declare every :class:`glider_ros.config.Param` of ``schema`` (name, default,
        description, check); returns ``{name: value}``. A value of the wrong type or one
        that fails its check is rejected and the default used, and the parameter then
        reads the default too (``ros2 param get`` shows what the node runs with; the
        config's ``from_parameters`` checks the values again, and finds them good)."""
        return {p.name: self.declare(p.name, p.default, p.description, p.check)
                for p in schema}


def report_unknown_parameters(nodes, args=None) -> None:
    """Reject (log, count) each parameter the command line gives that no node declared,
    which rclpy ignores without a word: a misspelt ``depht_std`` in a ``--params-file``
    would fly the default. Names in a file's section addressed to a node by its name are
    checked against that node's parameters; ``-p`` names, which every node of the process
    takes, against all of them (the first node reports those). ``use_sim_time`` and the
    other parameters rclpy declares count as declared; ``qos_overrides.*`` are left alone.
    Nothing is refused: the node goes on with the parameters it has.

    Parameters
    ----------
    nodes : sequence of GliderNode
        The nodes of the process, built (their parameters declared).
    args : list of str, optional
        The command line they were started with (default ``sys.argv``).
    """
    files, overrides = ros_arguments(sys.argv if args is None else args)

    def declared(name):
        return name.startswith('qos_overrides.') or any(n.has_parameter(name) for n in nodes)
    for node in nodes:
        for name, path in addressed_parameters(files, node.get_fully_qualified_name()).items():
            if not name.startswith('qos_overrides.') and not node.has_parameter(name):
                node.rejections.reject('parameter', f'{name} (in {path}) is not a parameter '
                                       f'of {node.get_fully_qualified_name()}: ignored')
    for item in overrides:
        name = item.partition(':=')[0].strip()
        if nodes and name and not declared(name):
            nodes[0].rejections.reject('parameter', f'{name} (given with -p) is not a '
                                       'parameter of ' + ', '.join(
                                           n.get_fully_qualified_name() for n in nodes)
                                       + ': ignored')


def init(args=None):
    """``rclpy.init`` that survives a malformed ``--params-file``.

    On a parse error the offending ``--params-file FILE`` pairs are dropped (all of them
    when the culprit cannot be told) and initialisation is retried.

    Returns
    -------
    list of str
        Errors to log once the node exists (empty when all went well).
    """
    args = list(sys.argv if args is None else args)
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        return []
    except RuntimeError as exc:             # rcl's RCLError (a RuntimeError)
        message = ' '.join(str(exc).split())
        kept, dropped, skip = [], [], False
        for i, arg in enumerate(args):
            if skip:
                skip = False
                continue
            if arg == '--params-file' and i + 1 < len(args):
                dropped.append(args[i + 1])
                skip = True
                continue
            kept.append(arg)
        if not dropped:
            raise
        rclpy.init(args=kept, signal_handler_options=SignalHandlerOptions.NO)
        return [f'{params_file_problem(path)}: ignored ({message}); running with default '
                'parameters' for path in dropped]


class GliderNode(Node):
    """Base of the glider nodes: ``rejections`` (:class:`Rejections`, with the errors of a
    malformed parameters file already counted), ``parameters`` (:class:`Parameters`) and
    ``inputs`` (:class:`glider_ros.inputs.InputSubscriptions`: subscriptions that relax
    their QoS to hear any publisher);
    ``node_options`` go to rclpy's Node (e.g. ``context``, ``parameter_overrides``)."""

    def __init__(self, node_name, startup_errors=(), **node_options):
        super().__init__(node_name, **node_options)
        self.rejections = Rejections(self.get_logger())
        for error in startup_errors:
            self.rejections.reject('parameters file', error)
        self.parameters = Parameters(self, self.rejections)
        self.inputs = InputSubscriptions(self)     # subscriptions that hear any driver's QoS
        self.exit_code = None
        self._guard_clock()
        self.add_post_set_parameters_callback(lambda params: self._guard_clock())

    def take_config(self, *configs) -> None:
        """Reject (log, count) each of the configs' ``problems``, and set the parameters
        that fell back to the values used (their ``fallbacks``: :meth:`Parameters.show`)."""
        for cfg in configs:
            for problem in cfg.problems:
                self.rejections.reject('parameter', problem)
            self.parameters.show(getattr(cfg, 'fallbacks', ()))

    def _guard_clock(self):
        """Check each /clock message before rclpy's time source takes it (wrapping the
        callback of the subscription it makes with ``use_sim_time``): a negative time, which
        rclpy's ``Time`` refuses with a ValueError out of the executor, killed the node;
        now it is rejected (counted, logged) and the clock keeps its time."""
        for sub in self.subscriptions:
            if isinstance(getattr(sub.callback, '__self__', None), TimeSource):
                sub.callback = functools.partial(self._checked_clock, sub.callback)

    def _checked_clock(self, take, msg):
        if msg.clock.sec < 0:
            self.rejections.reject('clock', f'/clock at {msg.clock.sec} s '
                                   f'{msg.clock.nanosec} ns: a time before 0')
            return
        take(msg)

    #: Seconds to go on handling delivered messages after a stop (see :func:`spin`); a
    #: draining node counts what it handled in ``messages_handled``.
    drain_on_stop = 0.0
    messages_handled = 0

    def end_run(self, code: int = 0) -> None:
        """Ask :func:`spin` to end the process with exit code ``code`` once the callback in
        hand returns (the first request wins). A callback calls it, then returns."""
        if self.exit_code is None:
            self.exit_code = int(code)


class StopRequest:
    """SIGINT and SIGTERM as a request to stop, noted for the spin loop to act on.

    rclpy's own handler (which :func:`init` does not install) shuts the context down and
    raises KeyboardInterrupt at the next bytecode: inside the conversion of a message being
    taken, or in a publish after the context is gone, that is a crash. This handler only
    records the signal; :func:`spin` checks it between two callbacks.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self):
        self.signum = None
        self._previous = {}

    def __enter__(self):
        for sig in self.SIGNALS:
            self._previous[sig] = signal.signal(sig, self._on_signal)
        return self

    def __exit__(self, *exc):
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous = {}
        return False

    def _on_signal(self, signum, _frame):
        if self.signum is None:
            self.signum = signum

    @property
    def requested(self) -> bool:
        """True once SIGINT or SIGTERM arrived."""
        return self.signum is not None


#: The signal on which :func:`spin` writes every thread's Python stack to stderr.
STACKS_SIGNAL = signal.SIGUSR1

#: Longest wait of one spin of the loop in :func:`spin` [s wall]: how late, at most, a
#: stop request is seen when nothing else happens.
SPIN_PERIOD = 0.05
#: A draining node (``drain_on_stop``) is done once nothing new arrived for this long [s].
DRAIN_IDLE = 0.1


#: At most this long [s wall] is spent at the end waiting for the nodes' last messages to
#: be acknowledged by their readers (:func:`deliver`).
FLUSH_TIMEOUT = 1.0


def deliver(nodes, timeout: float) -> None:
    """Wait (at most ``timeout`` seconds in all) until every reliable publisher of ``nodes``
    has its messages acknowledged by every matched reader: a message published just before
    the stop (the controller's last command) reaches a reader that is still draining (the
    monitor) instead of dying with the process that sent it."""
    from rclpy.duration import Duration
    deadline = time.monotonic() + timeout
    for node in nodes:
        for pub in list(node.publishers):
            left = deadline - time.monotonic()
            if left <= 0:
                return
            try:
                pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))
            except Exception:               # a publisher already destroyed, a best effort one
                continue


def drain(executor, nodes, timeout: float) -> None:
    """Spin ``executor`` (which holds only the draining ``nodes``) until their
    ``messages_handled`` counts stay unchanged for :data:`DRAIN_IDLE` seconds, or for at
    most ``timeout`` seconds: what was delivered before the stop is handled, not lost."""
    deadline = time.monotonic() + timeout
    count = None
    quiet_since = time.monotonic()
    while time.monotonic() < deadline:
        now_count = sum(getattr(n, 'messages_handled', 0) for n in nodes)
        now = time.monotonic()
        if now_count != count:
            count, quiet_since = now_count, now
        elif now - quiet_since >= DRAIN_IDLE:
            return
        executor.spin_once(timeout_sec=DRAIN_IDLE / 5)


def spin(node_classes, args=None) -> int:
    """Entry point body shared by the nodes: init, build, spin, finish, clean shutdown.

    Parameters
    ----------
    node_classes : type or sequence of type
        One node class, or several, built in this order into one process and spun on one
        executor (:func:`glider_ros.executor.make_executor`). Each is called as
        ``cls(startup_errors=errors)`` with the errors of a malformed parameters file.
    args : list of str, optional
        Command line (default ``sys.argv``), with its ``--ros-args``.

    Returns
    -------
    int
        The exit code: 0 after SIGINT or SIGTERM, ``code`` after a node's
        ``end_run(code)`` (how a node ends a run; ``raise SystemExit(code)`` in a callback
        works too, but some executors log it as a fatal error).

    SIGUSR1 writes the Python stack of every thread to stderr (:data:`STACKS_SIGNAL`, by
    :mod:`faulthandler`, which needs no help from the interpreter's main loop): a node that
    does not stop shows where it is (the launcher asks for it before a SIGKILL).

    SIGINT and SIGTERM are handled here (:class:`StopRequest`; rclpy's handlers are not
    installed): the spin loop ends between two callbacks and the context stays valid. The
    nodes with ``drain_on_stop`` [s] > 0 (recording nodes) then go on handling what was
    already delivered, alone on the executor, until their ``messages_handled`` count
    rests (:func:`drain`; a draining node's ``on_stop()``, if it has one, is called
    first). Then every node's ``on_shutdown()`` (if it has one) finishes
    its outputs (it may still publish and log), the last messages are delivered
    (:func:`deliver`: acknowledged by their readers, within :data:`FLUSH_TIMEOUT`), the
    nodes leave the executor and are
    destroyed, in reverse order (:func:`destroy_nodes`), and ``rclpy.try_shutdown()`` ends
    the context.
    """
    classes = list(node_classes) if isinstance(node_classes, (list, tuple)) \
        else [node_classes]
    nodes = []
    code = 0
    try:
        faulthandler.register(STACKS_SIGNAL, all_threads=True)
    except (OSError, ValueError, AttributeError):     # stderr is not a file (captured)
        pass
    with StopRequest() as stop:
        errors = init(args)
        try:
            executor = make_executor(rclpy.get_default_context())
        except ValueError as exc:           # a bad $GLIDER_EXECUTOR: one line, exit 2
            print(f'{sys.argv[0]}: {exc}', file=sys.stderr)
            rclpy.try_shutdown()
            return 2
        try:
            for cls in classes:
                nodes.append(cls(startup_errors=errors))
                executor.add_node(nodes[-1])
            report_unknown_parameters(nodes, args)
            context = executor.context
            while not stop.requested and context.ok():
                ended = [n.exit_code for n in nodes if getattr(n, 'exit_code', None) is not None]
                if ended:
                    code = ended[0]
                    break
                executor.spin_once(timeout_sec=SPIN_PERIOD)
        except ExternalShutdownException:
            pass
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        finally:
            try:
                draining = [n for n in nodes if getattr(n, 'drain_on_stop', 0) > 0]
                if draining and executor.context.ok():
                    for node in nodes:
                        if node not in draining:
                            executor.remove_node(node)
                    for node in draining:
                        if hasattr(node, 'on_stop'):
                            node.on_stop()
                    drain(executor, draining, max(n.drain_on_stop for n in draining))
                for node in reversed(nodes):
                    if hasattr(node, 'on_shutdown'):
                        node.on_shutdown()
                if executor.context.ok():
                    deliver(nodes, FLUSH_TIMEOUT)
            finally:
                for node in reversed(nodes):
                    if node in executor.get_nodes():
                        executor.remove_node(node)
                executor.shutdown()
                destroy_nodes(nodes)
                rclpy.try_shutdown()
    return code


#: How many times :func:`destroy_nodes` asks a participant to detach (each waits up to
#: :data:`glider_ros.fastdds.DETACH_TIMEOUT`) before it destroys the nodes anyway.
DETACH_ATTEMPTS = 3


def destroy_nodes(nodes) -> None:
    """Destroy ``nodes`` in reverse order, each context's DDS participant first detached
    from discovery (:func:`glider_ros.fastdds.detach_participant_listener`: with Fast DDS
    2.14.5 the teardown of a context's last node can otherwise hang for ever while a peer
    stops at the same time).

    Call it when the nodes are done with the graph, with all the nodes of their contexts:
    once detached, a participant reports no discovery to any node of its context.
    """
    done = []
    for node in nodes:
        if node.context in done:
            continue
        for _ in range(DETACH_ATTEMPTS):
            detached = detach_participant_listener(node)
            if detached is not False:
                break
        if detached is None:                # not this node (destroyed): try the next one
            continue
        done.append(node.context)
        if not detached:
            node.get_logger().warning(
                f'a DDS discovery callback still ran after {DETACH_ATTEMPTS} x '
                f'{DETACH_TIMEOUT} s: the participant teardown may hang')
    for node in reversed(nodes):
        node.destroy_node()
