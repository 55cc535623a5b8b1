"""Configuration of the live view (ROS-free): the one home of its defaults and checks.

:class:`LiveViewConfig` is built from the node's parameters (names as in
``config/live_view.yaml``, dotted) by :meth:`LiveViewConfig.from_parameters`; the node
declares each parameter of :data:`PARAMETERS` with its default and its check, so that a bad
value is rejected and replaced by the default, and then builds the config from the values.
Topic names stay as given (relative ones are resolved by the node against its namespace).
"""

import math
from dataclasses import dataclass
from typing import Callable, Mapping, Optional, Tuple


#: Largest subscription history depth (rmw takes a C int; DDS may allocate it).
MAX_DEPTH = 100_000
#: Largest per-client backlog [messages] (each client may hold this many, of any size).
MAX_BACKLOG = 100_000
#: Longest timer period [s wall] (rclpy's timers take int64 nanoseconds).
MAX_PERIOD = 1e6


class LiveViewConfigError(ValueError):
    """A live view parameter of the wrong type or out of range; ``names`` are the
    parameters at fault."""

    def __init__(self, message: str, names: Tuple[str, ...] = ()):
        super().__init__(message)
        self.names = tuple(names)


def _string(value):
    return None if isinstance(value, str) else 'must be a string'


def _host(value):
    return None if isinstance(value, str) and value.strip() else 'must be a host name or address'


def _strings(value):
    if isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value):
        return None
    return 'must be a list of strings'


def _port(value):
    if isinstance(value, int) and not isinstance(value, bool) and 0 <= value <= 65535:
        return None
    return 'must be an integer in 0..65535 (0: any free port)'


def _int_in(low, high):
    def check(value):
        if isinstance(value, int) and not isinstance(value, bool) and low <= value <= high:
            return None
        return f'must be an integer in {low}..{high}'
    return check


def _number(value):
    if isinstance(value, (int, float)) and not isinstance(value, bool) \
            and math.isfinite(value):
        return None
    return 'must be a finite number'


def _positive(value):
    return _number(value) or (None if value > 0 else 'must be > 0')


def _period(value):
    return _number(value) or (None if 0 < value <= MAX_PERIOD
                              else f'must be in (0, {MAX_PERIOD:g}] s')


def _period_or_zero(value):
    return _number(value) or (None if 0 <= value <= MAX_PERIOD
                              else f'must be in [0, {MAX_PERIOD:g}] s')


def _glide_angle(value):
    return _number(value) or (None if -90.0 < value < 90.0 and value != 0.0
                              else 'must be in (-90, 90) deg and not 0')


#: ``(name, default, description, check)`` of every parameter of the live view node.
PARAMETERS: Tuple[Tuple[str, object, str, Callable[[object], Optional[str]]], ...] = (
    ('host', '127.0.0.1', 'address the WebSocket server listens on', _host),
    ('port', 8765, 'port of the WebSocket server (0: any free port)', _port),
    ('retry_period', 2.0, 'a port in use is tried again this often [s wall] (0: never)',
     _period_or_zero),
    ('message_backlog', 10000, 'messages queued per client before the oldest is dropped',
     _int_in(1, MAX_BACKLOG)),
    ('topics', ['*'], 'ROS topics or fnmatch patterns served; relative ones are under the '
     'node namespace', _strings),
    ('exclude', ['/rosout', '/parameter_events'], 'topics or patterns never served', _strings),
    ('qos.depth', 1000, 'history depth of the subscriptions', _int_in(1, MAX_DEPTH)),
    ('discovery_period', 0.1, 'graph polling period [s wall]', _period),
    ('scene.topic', 'live_view/scene', 'channel of the foxglove.SceneUpdate messages',
     _string),
    ('scene.transforms_topic', 'live_view/tf', 'channel of the foxglove.FrameTransforms',
     _string),
    ('scene.estimate', 'estimate/state', 'GliderState that moves the body frame and the '
     'scene (empty: none)', _string),
    ('scene.estimate_pose', 'estimate/pose', 'PoseStamped of the estimate in 3-D; once '
     'received it moves the body frame instead of scene.estimate (empty: none)', _string),
    ('scene.truth', 'truth/state', 'GliderState of the truth frame (empty: none)', _string),
    ('scene.truth_pose', 'truth/pose', 'PoseStamped of the truth in 3-D; once received it '
     'moves the truth frame instead of scene.truth (empty: none)', _string),
    ('scene.glide_path', 'control/glide_path', 'GlidePath of the glide-path line', _string),
    ('frames.world', 'map_ned', 'inertial frame when a message has no frame_id (NED)',
     _host),
    ('frames.body', 'base_link_frd', 'frame of the estimated body (FRD)', _host),
    ('frames.truth', 'base_link_frd_truth', 'frame of the true body (FRD)', _host),
    ('frames.enu', 'map', 'ENU parent of the world frame, for z-up viewers (empty: none)',
     _string),
    ('hull.length', 1.5, 'hull length [m]', _positive),
    ('hull.diameter', 0.22, 'hull diameter [m]', _positive),
    ('hull.wing_span', 1.0, 'wing span [m]', _positive),
    ('glide_path.angle', -30.0, 'glide angle of the line until a GlidePath arrives [deg] '
     '(negative: down; the controller\'s default)', _glide_angle),
    ('glide_path.length', 40.0, 'length of the glide-path line, centred on the vehicle [m]',
     _positive),
)

