"""The simulator's side of the lockstep protocol, ROS-free: the step barrier.

At each step t the simulator publishes what asks for answers (the sensor messages and
``lockstep/step`` with estimate feedback, ``truth/state`` with truth feedback) and then
waits for them: :meth:`StepBarrier.ask` says how many of each kind (:func:`expected_answers`:
one command stamped t, or none when nothing was asked; with a mission in the lockstep, its
answer to the depth sample and to the navigation estimate of t), :meth:`StepBarrier.answer`
takes each answer and says when the step may be integrated. A second answer of a kind to
an already answered stamp is an ``extra`` one (an observer publishing per measurement is
misconfigured in lockstep), unless the step was asked again after a stall
(:meth:`StepBarrier.reask`), even once the next steps are asked, until every kind has
answered a later step; an answer to any other stamp is ignored.
:meth:`StepBarrier.leave` stops waiting for a kind (a mission that ended) until it answers
a step again. :meth:`StepBarrier.poll` reports a stall once the answers did not all come
within ``stall_timeout``, and again every ``stall_timeout`` while it lasts.

Times are integer nanoseconds; the wall time is passed in (``now_ns``), so the class is
tested without sleeps.
"""

import dataclasses
from typing import Dict, Mapping, Optional, Sequence, Set, Union

NS = 1_000_000_000
#: Verdicts of :meth:`StepBarrier.answer`.
COMPLETE, ACCEPTED, EXTRA, IGNORED = 'complete', 'accepted', 'extra', 'ignored'


#: The kinds of answer: the controller's command, the mission's answer to the step's depth
#: sample and to its navigation estimate (the ``header.frame_id`` of its answer).
COMMAND, MISSION_DEPTH, MISSION_NAVIGATION = 'command', 'depth', 'navigation'
#: The mission's kinds.
MISSION_KINDS = (MISSION_DEPTH, MISSION_NAVIGATION)
#: What a mission answers in the lockstep (``lockstep.mission_answers``) -> its kinds.
MISSION_ANSWERS = {'none': (), 'depth': (MISSION_DEPTH,),
                   'depth_and_navigation': (MISSION_DEPTH, MISSION_NAVIGATION)}


def expected_answers(due: Sequence[str], by_estimate: bool, mission: str = 'none'
                     ) -> Dict[str, int]:
    """The answers a step waits for: ``{kind: count}``.

    Parameters
    ----------
    due : sequence of str
        The sensors published at the step.
    by_estimate : bool
        Estimate feedback (the command answers the estimate, published when a sensor is
        due, as is the navigation estimate); else truth feedback (the command answers the
        truth, published every step).
    mission : str
        ``lockstep.mission_answers``: the mission answers the step's depth sample, and with
        ``depth_and_navigation`` its navigation estimate (estimate feedback only: with truth
        feedback the observer publishes one per measurement, outside the step).
    """
    expected = {COMMAND: (1 if due else 0) if by_estimate else 1}
    kinds = MISSION_ANSWERS[mission]
    if MISSION_DEPTH in kinds and 'depth' in due:
        expected[MISSION_DEPTH] = 1
    if MISSION_NAVIGATION in kinds and by_estimate and due:
        expected[MISSION_NAVIGATION] = 1
    return expected


@dataclasses.dataclass(frozen=True)
class Stall:
    """A stall report: at step ``t_ns``, ``answers`` of ``expected`` answers received
    after ``waited_ns`` of wall time; ``missing``: the kinds still short (``{kind: count}``)."""

    t_ns: int
    answers: int
    expected: int
    waited_ns: int
    missing: Dict[str, int] = dataclasses.field(default_factory=dict)


