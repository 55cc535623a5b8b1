"""The lockstep protocol's ROS-free classes, with the wall time passed in (no rclpy, no
sleeps): the observer's StepGate and the simulator's StepBarrier."""

import pytest

from glider_estimator.lockstep import StepGate
from glider_sim.lockstep import (
    ACCEPTED, COMMAND, COMPLETE, EXTRA, IGNORED, MISSION_DEPTH, MISSION_NAVIGATION, StepBarrier,
    expected_answers)

NS = 1_000_000_000
T0, T1, T2 = 10 * NS, 10 * NS + NS // 10, 10 * NS + 2 * NS // 10
MS = 1_000_000


class Observer:
    """A gate wired to a record of what it fused, published and rejected."""

    def __init__(self, wait=True, refuse=()):
        self.fused, self.published, self.rejected = [], [], []
        self.refuse = set(refuse)
        self.gate = StepGate(self.fuse, self.published.append,
                             lambda kind, msg: self.rejected.append(kind), wait, 2 * NS)

    def fuse(self, t_ns, item):
        if item in self.refuse:
            return False
        self.fused.append((t_ns, item))
        return True


def test_one_estimate_per_step_once_the_announced_measurements_are_fused():
    o = Observer()
    g = o.gate
    g.measurement(T0, 'pitch', 0)
    g.step(T0, 3, 0)                      # the count may come before the rest
    g.measurement(T0, 'depth', 1)
    assert o.published == []
    g.measurement(T0, 'ballast', 2)
    assert o.published == [T0] and o.rejected == []
    assert g.reasked == 0


def test_a_step_asked_again_publishes_its_estimate_again_and_still_waits_for_one_answer():
    # The simulator asks a step again after a stall (the answer was lost: a restarted
    # controller): the same estimate again, and the next step waits for one answer only.
    o = Observer()
    g = o.gate
    g.step(T0, 1, 0)
    g.measurement(T0, 'pitch', 0)
    assert o.published == [T0]
    g.step(T0, 1, 3 * NS)
    assert o.published == [T0, T0] and g.reasked == 1
    g.measurement(T1, 'pitch', 3 * NS)      # held: T0 is not answered yet
    assert [t for t, _ in o.fused] == [T0]
    g.command(T0, 3 * NS)                   # one answer releases it
    assert [t for t, _ in o.fused] == [T0, T1] and o.rejected == []
    g.step(T0, 1, 3 * NS)                   # an old step is not asked again
    assert o.rejected == ['lockstep step'] and o.published == [T0, T0]


def test_a_newer_step_waits_for_the_answer_and_the_rest_of_its_own_step_completes_it():
    o = Observer()
    g = o.gate
    g.step(T0, 2, 0)
    g.measurement(T0, 'pitch', 0)
    g.measurement(T1, 'pitch', 1)         # overtakes the rest of T0 (realtime pacing)
    assert [t for t, _ in o.fused] == [T0] and len(g.queue) == 1
    g.measurement(T0, 'depth', 2)
    assert o.published == [T0]
    g.step(T1, 1, 3)
    assert [t for t, _ in o.fused] == [T0, T0]      # T1 still held: T0 is not answered
    g.command(T0, 4)
    assert [t for t, _ in o.fused] == [T0, T0, T1] and o.published == [T0, T1]
    assert g.updates == 3 and o.rejected == []


def test_a_missing_measurement_publishes_after_the_timeout_and_is_counted():
    o = Observer()
    g = o.gate
    g.step(T0, 4, 0)
    g.measurement(T0, 'pitch', 0)
    g.poll(2 * NS)                        # not yet: the timeout has not passed
    assert o.published == []
    g.poll(2 * NS + 1)
    assert o.published == [T0] and o.rejected == ['missing measurement']


def test_a_newer_measurement_publishes_the_incomplete_step_first_without_lockstep_wait():
    o = Observer(wait=False)
    g = o.gate
    g.measurement(T0, 'pitch', 0)
    g.measurement(T0, 'depth', 0)
    g.measurement(T1, 'pitch', 0)
    assert o.published == [T0, T0, T1] and o.rejected == []     # one per measurement


def test_a_missing_command_stops_the_wait_after_the_timeout():
    o = Observer()
    g = o.gate
    g.step(T0, 1, 0)
    g.measurement(T0, 'pitch', 0)
    g.measurement(T1, 'pitch', 10 * MS)
    g.measurement(T2, 'pitch', 20 * MS)
    assert len(g.queue) == 2
    g.poll(10 * MS + 2 * NS)
    assert len(g.queue) == 2
    g.poll(10 * MS + 2 * NS + 1)
    assert o.rejected[0] == 'missing command' and not g.queue
    # Forced through: the newer stamps each published the step before them as incomplete
    # (their counts never came).
    assert [t for t, _ in o.fused] == [T0, T1, T2] and o.published[:2] == [T0, T1]


