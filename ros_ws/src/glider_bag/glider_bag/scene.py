"""The live view's 3-D scene (ROS-free): poses as Foxglove FrameTransforms, the hull and
the glide-path line as a Foxglove SceneUpdate.

Frames follow the glider topics (REP-105 with NED/FRD axes): the inertial frame
``map_ned`` (x north, y east, z down) and the body frames ``base_link_frd`` (estimate) and
``base_link_frd_truth`` (truth), x forward, y starboard, z down. The longitudinal-plane
model of Leonard & Graver flies in the x-z plane: a ``GliderState`` (x, z, theta) is the
pose with position (x, 0, z) and the rotation by theta about the body y axis (theta > 0 is
nose up, which in FRD is a positive rotation about y). A 3-D pose (PoseStamped) is taken as
it is. ``map`` (ENU, z up) is the parent of ``map_ned`` so that z-up viewers show depth
downwards.

Quaternions are ``(x, y, z, w)`` arrays, positions ``(x, y, z)`` arrays [m]; times integer
nanoseconds.

A pose is taken only when it holds finite values, is in the world frame (or has no
frame_id: then it is taken in the world frame; glider_ros.validation's frame check) and is
stamped no earlier than the body's last pose (until :meth:`Scene.restart`, when the
clock starts again); the same stamp again is a repeat (the same pose: ignored) or a
duplicate (another pose: the first is kept), as glider_ros's DuplicateStamps judges them.
Anything else raises :class:`SceneInputError` and changes nothing.
"""

import math
from typing import Dict, Optional

import numpy as np
from foxglove import messages as fm

from glider_bag.live_view import SceneConfig
from glider_ros.validation import DuplicateStamps, InputLimits, Rejection

NS = 1_000_000_000
#: Rotation of ENU (x east, y north, z up) onto NED: swap x and y, flip z; as (x, y, z, w).
ENU_FROM_NED = np.array([math.sqrt(0.5), math.sqrt(0.5), 0.0, 0.0])
ESTIMATE, TRUTH = 'estimate', 'truth'
HULL_COLORS = {ESTIMATE: (1.0, 0.8, 0.1, 1.0), TRUTH: (0.55, 0.6, 0.65, 0.45)}
GLIDE_PATH_COLOR = (0.1, 0.8, 0.9, 1.0)


class SceneInputError(ValueError):
    """A pose the scene does not take; ``rejection`` (a glider_ros.validation.Rejection)
    has its kind (``message``, ``frame``, ``stamp``, ``duplicate``, ``repeat``: ignored)
    and its one-line message."""

    def __init__(self, rejection: Rejection):
        super().__init__(rejection.message)
        self.rejection = rejection


def pitch_quaternion(theta: float) -> np.ndarray:
    """Quaternion ``(x, y, z, w)`` of the body attitude with pitch ``theta`` [rad] (nose up
    positive) in the longitudinal plane: a rotation by theta about the body y axis."""
    return np.array([0.0, math.sin(theta / 2.0), 0.0, math.cos(theta / 2.0)])


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``v`` rotated by the unit quaternion ``q = (x, y, z, w)``."""
    u, w = np.asarray(q[:3], dtype=float), float(q[3])
    v = np.asarray(v, dtype=float)
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def heading(q: np.ndarray) -> float:
    """Heading [rad] (yaw about the NED z axis, 0 north) of the quaternion ``q``: the
    direction of the body x axis projected on the horizontal plane (0 when it is vertical)."""
    nose = rotate(q, (1.0, 0.0, 0.0))
    if math.hypot(nose[0], nose[1]) < 1e-12:
        return 0.0
    return math.atan2(nose[1], nose[0])


def glide_direction(xi: float, psi: float = 0.0) -> np.ndarray:
    """Unit vector (NED) of a glide at angle ``xi`` [rad] from the horizontal (negative:
    down, Leonard & Graver's sign) on heading ``psi`` [rad]."""
    return np.array([math.cos(xi) * math.cos(psi), math.cos(xi) * math.sin(psi),
                     -math.sin(xi)])


def glide_path_points(position: np.ndarray, xi: float, psi: float,
                      length: float) -> np.ndarray:
    """End points (2 x 3) [m] of the glide-path line of ``length`` [m] centred on
    ``position``: the commanded glide through the vehicle's position."""
    half = 0.5 * length * glide_direction(xi, psi)
    p = np.asarray(position, dtype=float)
    return np.array([p - half, p + half])


def _timestamp(t_ns: int) -> fm.Timestamp:
    t_ns = max(int(t_ns), 0)
    return fm.Timestamp(t_ns // NS, t_ns % NS)


def _vector(v) -> fm.Vector3:
    return fm.Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _quaternion(q) -> fm.Quaternion:
    return fm.Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3]))


