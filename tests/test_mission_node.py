"""The mission node's side of the lockstep (docs/lockstep.md, "The mission in the
lockstep"), on a node built directly (no spinning, its publishers recorded): each depth
sample is answered on lockstep/mission after the glide path it caused, what it ignores as
history is not answered, and a mission without a plan leaves the lockstep at once."""

import math

from glider_ros.node_tools import destroy_nodes


def _mission(rclpy_context, **parameters):
    from rclpy.parameter import Parameter

    from glider_control.mission_node import MissionNode
    return MissionNode(context=rclpy_context(), parameter_overrides=[
        Parameter(name, value=value) for name, value in parameters.items()])


def _record(node, sent):
    """Record what the node publishes on its glide-path and answer publishers, in order."""
    node.path_pub.publish = lambda msg: sent.append(('path', msg))
    node.answer_pub.publish = lambda msg: sent.append(('answer', msg))


def _depth(node, z, t_ns):
    from glider_ros.conversions import measurement_to_msg
    node.on_depth(measurement_to_msg('depth', [z], [1e-4], t_ns, 'map_ned'))


def _clock(node, t_ns):
    """Set the node's simulated clock to ``t_ns`` (as /clock would); returns it."""
    from rclpy.time import Time
    node.get_clock().set_ros_time_override(Time(nanoseconds=t_ns))
    return t_ns


def _one_yo(rclpy_context):
    """A one-yo mission (2-10 m) on simulated time, its output recorded, its clock at
    4000 s: ``(node, sent, now [ns])``."""
    node = _mission(rclpy_context, use_sim_time=True, **{
        'plan.yos': 1, 'plan.top_depth': 2.0, 'plan.bottom_depth': 10.0})
    sent = []
    _record(node, sent)
    return node, sent, _clock(node, 4000 * 10 ** 9)


def _stamp(msg):
    from glider_ros.conversions import time_to_ns
    return time_to_ns(msg.header.stamp)


def test_each_depth_sample_is_answered_after_the_glide_path_it_causes(rclpy_context):
    node, sent, now = _one_yo(rclpy_context)
    try:
        _depth(node, 5.0, now)                  # mid-dive: nothing changes
        _depth(node, 10.5, now + 10 ** 8)       # past the bottom: the climb
        kinds = [(kind, msg.header.frame_id if kind == 'answer' else '') for kind, msg in sent]
        assert kinds == [('answer', 'depth'), ('path', ''), ('answer', 'depth')]
        assert [_stamp(m) for _, m in sent] == [now, now + 10 ** 8, now + 10 ** 8]
        assert all(m.measurements == 1 for k, m in sent if k == 'answer')
        assert sent[1][1].xi_d > 0.0                    # the climb's path
    finally:
        destroy_nodes([node])


def test_history_is_not_answered_and_a_bad_sample_is(rclpy_context):
    node = _mission(rclpy_context, use_sim_time=True)
    try:
        sent = []
        _record(node, sent)
        now = _clock(node, 4000 * 10 ** 9)        # simulated, as in the lockstep
        _depth(node, 5.0, now)                                  # starts the node's window
        _depth(node, 5.0, now - 3600 * 10 ** 9)                 # an hour old: history
        assert node.rejections.ignored.get('history', 0) == 1
        _depth(node, 1e300, now + 10 ** 8)                      # rejected, still answered
        assert node.rejections.counts['out of range'] == 1
        _depth(node, math.nan, now + 2 * 10 ** 8)               # the same, not finite
        assert node.rejections.counts['measurement'] == 1
        answered = [(now, 'depth'), (now + 10 ** 8, 'depth'), (now + 2 * 10 ** 8, 'depth')]
        assert [(_stamp(m), m.header.frame_id) for _, m in sent] == answered
        # Sent again (a step asked again after a stall): repeats, counted once and not
        # answered again, as a repeat of a sample it took is not.
        _depth(node, math.nan, now + 2 * 10 ** 8)
        assert node.rejections.counts['measurement'] == 1
        assert node.rejections.ignored['repeat'] == 1
        assert [(_stamp(m), m.header.frame_id) for _, m in sent] == answered
        # Another sample with that stamp: a duplicate, not answered (the simulator would
        # count an extra mission answer).
        _depth(node, 5.0, now + 2 * 10 ** 8)
        assert node.rejections.counts['duplicate'] == 1
        assert [(_stamp(m), m.header.frame_id) for _, m in sent] == answered
    finally:
        destroy_nodes([node])


def test_a_restarted_missions_recent_history_is_taken_but_not_answered(rclpy_context):
    """A mission takes the history within its window (its inputs may lag its clock), but
    answers only samples from its start on: a restarted mission's last 5 s of history hold
    the sample the old mission answered, which the simulator would count as an extra
    answer."""
    node, sent, now = _one_yo(rclpy_context)
    try:
        _depth(node, 5.0, now)                          # the present: starts the window
        _depth(node, 10.5, now - 10 ** 9)               # 1 s before: history, past the bottom
        assert [kind for kind, _ in sent] == ['answer', 'path']     # taken: the climb
        assert not node.rejections.ignored and not node.rejections.counts
        _depth(node, 1e300, now - 2 * 10 ** 9)          # refused history: not answered either
        assert node.rejections.counts['out of range'] == 1
        _depth(node, 9.0, now + 10 ** 8)                # the next step: answered
        assert [(kind, _stamp(m)) for kind, m in sent if kind == 'answer'] == [
            ('answer', now), ('answer', now + 10 ** 8)]
    finally:
        destroy_nodes([node])


