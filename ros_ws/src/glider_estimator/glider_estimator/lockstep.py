"""The observer's side of the lockstep protocol, ROS-free: when to fuse, when to publish.

In the simulator's estimate-feedback lockstep, step t is: the simulator publishes the
sensor messages stamped t and a ``lockstep/step`` message announcing how many there are;
the observer fuses them (in whatever order the topics deliver them) and publishes one
estimate once it has them all; the controller answers that estimate with one command
stamped t, which the observer also hears (its process input); only then does the simulator
step. :class:`StepGate` is that bookkeeping:

- a step's estimate is published once the announced number of measurements of that stamp
  has arrived (or ``timeout`` after the first, then counted as incomplete); one refused
  (by the filter, or by the node's input checks: :meth:`StepGate.refused`) has arrived
  too (waiting would not bring it again: a step whose measurements are all refused would
  never be published and the simulator would stall), so the step is published at once
  and counted as incomplete, as fast time counts it;
- a measurement newer than the last published estimate waits in a queue until that
  estimate is answered by a command (or ``timeout``), so that the prediction to the new
  stamp always uses the command the plant got;
- a newer measurement arriving while the last stamp is still incomplete publishes the
  incomplete estimate first;
- a step announced again once its estimate is out (the simulator asks again after a stall:
  the answer was lost, e.g. the controller was restarted) publishes that estimate again
  (``reasked``).

Without ``wait`` (no lockstep) every fused measurement publishes at once. Times are
integer nanoseconds; the wall time is passed in (``now_ns``), so the class is tested
without sleeps.
"""

import collections
from typing import Any, Callable, Optional

NS = 1_000_000_000
#: The item of a measurement refused before the filter (:meth:`StepGate.refused`).
_REFUSED = object()