def _pose(position=(0.0, 0.0, 0.0), q=(0.0, 0.0, 0.0, 1.0)) -> fm.Pose:
    return fm.Pose(position=_vector(position), orientation=_quaternion(q))


def _color(rgba) -> fm.Color:
    r, g, b, a = rgba
    return fm.Color(r=r, g=g, b=b, a=a)


class Scene:
    """The latest poses and glide path, and the Foxglove messages that show them.

    :meth:`move` records a body's pose (from a state or, superseding it for good, from a 3-D
    pose) and returns the FrameTransforms to log; :meth:`update` returns the SceneUpdate of
    the hulls (frame-locked to the body frames, drawn for each body seen so far) and of the
    glide-path line through the estimated position.
    """

    def __init__(self, config: SceneConfig):
        self.config = config
        self.glide_angle = config.glide_angle
        self.frames = {ESTIMATE: config.body_frame, TRUTH: config.truth_frame}
        self.poses: Dict[str, tuple] = {}          # body -> (t_ns, world, position, q, psi)
        self._from_pose = set()                    # bodies moved by 3-D poses
        self._frames = InputLimits(world_frame=config.world_frame)
        self._stamps = DuplicateStamps()

    def restart(self) -> None:
        """Forget every body's last pose and stamps: the clock started again (a new run, a
        looped replay), so the next poses are taken whatever their stamps."""
        self.poses.clear()
        self._stamps = DuplicateStamps()

    def set_glide_path(self, xi: float) -> None:
        """Glide angle ``xi`` [rad] (negative: down) of the line from now on."""
        if not (math.isfinite(xi) and -math.pi / 2 < xi < math.pi / 2):
            raise ValueError(f'glide angle must be finite and within +-90 deg (got {xi})')
        self.glide_angle = float(xi)

    def move(self, body: str, t_ns: int, world: str, position, q,
             from_pose: bool = False, psi: Optional[float] = None
             ) -> Optional[fm.FrameTransforms]:
        """Record the pose of ``body`` (ESTIMATE or TRUTH) at ``t_ns`` in frame ``world``
        and its heading ``psi`` [rad] (None: from ``q``, see :func:`heading`); return the
        FrameTransforms (world in ENU, body in world), or None for a 2-D state of a body
        that 3-D poses move.

        Raises
        ------
        SceneInputError
            For a pose that is not taken (see the module docstring); nothing changes.
        """
        if not from_pose and body in self._from_pose:
            return None
        position = np.asarray(position, dtype=float)
        q = np.asarray(q, dtype=float)
        norm = float(np.linalg.norm(q))
        if position.shape != (3,) or q.shape != (4,) or not np.all(np.isfinite(position)) \
                or not math.isfinite(norm) or norm < 1e-9:
            raise SceneInputError(Rejection(
                'message', f'pose must be a finite position and a non-zero quaternion '
                           f'(got {position.tolist()}, {q.tolist()})'))
        world = world or self.config.world_frame
        source = f'{body} pose' if from_pose else f'{body} state'   # may share a stamp
        bad = self._frames.frame(source, world, self.config.world_frame)
        if bad is None and body in self.poses and int(t_ns) < self.poses[body][0]:
            bad = Rejection('stamp', f'{source} stamped {int(t_ns) / NS:.3f} s, before the '
                                     f'last pose of {body} ({self.poses[body][0] / NS:.3f} s)')
        content = (world, tuple(position.tolist()), tuple(q.tolist()), psi)
        if bad is None:
            bad = self._stamps.check(source, int(t_ns), content)
        if bad is not None:
            raise SceneInputError(bad)
        self._stamps.taken(source, int(t_ns), content)
        if from_pose:
            self._from_pose.add(body)
        q = q / norm
        psi = heading(q) if psi is None else float(psi)
        self.poses[body] = (int(t_ns), world, position, q, psi)
        stamp = _timestamp(t_ns)
        transforms = [fm.FrameTransform(
            timestamp=stamp, parent_frame_id=world, child_frame_id=self.frames[body],
            translation=_vector(position), rotation=_quaternion(q))]
        if self.config.enu_frame:
            transforms.insert(0, fm.FrameTransform(
                timestamp=stamp, parent_frame_id=self.config.enu_frame, child_frame_id=world,
                translation=_vector((0.0, 0.0, 0.0)), rotation=_quaternion(ENU_FROM_NED)))
        return fm.FrameTransforms(transforms=transforms)

    def move_state(self, body: str, t_ns: int, world: str, x: float, z: float,
                   theta: float) -> Optional[fm.FrameTransforms]:
        """:meth:`move` from the longitudinal-plane state: position (x, 0, z) [m], pitch
        theta [rad], heading 0 (the plane of the model is x-z, whatever the pitch)."""
        return self.move(body, t_ns, world, (x, 0.0, z), pitch_quaternion(theta), psi=0.0)

    def hull(self, body: str, t_ns: int) -> fm.SceneEntity:
        """The hull of ``body``: a cylinder along body x, wings and a fin, frame-locked."""
        c = self.config
        length, diameter, span = c.hull_length, c.hull_diameter, c.wing_span
        color = _color(HULL_COLORS[body])
        along_x = (0.0, math.sqrt(0.5), 0.0, math.sqrt(0.5))   # cylinder axis z -> body x
        chord = 0.12 * length
        return fm.SceneEntity(
            timestamp=_timestamp(t_ns), frame_id=self.frames[body], id=f'glider/{body}',
            frame_locked=True,
            cylinders=[fm.CylinderPrimitive(
                pose=_pose(q=along_x), size=_vector((diameter, diameter, length)),
                bottom_scale=1.0, top_scale=1.0, color=color)],
            cubes=[
                fm.CubePrimitive(pose=_pose((-0.1 * length, 0.0, 0.0)),
                                 size=_vector((chord, span, 0.01)), color=color),
                fm.CubePrimitive(pose=_pose((-0.45 * length, 0.0, -0.5 * diameter - 0.5
                                             * chord)),
                                 size=_vector((chord, 0.01, chord)), color=color)],
            spheres=[fm.SpherePrimitive(pose=_pose((0.5 * length, 0.0, 0.0)),
                                        size=_vector((diameter, diameter, diameter)),
                                        color=color)])

    def glide_path(self, t_ns: int) -> Optional[fm.SceneEntity]:
        """The glide-path line through the estimated position (None before an estimate)."""
        if ESTIMATE not in self.poses:
            return None
        _, world, position, _, psi = self.poses[ESTIMATE]
        points = glide_path_points(position, self.glide_angle, psi,
                                   self.config.glide_path_length)
        return fm.SceneEntity(
            timestamp=_timestamp(t_ns), frame_id=world, id='glide_path',
            metadata=[fm.KeyValuePair(key='xi_d', value=repr(self.glide_angle))],
            lines=[fm.LinePrimitive(
                type=fm.LinePrimitiveLineType.LineStrip, thickness=0.05,
                points=[fm.Point3(x=float(p[0]), y=float(p[1]), z=float(p[2]))
                        for p in points],
                color=_color(GLIDE_PATH_COLOR))])

    def update(self, t_ns: int) -> fm.SceneUpdate:
        """The SceneUpdate at ``t_ns``: the hull of every body seen and the glide path."""
        entities = [self.hull(body, t_ns) for body in (ESTIMATE, TRUTH) if body in self.poses]
        line = self.glide_path(t_ns)
        if line is not None:
            entities.append(line)
        return fm.SceneUpdate(entities=entities)