def test_a_refused_measurement_completes_its_step_which_is_counted_incomplete():
    """The filter refused one of the step's two measurements: waiting would not bring it
    again, so the other completes the step at once, counted as a missing measurement (as
    fast time counts it), not after the timeout."""
    o = Observer(refuse={'bad'})
    g = o.gate
    g.step(T1, 2, 0)
    g.measurement(T1, 'bad', 0)
    assert g.updates == 0 and o.published == []
    g.measurement(T1, 'pitch', 0)
    assert o.published == [T1] and o.rejected == ['missing measurement']
    assert g.updates == 1 and g.pending_since is None
    g.poll(10 * NS)                           # nothing left to time out
    assert o.published == [T1] and o.rejected == ['missing measurement']
    g.measurement(T1, 'depth', 0)             # one more than announced: published again,
    assert o.published == [T1, T1] and o.rejected == ['missing measurement']   # not counted


def test_a_step_whose_measurements_are_all_refused_is_published_and_the_lockstep_goes_on():
    """Before, nothing counted a refused measurement: a step of refused ones only was
    never published, no timeout ran, and the simulator stalled waiting for its answer."""
    o = Observer(refuse={'bad'})
    g = o.gate
    g.step(T0, 1, 0)
    g.measurement(T0, 'pitch', 0)
    g.command(T0, 0)
    g.step(T1, 1, 0)
    g.measurement(T1, 'bad', 0)
    assert o.published == [T0, T1] and o.rejected == ['missing measurement']
    g.measurement(T2, 'pitch', 0)             # the next step waits for T1's answer
    assert [t for t, _ in o.fused] == [T0]
    g.command(T1, 0)
    assert [t for t, _ in o.fused] == [T0, T2]
    g.step(T2, 1, 0)
    assert o.published == [T0, T1, T2] and o.rejected == ['missing measurement']


def test_old_steps_and_refused_measurements_of_a_step_already_out_count_nothing():
    o = Observer(refuse={'bad'})
    g = o.gate
    g.step(T1, 1, 0)
    g.measurement(T1, 'pitch', 0)
    assert o.published == [T1]
    g.measurement(T1, 'bad', 0)               # a repeat of a published step
    g.measurement(T0, 'bad', 0)               # older than the estimate
    assert o.published == [T1] and o.rejected == [] and g.pending_since is None
    assert g.step(T0, 1, 0) is False and o.rejected == ['lockstep step']


def test_without_lockstep_a_refused_measurement_publishes_nothing():
    o = Observer(wait=False, refuse={'bad'})
    g = o.gate
    g.measurement(T0, 'bad', 0)
    assert o.published == [] and g.last_stamp is None
    g.measurement(T0, 'pitch', 0)
    assert o.published == [T0] and o.rejected == []


# -- the simulator's barrier -------------------------------------------------------------------
def test_the_barrier_completes_on_the_answer_and_rejects_extra_ones():
    b = StepBarrier(5 * NS)
    assert b.answer(T0) == IGNORED                   # nothing asked yet
    assert b.ask(T0, 1, 0) is True
    assert b.answer(T1) == IGNORED                   # not this step
    assert b.answer(T0) == COMPLETE
    b.stepped()
    assert b.answer(T0) == EXTRA                     # a second answer to T0
    assert b.ask(T1, 0, 0) is False and not b.waiting    # nothing asked: step at once
    assert b.ask(T1, 2, 0) is True
    assert b.answer(T1) == ACCEPTED and b.answer(T1) == COMPLETE


def test_stall_detection_reports_once_per_timeout():
    b = StepBarrier(5 * NS)
    b.ask(T0, 1, 0)
    assert b.poll(5 * NS) is None                    # exactly the timeout: not yet
    stall = b.poll(5 * NS + 1)
    assert stall is not None and b.stalled and b.stalls == 1
    assert (stall.t_ns, stall.answers, stall.expected, stall.waited_ns) == (T0, 0, 1, 5 * NS + 1)
    assert b.poll(6 * NS) is None                    # reported less than a timeout ago
    assert b.poll(10 * NS + 2) is not None and b.stalls == 2
    b.stepped()
    assert not b.stalled and b.poll(60 * NS) is None     # not waiting any more
    b.ask(T1, 1, 60 * NS)
    assert b.poll(64 * NS) is None