class StepBarrier:
    """Waits for the answers of each lockstep step (see the module docstring).

    Parameters
    ----------
    stall_timeout_ns : int
        Wall time without the answers before a stall is reported [ns].
    clock_again_ns : int
        Wall time a step waits before its /clock tick is sent again [ns] (a tick sent
        before a late subscriber matched is lost: /clock is best effort); 0: never.
    """

    def __init__(self, stall_timeout_ns: int = 5 * NS, clock_again_ns: int = NS // 2):
        self.stall_timeout_ns = int(stall_timeout_ns)
        self.clock_again_ns = int(clock_again_ns)
        self.t_ns: Optional[int] = None         # the step waiting for its answers
        self.expected: Dict[str, int] = {}
        self.received: Dict[str, int] = {}
        self.waiting = False
        self.answered: Dict[str, int] = {}      # kind -> the last stamp it fully answered
        self.left: Set[str] = set()
        self.reasked: Set[int] = set()          # steps asked again (after a stall)
        self.stalled = False
        self.stalls = 0
        self._asked_ns = 0
        self._reported_ns: Optional[int] = None
        self._clock_ns = 0                      # when the step's clock was last (re)sent

    @property
    def answers(self) -> int:
        """Answers received for the current step, all kinds [count]."""
        return sum(self.received.values())

    def ask(self, t_ns: int, expected: Union[int, Mapping[str, int]], now_ns: int) -> bool:
        """Step ``t_ns`` was published and asks for ``expected`` answers (a count of
        commands, or ``{kind: count}``); True when it must wait for them (False: nothing
        asked, step on at once). Kinds that :meth:`leave` stopped are not waited for."""
        if not isinstance(expected, Mapping):
            expected = {COMMAND: expected}
        self.t_ns = int(t_ns)
        # A step asked again stays so until every kind has answered a later one (answered
        # stamps only grow: then no answer can be taken as a second one to it).
        self.reasked &= set(self.answered.values())
        self.expected = {k: int(n) for k, n in expected.items() if n > 0 and k not in self.left}
        self.received = {k: 0 for k in self.expected}
        self._asked_ns = self._clock_ns = now_ns
        self.waiting = bool(self.expected)
        return self.waiting

    def answer(self, t_ns: int, kind: str = COMMAND) -> str:
        """An answer of ``kind`` stamped ``t_ns`` arrived: :data:`COMPLETE` (take it, the
        step is answered: integrate), :data:`ACCEPTED` (take it, more are expected),
        :data:`EXTRA` (reject it: its stamp was already answered by that kind) or
        :data:`IGNORED` (an answer to an earlier step, or to nothing asked)."""
        if t_ns == self.answered.get(kind):
            # A step asked again is answered again by those that had answered it.
            return IGNORED if t_ns in self.reasked else EXTRA
        if not self.waiting or t_ns != self.t_ns or kind not in self.expected:
            if kind in self.left and self.waiting and t_ns == self.t_ns:
                self.left.discard(kind)         # back (relaunched): waited for from the next
            return IGNORED
        self.received[kind] += 1
        if self.received[kind] >= self.expected[kind]:
            self.answered[kind] = t_ns
        return self._verdict()

    def reask(self):
        """The current step was published again (after a stall): its second answers from
        those that had answered it are ignored, not extra, also once the next step is asked
        (a node restarted during the stall takes every copy of the step from its late-joiner
        history and answers each), until every kind has answered a later step."""
        self.reasked.add(self.t_ns)

    def leave(self, kind: str) -> str:
        """Stop waiting for ``kind`` from now on: :data:`COMPLETE` when that answers the
        current step, else :data:`IGNORED`."""
        self.left.add(kind)
        if not self.waiting or kind not in self.expected:
            return IGNORED
        del self.expected[kind]
        del self.received[kind]
        return self._verdict()

    def _verdict(self) -> str:
        if all(self.received[k] >= n for k, n in self.expected.items()):
            return COMPLETE
        return ACCEPTED

    def stepped(self):
        """The step was integrated (answered, or stepped past after a stall)."""
        self.waiting = False
        self.stalled = False

    def clock_again(self, now_ns: int) -> bool:
        """True when the step's /clock should be sent again: it has waited ``clock_again_ns``
        since the clock was last sent. A node whose /clock subscription matched after the
        step's tick was sent (/clock is best effort for rclpy's time source) holds the
        step's inputs until its clock runs (:class:`glider_ros.validation.ClockWait`); the
        same time again moves no clock."""
        if not self.waiting or not self.clock_again_ns \
                or now_ns - self._clock_ns < self.clock_again_ns:
            return False
        self._clock_ns = now_ns
        return True

    def poll(self, now_ns: int) -> Optional[Stall]:
        """A :class:`Stall` when the current step has waited longer than the stall timeout
        (and the last report is at least that old), else None."""
        if not self.waiting:
            return None
        waited = now_ns - self._asked_ns
        if waited <= self.stall_timeout_ns or (
                self._reported_ns is not None
                and now_ns - self._reported_ns <= self.stall_timeout_ns):
            return None
        self._reported_ns = now_ns
        self.stalled = True
        self.stalls += 1
        missing = {k: n - self.received[k] for k, n in self.expected.items()
                   if self.received[k] < n}
        return Stall(self.t_ns, self.answers, sum(self.expected.values()), waited, missing)