class StepGate:
    """Lockstep bookkeeping of the observer (see the module docstring).

    Parameters
    ----------
    fuse : callable
        ``fuse(t_ns, item) -> bool``: fuse one measurement; False when it was rejected.
    publish : callable
        ``publish(t_ns)``: publish the estimate of stamp ``t_ns`` (the last fused one).
    reject : callable
        ``reject(kind, message)``: count and log a protocol problem (``missing
        measurement``, ``missing command``, ``lockstep step``).
    wait : bool
        Lockstep (``lockstep.wait_for_commands``): one estimate per announced step, newer
        measurements held until answered. False: publish after every measurement.
    timeout_ns : int
        Wall time to wait for the rest of a step, or for the answer, before going on [ns].
    """

    def __init__(self, fuse: Callable[[int, Any], bool], publish: Callable[[int], None],
                 reject: Callable[[str, str], None], wait: bool = True,
                 timeout_ns: int = 2 * NS):
        self._fuse = fuse
        self._publish = publish
        self._reject = reject
        self.wait = bool(wait)
        self.timeout_ns = int(timeout_ns)
        self.last_stamp: Optional[int] = None      # stamp of the last fused measurement
        self.fused = 0                              # measurements fused at last_stamp
        self.refusals = 0                           # and refused
        self.announced = {}                         # stamp -> measurements, per the simulator
        self.published = collections.Counter()      # estimates published per stamp
        self.answered = collections.Counter()       # commands heard per stamp
        self.pending_since: Optional[int] = None    # the last stamp awaits the rest since
        self.queue = collections.deque()            # (t_ns, item) held for the answer
        self.queued_since: Optional[int] = None
        self.updates = 0
        self.reasked = 0                            # estimates published again on request

    # -- inputs -------------------------------------------------------------------------------
    def measurement(self, t_ns: int, item, now_ns: int):
        """A measurement stamped ``t_ns`` arrived (``item`` goes to ``fuse``)."""
        newer = self.last_stamp is None or t_ns > self.last_stamp
        # Only newer measurements wait: the rest of the current stamp's complete it (in
        # realtime pacing the next step's can arrive before them).
        if self.wait and newer and (self.queue or self._must_wait(t_ns)):
            self.queue.append((t_ns, item))
            if self.queued_since is None:
                self.queued_since = now_ns
            return
        self._take(t_ns, item, now_ns)

    def refused(self, t_ns: int, now_ns: int):
        """A measurement stamped ``t_ns`` arrived and was refused before the filter (its
        content: out of range, wrong frame): it counts for its step as one the filter
        refused."""
        self.measurement(t_ns, _REFUSED, now_ns)

    def step(self, t_ns: int, count: int, now_ns: int) -> bool:
        """The simulator announced ``count`` measurements at ``t_ns``; False (rejected) for a
        step older than the last fused measurement."""
        if self.last_stamp is not None and t_ns < self.last_stamp:
            self._reject('lockstep step', f'step at {t_ns / NS:.3f} s is older than the '
                                          'estimate')
            return False
        if t_ns == self.last_stamp and self.published[t_ns] and self.pending_since is None \
                and t_ns in self.announced:
            # Asked again (a stall): the same estimate again, not counted as published, so
            # newer measurements still wait for one answer.
            self.reasked += 1
            self._publish(t_ns)
            return True
        self.announced[t_ns] = int(count)
        self._publish_if_complete(t_ns)
        return True

    def command(self, t_ns: int, now_ns: int):
        """A command stamped ``t_ns`` was heard (and given to the filter)."""
        self.answered[t_ns] += 1
        if self.queue:
            self._drain(now_ns)

    def poll(self, now_ns: int):
        """Timeouts: publish an incomplete step, or stop waiting for a missing answer."""
        if self.pending_since is not None and now_ns - self.pending_since > self.timeout_ns:
            self._publish_stamp(self.last_stamp, incomplete=True)
        if self.queue and now_ns - self.queued_since > self.timeout_ns:
            self._reject('missing command', f'no command for the estimate at '
                         f'{self.last_stamp / NS:.3f} s within {self.timeout_ns / NS:g} s: '
                         'predicting with the last command heard')
            self._drain(now_ns, force=True)

    # -- bookkeeping --------------------------------------------------------------------------
    def _must_wait(self, t_ns):
        last = self.last_stamp
        return last is not None and t_ns > last and (
            self.pending_since is not None or self.answered[last] < self.published[last])

    def _drain(self, now_ns, force=False):
        while self.queue and (force or not self._must_wait(self.queue[0][0])):
            t_ns, item = self.queue.popleft()
            self._take(t_ns, item, now_ns)
        self.queued_since = now_ns if self.queue else None

    def _take(self, t_ns, item, now_ns):
        if self.pending_since is not None and t_ns > self.last_stamp:
            self._publish_stamp(self.last_stamp, incomplete=True)
        if item is _REFUSED or not self._fuse(t_ns, item):
            # Refused: it still completes its step in lockstep, unless it is older than the
            # last stamp or its step is already out (a late or repeated one counts nothing).
            last = self.last_stamp
            if self.wait and (last is None or t_ns > last or (
                    t_ns == last and self.pending_since is not None)):
                self._arrived(t_ns, now_ns, refused=True)
            return
        self.updates += 1
        if not self.wait:
            self._to_stamp(t_ns)
            self._publish_stamp(t_ns)
            return
        self._arrived(t_ns, now_ns)

    def _to_stamp(self, t_ns):
        if self.last_stamp is not None and t_ns != self.last_stamp:
            self._forget_before(t_ns)
        self.last_stamp = t_ns

    def _arrived(self, t_ns, now_ns, refused=False):
        self._to_stamp(t_ns)
        if refused:
            self.refusals += 1
        else:
            self.fused += 1
        if self.pending_since is None:
            self.pending_since = now_ns
        self._publish_if_complete(t_ns)

    def _forget_before(self, t_ns):
        self.published.pop(self.last_stamp, None)
        self.answered = collections.Counter(
            {k: v for k, v in self.answered.items() if k >= t_ns})
        self.fused = self.refusals = 0
        self.announced = {k: v for k, v in self.announced.items() if k >= t_ns}

    def _publish_if_complete(self, t_ns):
        if self.pending_since is not None and t_ns == self.last_stamp \
                and self.fused + self.refusals >= self.announced.get(t_ns, float('inf')):
            self._publish_stamp(t_ns, incomplete=self.refusals > 0)

    def _publish_stamp(self, t_ns, incomplete=False):
        if incomplete:
            refused = f' ({self.refusals} refused)' if self.refusals else ''
            self._reject('missing measurement', f'{self.fused} of '
                         f'{self.announced.get(t_ns, "?")} measurements at {t_ns / NS:.3f} s '
                         f'fused{refused}: publishing the estimate without the rest')
        self.pending_since = None
        self.refusals = 0           # counted once: a republish (extra measurements) is complete
        self.published[t_ns] += 1
        self._publish(t_ns)
