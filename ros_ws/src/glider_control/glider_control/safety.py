"""When the controller must not fly on its estimate, and what it commands then (no rclpy).

The controller never flies on a non-finite, out-of-range or stale estimate. It then holds
the **safe command** :data:`SAFE_COMMAND`: ``u1 = u3 = 0`` (no force on the moving mass,
which keeps its momentum and so stays where it is relative to the hull in a steady glide)
and ``u4 = 0`` (the pump stopped: the ballast stays as it is), so the glider keeps gliding
on its present trim instead of on a command computed from a wrong state. It reports this
(a rejection, and ERROR on diagnostics) and goes back to the LQR at the next good estimate.

:class:`CommandGuard` is that bookkeeping: an estimate is stale when the node's clock is
more than ``safety.stale_after`` ahead of the last good estimate's stamp (with realtime
pacing the simulator's clock runs on without the observer; in lockstep the clock waits for
the answer, so a dead observer is a stall there, which the simulator reports).
"""

from typing import Optional

import numpy as np

from glider_ros.config import Param, period

NS = 1_000_000_000
#: The command held without a usable estimate: no moving-mass force, the pump stopped.
SAFE_COMMAND = np.zeros(3)
SAFE_COMMAND.flags.writeable = False

SAFETY_SCHEMA = (
    Param('safety.stale_after', 1.0, 'an estimate older than this on the node clock is stale: '
          'the controller holds the safe command (u = 0) [s]', period),
)


class CommandGuard:
    """Tracks whether the controller holds the safe command, and why.

    Parameters
    ----------
    stale_after_ns : int
        Age [ns, node clock] beyond which the last good estimate is stale.
    """

    def __init__(self, stale_after_ns: int):
        self.stale_after_ns = int(stale_after_ns)
        self.last_stamp: Optional[int] = None
        self.holding: Optional[str] = None      # why the safe command is held, or None
        self.holds = 0                          # times the safe command was taken up

    def good(self, t_ns: int) -> Optional[str]:
        """A usable estimate stamped ``t_ns`` was flown on; returns the reason of the hold it
        ends (for the log), or None."""
        self.last_stamp = t_ns if self.last_stamp is None else max(self.last_stamp, t_ns)
        ended, self.holding = self.holding, None
        return ended

    def hold(self, reason: str) -> bool:
        """Hold the safe command for ``reason``; True when this starts a hold."""
        started = self.holding is None
        if started:
            self.holds += 1
        self.holding = reason
        return started

    def stale(self, now_ns: int) -> Optional[str]:
        """Why the last good estimate is stale at clock time ``now_ns``, or None (also None
        before the first estimate: nothing was flown yet)."""
        if self.last_stamp is None or now_ns - self.last_stamp <= self.stale_after_ns:
            return None
        return (f'no usable estimate for {(now_ns - self.last_stamp) / NS:.2f} s (the last at '
                f'{self.last_stamp / NS:.3f} s; safety.stale_after '
                f'{self.stale_after_ns / NS:g} s)')