@pytest.mark.parametrize('order', [(COMMAND, MISSION_DEPTH, MISSION_NAVIGATION),
                                   (MISSION_NAVIGATION, COMMAND, MISSION_DEPTH),
                                   (MISSION_DEPTH, MISSION_NAVIGATION, COMMAND)])
def test_the_barrier_waits_for_the_mission_as_for_the_command(order):
    """The step is answered once the command and both mission answers (its depth sample
    and its navigation) are in, whatever their order; a second one of a kind is extra."""
    b = StepBarrier()
    assert b.ask(T0, {COMMAND: 1, MISSION_DEPTH: 1, MISSION_NAVIGATION: 1}, 0) is True
    verdicts = [b.answer(T0, kind) for kind in order]
    assert verdicts == [ACCEPTED, ACCEPTED, COMPLETE]
    assert b.answer(T0, MISSION_DEPTH) == EXTRA and b.answer(T0, COMMAND) == EXTRA
    b.stepped()
    assert b.ask(T1, {COMMAND: 1, MISSION_DEPTH: 1}, 0) is True
    assert b.answer(T1, COMMAND) == ACCEPTED
    stall = b.poll(5 * NS + 1)
    assert stall.missing == {MISSION_DEPTH: 1} and (stall.answers, stall.expected) == (1, 2)


def test_one_kind_twice_does_not_answer_another():
    """A repeated depth answer is not the navigation answer (the course of t would reach
    the controller after the estimate of t + 1)."""
    b = StepBarrier()
    b.ask(T0, {COMMAND: 1, MISSION_DEPTH: 1, MISSION_NAVIGATION: 1}, 0)
    assert b.answer(T0, MISSION_DEPTH) == ACCEPTED and b.answer(T0, MISSION_DEPTH) == EXTRA
    assert b.answer(T0, COMMAND) == ACCEPTED
    assert b.answer(T0, MISSION_NAVIGATION) == COMPLETE


def test_a_step_asked_again_after_a_stall_takes_its_second_answers_as_ignored():
    b = StepBarrier(NS)
    b.ask(T0, {COMMAND: 1, MISSION_DEPTH: 1}, 0)
    assert b.answer(T0, COMMAND) == ACCEPTED
    assert b.poll(NS + 1) is not None
    b.reask()                                   # the simulator publishes the step again
    assert b.answer(T0, COMMAND) == IGNORED     # the controller answers the repeat
    assert b.answer(T0, MISSION_DEPTH) == COMPLETE
    b.stepped()
    b.ask(T1, {COMMAND: 1}, 0)
    assert b.answer(T1) == COMPLETE and b.answer(T1) == EXTRA      # no re-ask: extra


def test_a_step_asked_again_stays_answered_again_once_the_next_step_is_asked():
    """An observer restarted during the stall takes every copy of the step from its
    late-joiner history and publishes its estimate once per copy; the controller's answers
    to the copies can come after the simulator asked the next step."""
    b = StepBarrier(NS)
    b.ask(T0, {COMMAND: 1}, 0)
    for k in (1, 2):                            # two stalls: the step is asked twice more
        assert b.poll(k * (NS + 1)) is not None
        b.reask()
    assert b.answer(T0) == COMPLETE
    b.stepped()
    b.ask(T1, {COMMAND: 1}, 0)
    assert b.answer(T0) == IGNORED and b.answer(T0) == IGNORED     # the copies' answers
    assert b.answer(T1) == COMPLETE
    b.stepped()
    b.ask(T2, {COMMAND: 1}, 0)
    assert b.answer(T1) == EXTRA                # T1 was asked once: its second answer is
    assert b.answer(T0) == IGNORED              # an earlier step's


def test_two_steps_asked_again_in_a_row_both_take_their_copies_as_repeats():
    """The restarted node's copies of T0 still draining when T1 stalls and is asked again
    too: both steps stay asked again."""
    b = StepBarrier(NS)
    b.ask(T0, {COMMAND: 1}, 0)
    assert b.poll(NS + 1) is not None
    b.reask()
    assert b.answer(T0) == COMPLETE
    b.stepped()
    b.ask(T1, {COMMAND: 1}, 2 * NS)
    assert b.poll(3 * NS + 1) is not None
    b.reask()
    assert b.answer(T0) == IGNORED              # a copy of T0 (answered[COMMAND] is T0)
    assert b.answer(T1) == COMPLETE
    b.stepped()
    b.ask(T2, {COMMAND: 1}, 0)
    assert b.answer(T1) == IGNORED and b.answer(T0) == IGNORED
    assert b.answer(T2) == COMPLETE and b.answer(T2) == EXTRA
    assert b.reasked == {T1}                    # T0: answered past by every kind, dropped


