"""The observer's standard-message inputs (rclpy wiring of
:mod:`glider_estimator.standard_inputs`): message -> numbers -> the observer's measurement
or fix callbacks. Each subscription is an adaptive input (:mod:`glider_ros.inputs`): a
driver with the default QoS or ``qos_profile_sensor_data`` is heard."""

from glider_msgs.msg import WaterDensity
from sensor_msgs.msg import FluidPressure, Imu, NavSatFix, NavSatStatus

from glider_estimator.standard_inputs import (
    InputsConfig, StandardInputError, imu_attitude, navsatfix_to_fix, pressure_to_depth,
    water_density)
from glider_ros.conversions import time_to_ns
from glider_ros.qos import DATA_QOS


class StandardSubscriptions:
    """Subscribes ``node`` to the standard inputs ``config`` selects.

    Parameters
    ----------
    node : glider_ros.node_tools.GliderNode
    config : InputsConfig
    measure : callable
        ``measure(sensor, t_ns, values, variances)`` with a native sensor name
        (``pitch``, ``depth``) and numpy arrays.
    fix : callable
        ``fix(t_ns, x, variance)``.
    unreadable : callable
        ``unreadable(sensor, kind, message, t_ns)`` for a message of ``sensor`` that cannot
        be converted (kind ``imu`` or ``pressure``).
    navigating : bool
        The node navigates (``navigation.enabled``): the Imu's heading and roll are
        measured too (sensors ``heading`` and ``roll``), after its pitch.

    Attributes
    ----------
    attitude : tuple or None
        The last ``(roll, pitch, heading)`` [rad] and variances, for nodes that use roll
        and heading.
    density : float
        The density the pressure conversion uses now [kg/m^3].
    """

    def __init__(self, node, config: InputsConfig, measure, fix, unreadable,
                 navigating: bool = False):
        self.node, self.config = node, config
        self._measure, self._fix, self._unreadable = measure, fix, unreadable
        #: The Imu's measurements: (sensor, index of (roll, pitch, heading)).
        self._attitude = (('pitch', 1), ('heading', 2), ('roll', 0)) if navigating \
            else (('pitch', 1),)
        self.attitude = None
        self.density = config.water_density
        self.origin = config.origin
        if config.attitude == 'imu':
            node.inputs.subscribe(Imu, 'sensors/imu', self.on_imu, DATA_QOS)
        if config.depth == 'pressure':
            node.inputs.subscribe(FluidPressure, 'sensors/pressure', self.on_pressure,
                                  DATA_QOS)
            if config.density_topic:
                node.inputs.subscribe(WaterDensity, 'sensors/density', self.on_density,
                                      DATA_QOS)
        if config.fix == 'navsatfix':
            node.inputs.subscribe(NavSatFix, 'sensors/gps_fix', self.on_navsatfix, DATA_QOS)

    def _reject(self, kind, exc):
        self.node.rejections.reject(kind, str(exc))

    def on_imu(self, msg):
        try:
            angles, var = imu_attitude(
                (msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w),
                msg.orientation_covariance, self.config.imu_convention,
                self.config.attitude_std)
        except StandardInputError as exc:
            for sensor, _ in self._attitude:
                self._unreadable(sensor, 'imu', str(exc), time_to_ns(msg.header.stamp))
            return
        self.attitude = (angles, var)
        t_ns = time_to_ns(msg.header.stamp)
        for sensor, k in self._attitude:
            self._measure(sensor, t_ns, angles[k:k + 1], var[k:k + 1])

    def on_pressure(self, msg):
        cfg = self.config
        try:
            z, var = pressure_to_depth(msg.fluid_pressure, msg.variance, self.density,
                                       cfg.atmospheric_pressure, default_std=cfg.depth_std)
        except StandardInputError as exc:
            self._unreadable('depth', 'pressure', str(exc), time_to_ns(msg.header.stamp))
            return
        self._measure('depth', time_to_ns(msg.header.stamp), [z], [var])

    def on_density(self, msg):
        rho = float(msg.rho)
        if water_density(rho) is not None:
            self.node.rejections.reject('density', f'rho={rho} kg/m^3 is not a water '
                                                   f'density; keeping {self.density}')
            return
        self.density = rho

    def on_navsatfix(self, msg):
        if msg.status.status == NavSatStatus.STATUS_NO_FIX:
            self.node.rejections.reject('gps fix', 'NavSatFix without a fix (STATUS_NO_FIX)')
            return
        # The origin is the first fix that is a position (a NaN one would be the origin of
        # every later fix: all rejected).
        origin = self.origin or (float(msg.latitude), float(msg.longitude))
        kind = msg.position_covariance_type
        try:
            x, var, _, _ = navsatfix_to_fix(
                msg.latitude, msg.longitude, msg.position_covariance, origin,
                self.config.plane_heading, self.config.fix_std,
                kind != NavSatFix.COVARIANCE_TYPE_UNKNOWN,
                kind == NavSatFix.COVARIANCE_TYPE_DIAGONAL_KNOWN)
        except StandardInputError as exc:
            self._reject('gps fix', exc)
            return
        if self.origin is None:
            self.origin = origin
            self.node.get_logger().info(f'map_ned origin at the first fix: {self.origin}')
        self._fix(time_to_ns(msg.header.stamp), x, var)