def test_a_restarted_waypoint_missions_navigation_history_is_not_answered(rclpy_context):
    """The navigation estimates are judged by the same window: older than it (history) they
    are ignored, within it but before the node started they are taken and not answered (the
    old mission answered the last of them), from the start on they are answered."""
    from glider_msgs.msg import Navigation

    from glider_bringup import demo
    from glider_ros.conversions import ns_to_time
    node = _mission(rclpy_context, use_sim_time=True, vehicle_file='slocum',
                    plan_file=demo.config('glider_control', 'box.yaml', folder='plans'))
    try:
        assert node.config.waypoints
        sent = []
        _record(node, sent)

        def navigation(t_ns):
            msg = Navigation(variance_x=4.0, variance_y=4.0, fixes=1, at_surface=True)
            msg.header.stamp, msg.header.frame_id = ns_to_time(t_ns), 'map_ned'
            node.on_navigation(msg)

        now = _clock(node, 4000 * 10 ** 9)
        navigation(now - 10 * 10 ** 9)                  # older than the window: history
        assert node.rejections.ignored['history'] == 1
        navigation(now - 10 ** 9)                       # within it, before the start
        navigation(now)
        _clock(node, now + 5 * 10 ** 8)
        navigation(now + 5 * 10 ** 8)
        answers = [(_stamp(m), m.header.frame_id) for kind, m in sent if kind == 'answer']
        assert answers == [(now, 'navigation'), (now + 5 * 10 ** 8, 'navigation')]
        assert not node.rejections.counts
    finally:
        destroy_nodes([node])


def test_a_non_finite_sample_before_the_clock_is_held_then_answered_once(rclpy_context):
    """A step's NaN depth that comes before the mission's clock runs is held, then refused
    and answered when the clock runs (the simulator waits for that answer); sent again
    after a stall it is a repeat, not answered again."""
    from rclpy.time import Time
    node = _mission(rclpy_context, use_sim_time=True)
    try:
        sent = []
        _record(node, sent)
        t = 10 * 10 ** 9
        _depth(node, math.nan, t)
        assert sent == [] and len(node.held) == 1
        node.get_clock().set_ros_time_override(Time(nanoseconds=t))
        assert [(_stamp(m), m.header.frame_id) for _, m in sent] == [(t, 'depth')]
        assert node.rejections.counts['measurement'] == 1
        _depth(node, math.nan, t)
        assert len(sent) == 1 and node.rejections.ignored['repeat'] == 1
    finally:
        destroy_nodes([node])


def test_a_mission_without_a_plan_leaves_the_lockstep_at_once(rclpy_context, monkeypatch):
    from glider_control.mission_node import MissionNode
    sent = []
    original = MissionNode.answer

    def answer(self, t_ns, kind, measurements=1):     # recorded from the constructor on
        self.answer_pub.publish = sent.append
        original(self, t_ns, kind, measurements)
    monkeypatch.setattr(MissionNode, 'answer', answer)
    node = _mission(rclpy_context, **{'plan.top_depth': 30.0, 'plan.bottom_depth': 2.0})
    try:
        assert node.core is None and node.rejections.counts['plan'] == 1
        assert [(m.measurements, m.header.frame_id) for m in sent] == [(0, '')]
    finally:
        destroy_nodes([node])


def test_a_navigation_with_an_unknown_variance_reaches_no_waypoint(rclpy_context, tmp_path):
    """On waypoint A, but the estimate's variance is NaN or negative: rejected (counted) and
    answered, A not reached; with the variance known it is."""
    from glider_msgs.msg import Navigation

    from glider_ros.conversions import ns_to_time
    plan = tmp_path / 'a.yaml'
    plan.write_text('start_at_surface: false\nwaypoints:\n  - {name: A, x: 100.0, y: 0.0}\n')
    node = _mission(rclpy_context, use_sim_time=True, vehicle_file='slocum',
                    plan_file=str(plan))
    try:
        sent = []
        _record(node, sent)
        node.course_pub.publish = node.progress_pub.publish = lambda msg: None
        now = _clock(node, 4000 * 10 ** 9)
        for k, (vx, vy) in enumerate([(math.nan, 1.0), (1.0, math.nan), (-1.0, 1.0),
                                      (1.0, 1.0)]):
            msg = Navigation(x=100.0, y=0.0, variance_x=vx, variance_y=vy, fixes=1)
            msg.header.stamp, msg.header.frame_id = ns_to_time(now + k * 10 ** 8), 'map_ned'
            node.on_navigation(msg)
            assert len(node.core.reached) == (k == 3)
        assert node.rejections.counts['navigation'] == 3
        assert [r[1] for r in node.core.reached] == ['A']
        answers = [_stamp(m) for kind, m in sent if kind == 'answer']
        assert answers == [now + k * 10 ** 8 for k in range(4)]
    finally:
        destroy_nodes([node])


def test_a_parameter_set_at_run_time_is_refused_and_counted(rclpy_context):
    """``ros2 param set`` on a running mission (here a bad yo count): refused with a reason,
    logged and counted as a rejected parameter; the mission flies on."""
    from rclpy.parameter import Parameter
    node, sent, now = _one_yo(rclpy_context)
    try:
        result, = node.set_parameters([Parameter('plan.yos', value=0)])
        assert not result.successful and 'read-only' in result.reason
        assert node.get_parameter('plan.yos').value == 1
        assert node.rejections.counts['parameter'] == 1
        _depth(node, 10.5, now)                           # past the bottom: the climb
        assert [kind for kind, _ in sent] == ['path', 'answer']
    finally:
        destroy_nodes([node])
