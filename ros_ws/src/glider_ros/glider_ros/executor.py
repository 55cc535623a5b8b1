"""The executor the glider nodes spin with.

In the lockstep graph every simulated step is a chain of messages (sensors, estimate,
command), so the executor's cost per message is paid on the critical path of every step.
rclpy's ``SingleThreadedExecutor`` spends some hundreds of microseconds of Python per
callback (a wait set rebuilt, a ``Task`` and a coroutine per callback). rclpy's
``rclpy.experimental.EventsExecutor`` dispatches from C++ on the middleware's events and
is the fastest measured here (bench/executors.py: ping-pong round trips and the lockstep
graph's real-time factor, against rclpy's executor and the former custom LeanExecutor; the
figures are in docs/shutdown.md).

:func:`make_executor` returns the EventsExecutor when this rclpy has it (rclpy >= 7.1,
Jazzy), else rclpy's ``SingleThreadedExecutor``; ``GLIDER_EXECUTOR=rclpy`` forces the
latter (the benchmarks compare both). Only public rclpy names are used.

Two properties of the EventsExecutor that :func:`glider_ros.node_tools.spin` respects:
``spin()`` and ``spin_once()`` without a timeout do not return in rclpy 7.1.6 (the spin
loop always passes a timeout), and an exception raised in a callback is logged as FATAL
before it propagates (so the nodes end a run with ``end_run(code)``, not ``SystemExit``).
"""

import os

from rclpy.executors import Executor, SingleThreadedExecutor

try:                                    # rclpy >= 7.1 (Jazzy)
    from rclpy.experimental import EventsExecutor
except ImportError:                     # pragma: no cover - older rclpy
    EventsExecutor = None

#: Environment variable that selects the executor of :func:`make_executor`.
EXECUTOR_ENV = 'GLIDER_EXECUTOR'
#: The executors :func:`make_executor` knows, by their ``$GLIDER_EXECUTOR`` name.
EXECUTORS = ('events', 'rclpy') if EventsExecutor is not None else ('rclpy',)
#: What the nodes spin with unless ``$GLIDER_EXECUTOR`` says otherwise.
DEFAULT_EXECUTOR = EXECUTORS[0]


def make_executor(context=None) -> Executor:
    """The executor the nodes spin with: rclpy's EventsExecutor (when available), or its
    ``SingleThreadedExecutor`` when ``$GLIDER_EXECUTOR`` is ``rclpy``.

    Raises
    ------
    ValueError
        When ``$GLIDER_EXECUTOR`` names no executor of :data:`EXECUTORS`.
    """
    kind = os.environ.get(EXECUTOR_ENV, '').strip().lower() or DEFAULT_EXECUTOR
    if kind not in EXECUTORS:
        raise ValueError(f'{EXECUTOR_ENV} must be one of {", ".join(EXECUTORS)} '
                         f'(got {kind!r})')
    if kind == 'events':
        return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)