#: The frame parameters: each names another frame (``frames.enu`` may be empty).
FRAMES = ('frames.world', 'frames.body', 'frames.truth', 'frames.enu')

DEFAULTS = {name: default for name, default, _, _ in PARAMETERS}
_CHECKS = {name: check for name, _, _, check in PARAMETERS}


def check(name: str, value) -> Optional[str]:
    """Error text of a bad value of parameter ``name``, or None."""
    if name not in _CHECKS:
        return f'unknown parameter {name!r}'
    return _CHECKS[name](value)


@dataclass(frozen=True)
class SceneConfig:
    """What the 3-D scene is made of and from (topic names as given, frames, sizes [m])."""

    topic: str
    transforms_topic: str
    estimate: str
    estimate_pose: str
    truth: str
    truth_pose: str
    glide_path: str
    world_frame: str
    body_frame: str
    truth_frame: str
    enu_frame: str
    hull_length: float
    hull_diameter: float
    wing_span: float
    glide_angle: float          # [rad], negative down
    glide_path_length: float


@dataclass(frozen=True)
class LiveViewConfig:
    """The live view: WebSocket server, served topics, 3-D scene."""

    host: str
    port: int
    retry_period: float
    message_backlog: int
    topics: Tuple[str, ...]
    exclude: Tuple[str, ...]
    depth: int
    discovery_period: float
    scene: SceneConfig

    @classmethod
    def from_parameters(cls, mapping: Mapping[str, object] = None) -> 'LiveViewConfig':
        """Config from parameter values by name; missing ones take :data:`DEFAULTS`.

        Raises
        ------
        LiveViewConfigError
            For an unknown name or a bad value (the message names the parameter).
        """
        values = dict(DEFAULTS)
        for name, value in (mapping or {}).items():
            if isinstance(value, int) and not isinstance(value, bool) \
                    and isinstance(DEFAULTS.get(name), float):
                value = float(value)
            error = check(name, value)
            if error:
                raise LiveViewConfigError(f'{name}={value!r}: {error}', (name,))
            values[name] = value
        v = values.get
        scene = SceneConfig(
            topic=v('scene.topic'), transforms_topic=v('scene.transforms_topic'),
            estimate=v('scene.estimate'), estimate_pose=v('scene.estimate_pose'),
            truth=v('scene.truth'), truth_pose=v('scene.truth_pose'),
            glide_path=v('scene.glide_path'), world_frame=v('frames.world'),
            body_frame=v('frames.body'), truth_frame=v('frames.truth'),
            enu_frame=v('frames.enu'), hull_length=float(v('hull.length')),
            hull_diameter=float(v('hull.diameter')), wing_span=float(v('hull.wing_span')),
            glide_angle=math.radians(v('glide_path.angle')),
            glide_path_length=float(v('glide_path.length')))
        if not scene.topic or not scene.transforms_topic \
                or scene.topic == scene.transforms_topic:
            raise LiveViewConfigError(
                f'scene.topic={scene.topic!r} and scene.transforms_topic='
                f'{scene.transforms_topic!r} must be two different non-empty names',
                ('scene.topic', 'scene.transforms_topic'))
        frames = {name: v(name) for name in FRAMES if v(name)}
        if len(set(frames.values())) < len(frames):
            raise LiveViewConfigError(
                ', '.join(f'{k}={f!r}' for k, f in frames.items())
                + ' must be different frames', FRAMES)
        return cls(host=v('host').strip(), port=int(v('port')),
                   retry_period=float(v('retry_period')),
                   message_backlog=int(v('message_backlog')),
                   topics=tuple(t for t in v('topics') if t),
                   exclude=tuple(t for t in v('exclude') if t),
                   depth=int(v('qos.depth')), discovery_period=float(v('discovery_period')),
                   scene=scene)
