"""Dead peers and a node's health status, ROS-free (the nodes publish it on diagnostics).

:class:`PeerWatch` remembers when each input was last heard (wall time, passed in) and
names those silent for longer than its timeout: a peer that was heard and then went quiet
(a node killed or hung). An input never heard is not reported (the peer may not be up
yet: the lockstep waits for its graph). :class:`Health` collects what a node reports on
``diagnostics`` (glider_ros.conversions.diagnostics_to_msg): a level, a one-line message
and key/values.
"""

import dataclasses
from typing import Dict, List, Optional, Tuple

from glider_ros.config import Param, period

NS = 1_000_000_000
#: Levels of diagnostic_msgs/DiagnosticStatus.
OK, WARN, ERROR = 0, 1, 2

WATCH_SCHEMA = (
    Param('diagnostics.peer_timeout', 1.0, 'an input heard before and silent for this long '
          'is reported as a dead peer on diagnostics (ERROR) [s wall]', period),
)


class PeerWatch:
    """Last-heard times of a node's inputs (see the module docstring).

    Parameters
    ----------
    timeout_ns : int
        Silence [ns of wall time] after which a heard input is reported.
    """

    def __init__(self, timeout_ns: int):
        self.timeout_ns = int(timeout_ns)
        self._last: Dict[str, int] = {}

    def heard(self, name: str, now_ns: int):
        """Input ``name`` arrived at wall time ``now_ns``."""
        self._last[name] = now_ns

    def silent(self, now_ns: int) -> List[Tuple[str, float]]:
        """``(name, seconds)`` of every heard input silent for longer than the timeout."""
        return [(name, (now_ns - t) / NS) for name, t in self._last.items()
                if now_ns - t > self.timeout_ns]


@dataclasses.dataclass
class Health:
    """What a node reports on diagnostics: the worst level wins the message."""

    level: int = OK
    message: str = 'running'
    values: Dict[str, str] = dataclasses.field(default_factory=dict)

    def raise_to(self, level: int, message: str):
        """Report ``message`` at ``level`` if it is at least as bad as the current one."""
        if level > self.level:
            self.level, self.message = level, message
        elif level == self.level and level > OK:
            self.message = f'{self.message}; {message}'


def watch_health(health: Health, watch: PeerWatch, now_ns: int,
                 peers: Optional[Dict[str, str]] = None) -> Health:
    """Add the silent inputs of ``watch`` to ``health`` as ERROR (``peers``: input name ->
    the peer that publishes it, for the message)."""
    for name, seconds in watch.silent(now_ns):
        who = (peers or {}).get(name)
        health.raise_to(ERROR, f'no {name} for {seconds:.1f} s'
                        + (f' (is the {who} running?)' if who else ''))
        health.values[f'silent.{name}'] = f'{seconds:.1f}'
    return health


def rejections_health(health: Health, rejections) -> Health:
    """Add a node's input rejections (:class:`glider_ros.node_tools.Rejections`) to
    ``health``: WARN with any, and their counts by kind (``rejected.<kind>``,
    ``ignored.<kind>``) as values."""
    if rejections.total:
        health.raise_to(WARN, f'{rejections.total} inputs rejected')
    health.values.update({f'rejected.{k}': v for k, v in rejections.counts.items()})
    health.values.update({f'ignored.{k}': v for k, v in rejections.ignored.items()})
    return health
