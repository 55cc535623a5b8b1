"""SIGINT and SIGTERM as an exception in the main thread, for the command lines (ROS-free).

A plain SIGTERM ends a Python process at once: the ``finally`` blocks and context managers
that stop child processes or remove a partial output never run. Within
:func:`signals_as_interrupt` the first such signal raises :class:`SignalInterrupt` instead, so
the way out does its cleanup; the signals after it are ignored until the block ends, so a
second Ctrl-C cannot cut that cleanup short. A signal ignored when the block is entered (SIGINT
in a job a non-interactive shell started in the background, as POSIX has it) stays
ignored, as Python itself leaves it. (Nodes use
:class:`glider_ros.node_tools.StopRequest`, which only notes the signal for the spin loop.)
"""

import contextlib
import signal
from typing import Iterator, Sequence

#: The signals :func:`signals_as_interrupt` handles unless told otherwise.
SIGNALS = (signal.SIGINT, signal.SIGTERM)


class SignalInterrupt(KeyboardInterrupt):
    """A signal (``signum``) raised as an interrupt by :func:`signals_as_interrupt`."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = int(signum)

    @property
    def name(self) -> str:
        """The signal's name, e.g. ``'SIGTERM'``."""
        return signal_name(self)


def signal_number(exc: BaseException) -> int:
    """The signal behind the interrupt ``exc``: its ``signum``, SIGINT for a plain
    KeyboardInterrupt (Python's own Ctrl-C)."""
    return int(getattr(exc, 'signum', signal.SIGINT))


def signal_name(exc: BaseException) -> str:
    """The name of the signal behind the interrupt ``exc``, e.g. ``'SIGTERM'``."""
    return signal.Signals(signal_number(exc)).name


def exit_status(exc: BaseException) -> int:
    """The shell's exit status for a process ended by the interrupt ``exc``: 128 + its
    signal number (130 for SIGINT, 143 for SIGTERM)."""
    return 128 + signal_number(exc)


@contextlib.contextmanager
def signals_as_interrupt(signals: Sequence[int] = SIGNALS) -> Iterator[None]:
    """Within the block, the first of ``signals`` raises :class:`SignalInterrupt`; later ones
    are ignored until the block ends, when the previous handlers come back. A signal that is
    ignored (``SIG_IGN``) when the block is entered stays ignored.

    Must be entered in the main thread (as :func:`signal.signal` requires).
    """
    seen = []

    def on_signal(signum, _frame):
        if not seen:
            seen.append(signum)
            raise SignalInterrupt(signum)

    previous = {sig: signal.signal(sig, on_signal) for sig in signals
                if signal.getsignal(sig) is not signal.SIG_IGN}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