def test_a_mission_that_leaves_is_not_waited_for_until_it_answers_again():
    b = StepBarrier()
    b.ask(T0, {COMMAND: 1, MISSION_DEPTH: 1}, 0)
    assert b.answer(T0) == ACCEPTED
    assert b.leave(MISSION_DEPTH) == COMPLETE      # the mission ended: the step is answered
    b.stepped()
    assert b.ask(T1, {COMMAND: 1, MISSION_DEPTH: 1}, 0) is True and b.expected == {COMMAND: 1}
    assert b.answer(T1, MISSION_DEPTH) == IGNORED  # relaunched: waited for from the next step
    assert b.answer(T1) == COMPLETE
    b.stepped()
    assert b.ask(T2, {COMMAND: 1, MISSION_DEPTH: 1}, 0) is True
    assert b.expected == {COMMAND: 1, MISSION_DEPTH: 1}
    assert b.leave(MISSION_NAVIGATION) == IGNORED      # not asked: nothing to complete


@pytest.mark.parametrize('due, by_estimate, mission, expected', [
    (['pitch', 'depth'], True, 'none', {COMMAND: 1}),
    ([], True, 'depth_and_navigation', {COMMAND: 0}),          # nothing asked: step on
    (['pitch', 'depth'], True, 'depth', {COMMAND: 1, MISSION_DEPTH: 1}),
    (['pitch'], True, 'depth', {COMMAND: 1}),                  # no depth sample at this step
    (['pitch', 'depth'], True, 'depth_and_navigation',
     {COMMAND: 1, MISSION_DEPTH: 1, MISSION_NAVIGATION: 1}),
    (['pitch'], True, 'depth_and_navigation', {COMMAND: 1, MISSION_NAVIGATION: 1}),
    # Truth feedback: the command answers the truth of every step; the observer publishes
    # its navigation per measurement, outside the step: not waited for.
    ([], False, 'depth_and_navigation', {COMMAND: 1}),
    (['depth'], False, 'depth_and_navigation', {COMMAND: 1, MISSION_DEPTH: 1}),
])
def test_what_a_step_waits_for(due, by_estimate, mission, expected):
    assert expected_answers(due, by_estimate, mission) == expected


@pytest.mark.parametrize('order', [('pitch', 'depth', 'step'), ('step', 'depth', 'pitch'),
                                   ('depth', 'step', 'pitch')])
def test_gate_and_barrier_run_a_step_in_any_delivery_order(order):
    """One step of the graph with the two classes wired as the nodes wire them."""
    o = Observer()
    b = StepBarrier()
    b.ask(T0, 1, 0)
    for what in order:
        if what == 'step':
            o.gate.step(T0, 2, 0)
        else:
            o.gate.measurement(T0, what, 0)
    assert o.published == [T0]
    # The controller answers the estimate: the observer hears the command, the simulator steps.
    o.gate.command(T0, 0)
    assert b.answer(T0) == COMPLETE


def test_a_waiting_step_sends_its_clock_again_at_the_stated_interval():
    """For a node whose /clock matched after the tick: the step's clock again every
    ``clock_again_ns`` of waiting, never when nothing waits, never with 0."""
    b = StepBarrier(5 * NS, NS // 5)
    assert not b.clock_again(10 * NS)                   # nothing asked
    b.ask(0, 1, 10 * NS)
    assert not b.clock_again(10 * NS + NS // 10)
    assert b.clock_again(10 * NS + NS // 5)
    assert not b.clock_again(10 * NS + NS // 4)         # not again before the interval
    assert b.clock_again(10 * NS + 2 * NS // 5)
    assert b.answer(0) == COMPLETE
    b.stepped()
    assert not b.clock_again(20 * NS)                   # answered: nothing waits
    never = StepBarrier(5 * NS, 0)
    never.ask(0, 1, 0)
    assert not never.clock_again(10 * NS)


def test_a_measurement_refused_before_the_filter_counts_for_its_step_and_waits_its_turn():
    o = Observer()
    g = o.gate
    g.step(T0, 1, 0)
    g.measurement(T0, 'pitch', 0)
    g.refused(T1, 0)                          # a newer step's: waits for T0's answer
    assert o.published == [T0] and len(g.queue) == 1
    g.step(T1, 1, 0)
    g.command(T0, 0)
    assert o.published == [T0, T1] and o.rejected == ['missing measurement']
    assert o.fused == [(T0, 'pitch')] and g.updates == 1
