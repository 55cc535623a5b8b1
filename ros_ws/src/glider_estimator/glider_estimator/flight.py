"""ROS-free flight observer for real glider logs: speed through water from pitch, buoyancy,
density and depth, at the log's own irregular rates.

A real Slocum log has no pitch moment model or inertia J2 that one could trust, no actuator
commands, and sensors sampled at 0.2-1 Hz with dropouts and surfacings. So the measured
pitch is a known input, and the filter state is only what the sensors can tell::

    x = (z, v1, v3, dm)

depth z [m, down], body velocity through the water v1, v3 [m/s] (e1 forward, e3 down) and a
slowly varying net-buoyancy trim dm [kg] (a random walk: mass and volume errors, hull
compression and thermal effects the vehicle file does not hold).

What the depth cannot tell is the glide angle's error: a pitch sensor bias or an angle of
attack model off by ``glide_angle_std`` changes the speed that a given depth rate means by
``cot(gamma) glide_angle_std`` relative. The published covariance adds that along the
velocity (``speed_rel_std`` = 3.7 % for 1 deg at the Slocum's 25 deg glides), a prior
stated before any comparison with a speed sensor. The model is the planar
model of Leonard and Graver (2001), eqs. (19)-(20) and (23)-(24), with the moving mass fixed
in the body (the total mass ``m_g = m_h + m_bar``), pitch and pitch rate measured, and the
environment of :mod:`glider_dynamics.environment`::

    m0 = m_g + dm - F_B / g,     F_B = g rho (V_g (1 - epsilon p) + dV)
    (m_g + m_f1) dv1/dt = -(m_g + m_f3) v3 q - m0 g sin(theta) + L sin(a) - D cos(a)
    (m_g + m_f3) dv3/dt =  (m_g + m_f1) v1 q + m0 g cos(theta) - L cos(a) - D sin(a)
    dz/dt = -v1 sin(theta) + v3 cos(theta)

with lift and drag ``(rho / rho0) (K_L alpha, K_D0 + K_D alpha^2) V^2`` at the in-situ
density. An extended Kalman filter (RK4 prediction, Jacobian by finite differences of the
step) fuses each depth; the inputs (pitch, buoyancy change, density) are held from their
stamps (zero-order hold). At the surface (depth below ``surface_depth``) the glider is not
flying: the velocity is set to zero and only z is corrected. Zero with the uncertainty of a
glider that may leave the surface at any moment: the speed along the body it has when the
depth next says it flies lies anywhere between rest and its glide (``surface_speed_std``),
while the flow across the body stays small.

Vehicle file convention for a volume-pump glider (the paper's ballast tank): ``m`` is the
water displaced with the pump fully out at ``rho0``, ``mb = rho (dV_max - dV)`` with
``dV_max = mb_max / (2 rho0)``, so ``V_g = m / rho0 - dV_max`` and ``m_g = m_h + m_bar``.
"""

import dataclasses
import math
from typing import Mapping, Optional, Tuple

import numpy as np

from glider_dynamics import GliderError, Vehicle, load_vehicle, net_buoyancy
from glider_dynamics.vehicle import slocum_shallow_path
from glider_ros.config import (
    ConfigError, Param, ParameterReader, noise, non_negative, positive, schema_defaults,
    std)

NS = 1_000_000_000
STATE_NAMES = ('z', 'v1', 'v3', 'dm')
_FD_STEP = (1e-4, 1e-5, 1e-5, 1e-4)
N = len(STATE_NAMES)
#: Standard deviation of v3 [m/s] at rest: the flow across the body (the angle of attack)
#: stays small however fast the glider leaves the surface.
_REST_V3_STD = 0.01
#: Steps of RK4 per unit of the stiffness rate: RK4 is stable up to about 2.79 on the
#: negative real axis; so many steps keep any state's prediction finite.
_RK4_STABLE = 2.5
#: Most RK4 steps of one prediction interval: a prediction that would need more (a state
#: so wild that its stiffness asks for them) restarts the velocity from rest instead, so
#: that no input can hold the filter in a prediction (about 3 s of this machine).
MAX_STEPS = 20_000
#: Shortest ``max_step`` [s]: ``max_gap`` / ``max_step`` stays below :data:`MAX_STEPS`.
MIN_STEP = 0.05


#: Raised by ``FlightObserverConfig.from_parameters(..., strict=True)``.
FlightConfigError = ConfigError


class InputAhead(ValueError):
    """An input stamped more than ``max_gap`` after the estimate (a gap of the depths that
    the inputs go on through): not used now, kept as the candidate for a start there; not
    an error."""


def _step_length(value):
    if positive(value) is not None or value < MIN_STEP:
        return f'must be a finite number >= {MIN_STEP} [s]'
    return None


def _gap(value):
    if positive(value) is not None or value / MIN_STEP > MAX_STEPS:
        return f'must be a finite number > 0 and <= {MAX_STEPS * MIN_STEP:g} [s]'
    return None


def _history(value):
    if not (isinstance(value, int) and 1 <= value <= 10_000_000):
        return 'must be a whole number in 1..10000000'
    return None


#: The flight observer's parameters (flat names, defaults, descriptions, checks).
SCHEMA = (
    Param('vehicle_file', '', 'vehicle YAML (empty: the shipped shallow Slocum)'),
    Param('depth_std', 0.052, 'depth noise [m]: sensor, timing jitter and waves', std),
    Param('accel_noise', 1.5e-3, 'white acceleration noise on v1, v3 [m/s/sqrt(s)]',
          noise),
    Param('trim_noise', 2.1e-4, 'random walk of the net-buoyancy trim dm [kg/sqrt(s)]',
          noise),
    Param('trim_std', 0.05, 'initial standard deviation of dm [kg]', std),
    Param('speed_rel_std', 0.037, 'relative speed error of the glide-angle model (1 deg at '
          '25 deg glides), added to the published covariance', noise),
    Param('input_change_noise', 0.5, 'error of a held pitch or buoyancy input, as a fraction '
          'of its change at the last sample (transitions between samples)', non_negative),
    Param('surface_depth', 0.5, 'shallower than this the glider is at the surface [m]',
          non_negative),
    Param('surface_speed_std', 0.17, 'standard deviation of v1 (along the body) about rest '
          'at the surface, where the glider may start to sink at any time: a speed between '
          'rest and a 0.3 m/s glide, 0.3 / sqrt(3) [m/s]', std),
    Param('max_step', 1.0, f'longest RK4 step of a prediction [s] (at least {MIN_STEP})',
          _step_length),
    Param('max_gap', 600.0, 'a depth further than this [s] after the estimate (a gap in the '
          'log) starts the filter again at it; one further before it (a clock set back) is '
          'refused, and a second one within this after it starts the filter again there; '
          'inputs further before the estimate are refused, further after it held for a '
          'start there', _gap),
    Param('pitch_rate', True, 'use the pitch rate of successive pitch samples'),
    Param('max_pitch_rate_gap', 30.0, 'pitch samples further apart give no rate [s]',
          positive),
    Param('body_frame', 'base_link_frd', 'frame id of pitch and buoyancy change'),
    Param('world_frame', 'map_ned', 'frame id of depth and density'),
    Param('history_depth', 1000, 'history of the estimate publishers: a subscriber may fall '
          'this many estimates behind and lose none (a whole replayed log: its depth count)',
          _history),
)
DEFAULTS = schema_defaults(SCHEMA)


@dataclasses.dataclass(frozen=True)
class FlightObserverConfig:
    """Everything the flight observer needs, validated. :meth:`from_parameters` is the one
    place for defaults and checks; :meth:`build` returns the :class:`FlightObserver`.

    Attributes are the :data:`SCHEMA` parameters (SI units) and the loaded ``vehicle``;
    ``problems`` lists what was replaced by a default (non-strict).
    """

    vehicle: Vehicle
    depth_std: float = 0.052
    accel_noise: float = 1.5e-3
    trim_noise: float = 2.1e-4
    trim_std: float = 0.05
    speed_rel_std: float = 0.037
    input_change_noise: float = 0.5
    surface_depth: float = 0.5
    surface_speed_std: float = 0.17
    max_step: float = 1.0
    max_gap: float = 600.0
    pitch_rate: bool = True
    max_pitch_rate_gap: float = 30.0
    body_frame: str = 'base_link_frd'
    world_frame: str = 'map_ned'
    history_depth: int = 1000
    vehicle_file: str = ''
    problems: Tuple[str, ...] = ()

    SCHEMA = SCHEMA

    @classmethod
    def from_parameters(cls, mapping: Optional[Mapping] = None, strict: bool = False,
                        vehicle: Optional[Vehicle] = None) -> 'FlightObserverConfig':
        """Validate flat parameters (missing keys: defaults). Non-strict: a bad value or
        unknown key is recorded in ``problems`` and the default used; strict: raise
        :class:`~glider_ros.config.ConfigError` naming the key. ``vehicle`` replaces
        ``vehicle_file``."""
        r = ParameterReader(SCHEMA, mapping or {}, strict)
        if vehicle is None:
            try:
                vehicle = load_vehicle(r['vehicle_file'] or slocum_shallow_path())
            except GliderError as exc:
                r.problem(f'vehicle_file: {exc}; using the shipped shallow Slocum')
                vehicle = load_vehicle(slocum_shallow_path())
        values = {p.name: r[p.name] for p in SCHEMA}
        return cls(vehicle=vehicle, problems=tuple(r.problems), **values)

    def build(self, t0_ns: int = 0) -> 'FlightObserver':
        """The observer, starting at ``t0_ns`` at rest and at the surface."""
        return FlightObserver(self, t0_ns)


class Hull:
    """The vehicle file read as a volume-pump glider (module docstring): total mass
    ``m_g`` [kg], hull volume ``V_g`` [m^3], added masses, force coefficients at ``rho0``."""

    def __init__(self, vehicle: Vehicle):
        v = vehicle
        self.mg = v.m_h + v.m_bar
        self.volume = v.m / v.rho0 - v.actuators.mb_max / (2.0 * v.rho0)
        self.m1 = self.mg + v.m_f1
        self.m3 = self.mg + v.m_f3
        self.rho0, self.epsilon, self.g = v.rho0, v.epsilon, v.g
        self.K_D0, self.K_D, self.K_L0, self.K_L = v.K_D0, v.K_D, v.K_L0, v.K_L

    def net_weight(self, rho, pressure, volume_change, trim=0.0):
        """``m0 = m_g + dm - F_B / g`` [kg] (positive: heavy)."""
        return self.mg + trim - net_buoyancy(rho, pressure, self.volume, volume_change,
                                             self.epsilon, self.g) / self.g


class FlightObserver:
    """Extended Kalman filter of ``(z, v1, v3, dm)`` for a real log; see the module
    docstring. Feed inputs with :meth:`set_pitch`, :meth:`set_buoyancy_change`,
    :meth:`set_density` and measurements with :meth:`update_depth`, in any order within a
    stamp; the stamps of each series must not go back.

    Time rules (each refusal is a ``ValueError``; nothing already taken is lost): a depth
    older than the estimate, or at its stamp again, is refused. A depth more than
    ``max_gap`` after the estimate (a gap in the log) starts the filter again at it, at
    rest; one more than ``max_gap`` before it (a clock set back, or one wrong stamp) is
    refused, and a second one within ``max_gap`` after that one starts the filter again
    there (both: :attr:`jumps`). An input older than the last of its series, or more than
    ``max_gap`` before the estimate once it has started, is refused; one more than
    ``max_gap`` after it raises :class:`InputAhead` (not an error: the depths have a gap
    the inputs go on through). Of the inputs turned away for their distance, either side,
    the last of each series is given to the filter if it starts again within ``max_gap``
    of it (a clock set back brings its inputs before its depths); one older than
    the estimate but newer than the last holds from the estimate's time on. An input holds
    until the next one of its series, however old (a log that records a value when it
    changes).
    """

    def __init__(self, config: FlightObserverConfig, t0_ns: int = 0):
        from glider_ros.validation import InputLimits
        self.config = config
        self.hull = Hull(config.vehicle)
        c = config
        self._x = np.zeros(N)
        self._P = np.diag([1.0, c.surface_speed_std ** 2, _REST_V3_STD ** 2, c.trim_std ** 2])
        self.t_ns = int(t0_ns)
        self._gap_ns = int(round(c.max_gap * NS))
        #: Depths taken [m]: the vehicle's envelope with the validation margin.
        self.depth_range = InputLimits.for_vehicle(c.vehicle).ranges['z']
        # (stamp held from, value, change at this sample, the sample's own stamp)
        self._inputs = {'pitch': [], 'volume': [], 'density': []}
        self._q = [(self.t_ns, 0.0)]
        self._last_pitch = None
        self._jump = None                 # stamp of the last depth refused as a jump
        self._far = {}                    # kind: the last input refused for its distance
        self.last_innovation = None      # (y [m], S [m^2]) of the last depth update
        self.restarts = 0                 # predictions that were not finite (from rest)
        self.jumps = 0                    # restarts at a depth after a jump of its time
        self.started = False

    # -- inputs -------------------------------------------------------------------------------
    def _set(self, kind, t_ns, value, low, high, unit):
        value = float(value)
        if not (math.isfinite(value) and low <= value <= high):
            raise ValueError(f'{kind} {value} {unit} is outside [{low}, {high}]')
        own = int(t_ns)
        series = self._inputs[kind]
        if self.started and abs(own - self.t_ns) > self._gap_ns:
            self._far[kind] = (own, value)
            ahead = own > self.t_ns
            raise (InputAhead if ahead else ValueError)(
                f'{kind} stamped {own / NS:.3f} s is more than max_gap '
                f'{self.config.max_gap:g} s {"after" if ahead else "before"} the estimate '
                f'({self.t_ns / NS:.3f} s)' + ('; held for a start there' if ahead else ''))
        if series and own < series[-1][3]:
            raise ValueError(f'{kind} stamped {own / NS:.3f} s is older than the last '
                             f'{kind} ({series[-1][3] / NS:.3f} s)')
        t_ns = max(own, self.t_ns)
        if series and series[-1][0] == t_ns:
            before = series[-2][1] if len(series) > 1 else value
            series[-1] = (t_ns, value, abs(value - before), own)
        else:
            series.append((t_ns, value, abs(value - series[-1][1]) if series else 0.0, own))
        if not self.started:
            # Before the first depth: the last max_gap of each input, and the one before.
            cut = own - self._gap_ns
            self._inputs[kind] = [item for item in series if item[3] < cut][-1:] + \
                [item for item in series if item[3] >= cut]

    def set_pitch(self, t_ns: int, theta: float):
        """Measured pitch ``theta`` [rad] at ``t_ns``. The pitch rate from the previous
        sample, ``(theta - theta_prev) / dt``, holds from ``t_ns`` on like the pitch (so an
        input only ever acts after its stamp, whatever order a stamp's messages come in)."""
        self._set('pitch', t_ns, theta, -math.pi / 2, math.pi / 2, 'rad')
        t_ns = int(t_ns)
        last = self._last_pitch
        q = 0.0
        if self.config.pitch_rate and last is not None and t_ns > last[0] and \
                (t_ns - last[0]) / NS <= self.config.max_pitch_rate_gap:
            q = (theta - last[1]) / ((t_ns - last[0]) / NS)
        if last is None or t_ns > last[0]:
            stamp = max(t_ns, self.t_ns)
            while self._q and self._q[-1][0] >= stamp:
                self._q.pop()
            self._q.append((stamp, q))
            self._last_pitch = (t_ns, float(theta))
            if not self.started:
                self._q = [item for item in self._q[:-1] if item[0] >= t_ns - self._gap_ns] \
                    + self._q[-1:]

    def set_buoyancy_change(self, t_ns: int, volume: float):
        """Volume the buoyancy engine adds ``dV`` [m^3] (positive: more buoyant)."""
        self._set('volume', t_ns, volume, -0.01, 0.01, 'm^3')

    def set_density(self, t_ns: int, rho: float):
        """In-situ density [kg/m^3]."""
        self._set('density', t_ns, rho, 900.0, 1100.0, 'kg/m^3')

    def ready(self) -> bool:
        """Whether pitch and buoyancy change have been given (density defaults to rho0)."""
        return bool(self._inputs['pitch']) and bool(self._inputs['volume'])

    def _held(self, series, t_ns, default, field=1):
        value = default
        for item in series:
            if item[0] <= t_ns:
                value = item[field]
            else:
                break
        return value

    # -- model --------------------------------------------------------------------------------
    def _rhs(self, v1, v3, th, q, rho, m0):
        h = self.hull
        V2 = v1 * v1 + v3 * v3
        alpha = math.atan2(v3, v1)
        k = rho / h.rho0 * V2
        L = (h.K_L0 + h.K_L * alpha) * k
        D = (h.K_D0 + h.K_D * alpha * alpha) * k
        sa, ca = math.sin(alpha), math.cos(alpha)
        st, ct = math.sin(th), math.cos(th)
        g = h.g
        return ((-h.m3 * v3 * q - m0 * g * st + L * sa - D * ca) / h.m1,
                (h.m1 * v1 * q + m0 * g * ct - L * ca - D * sa) / h.m3,
                -v1 * st + v3 * ct)

    def _stiffness(self, v1, v3, rho):
        """A bound on the fastest rate [1/s] of the velocity's response (the derivatives of
        lift and drag by v1 and v3, over the smaller mass): large when the flow comes from
        far off the nose (a filter's wild estimate), where K_D alpha^2 is large."""
        h = self.hull
        V = math.hypot(v1, v3)
        a = abs(math.atan2(v3, v1))
        return rho / h.rho0 * V * (2.0 * (abs(h.K_D0) + abs(h.K_D) * a * (a + 1.0))
                                   + abs(h.K_L0) + abs(h.K_L) * (1.0 + a)) / min(h.m1, h.m3)

    def _steps(self, x, dt, rho):
        """RK4 steps over ``dt`` [s] from state ``x``: at most ``max_step`` long, and short
        enough for the state's stiffness."""
        return max(1, math.ceil(dt / self.config.max_step - 1e-9),
                   math.ceil(dt * self._stiffness(x[1], x[2], rho) / _RK4_STABLE - 1e-9))

    def _step(self, x, dt, th, q, rho, volume, n=None):
        """The state after ``dt`` [s] in ``n`` RK4 steps (default :meth:`_steps`; a
        Jacobian's perturbed states take the same as the state itself)."""
        z, v1, v3, dm = x
        h = self.hull
        pressure = rho * h.g * max(z, 0.0)
        m0 = h.net_weight(rho, pressure, volume, dm)
        if n is None:
            n = self._steps(x, dt, rho)
        hh = dt / n
        f = self._rhs
        for _ in range(n):
            a1, a3, az = f(v1, v3, th, q, rho, m0)
            b1, b3, bz = f(v1 + 0.5 * hh * a1, v3 + 0.5 * hh * a3, th, q, rho, m0)
            c1, c3, cz = f(v1 + 0.5 * hh * b1, v3 + 0.5 * hh * b3, th, q, rho, m0)
            d1, d3, dz = f(v1 + hh * c1, v3 + hh * c3, th, q, rho, m0)
            v1 += hh / 6.0 * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
            v3 += hh / 6.0 * (a3 + 2.0 * b3 + 2.0 * c3 + d3)
            z += hh / 6.0 * (az + 2.0 * bz + 2.0 * cz + dz)
        return [z, v1, v3, dm]

    def _predict(self, t_ns):
        t_ns = int(t_ns)
        if t_ns <= self.t_ns:
            return
        t = self.t_ns
        stamps = sorted({item[0] for series in self._inputs.values() for item in series
                         if t < item[0] < t_ns} | {s for s, _ in self._q if t < s < t_ns})
        for end in stamps + [t_ns]:
            self._predict_interval(t, end)
            t = end
        self.t_ns = t_ns
        for kind, series in self._inputs.items():
            held = [item for item in series if item[0] <= t_ns][-1:]
            self._inputs[kind] = held + [item for item in series if item[0] > t_ns]
        keep = [item for item in self._q if item[0] > t_ns]
        self._q = [(t_ns, self._held(self._q, t_ns, 0.0))] + keep

    def _predict_interval(self, t0, t1):
        c = self.config
        dt = (t1 - t0) / NS
        th = self._held(self._inputs['pitch'], t0, None)
        volume = self._held(self._inputs['volume'], t0, None)
        rho = self._held(self._inputs['density'], t0, self.hull.rho0)
        q = self._held(self._q, t0, 0.0)
        if th is None or volume is None or self._x[0] < c.surface_depth:
            # Not flying (no inputs yet, or at the surface): at rest, the trim drifts.
            self._rest(dt)
            return
        x = self._x.tolist()
        n = self._steps(x, dt, rho)
        if n > MAX_STEPS:
            # A state so stiff (a wild estimate) that its prediction would hold the filter
            # for long: the velocity starts again from rest, counted, as below.
            self.restarts += 1
            self._rest(dt)
            return
        xn = np.array(self._step(x, dt, th, q, rho, volume, n))
        F = np.empty((N, N))
        finite = bool(np.all(np.isfinite(xn)))
        for j in range(N if finite else 0):
            xp = list(x)
            xp[j] += _FD_STEP[j]
            F[:, j] = (np.array(self._step(xp, dt, th, q, rho, volume, n)) - xn) / _FD_STEP[j]
        if not (finite and np.all(np.isfinite(F))):
            # A prediction that is not a number (a state far outside the flight model): the
            # velocity starts again from rest, counted; the estimate never becomes NaN.
            self.restarts += 1
            self._rest(dt)
            return
        Q = np.diag([0.0, c.accel_noise ** 2 * dt, c.accel_noise ** 2 * dt,
                     c.trim_noise ** 2 * dt])
        if c.input_change_noise > 0.0:
            # An input held while it changes: its error over the interval is taken as a
            # fraction of its change at the last sample (pump and pitch transitions).
            for kind, eps in (('pitch', 1e-5), ('volume', 1e-7)):
                sigma = c.input_change_noise * self._held(self._inputs[kind], t0, 0.0, 2)
                if sigma > 0.0:
                    args = (th + eps, q, rho, volume) if kind == 'pitch' else \
                        (th, q, rho, volume + eps)
                    g = (np.array(self._step(x, dt, *args, n)) - xn) / eps
                    Q = Q + sigma ** 2 * np.outer(g, g)
        self._x = xn
        self._P = F @ self._P @ F.T + Q

    def _rest(self, dt):
        """The velocity at rest with the surface's uncertainty, over ``dt`` [s]."""
        c = self.config
        self._x[1] = self._x[2] = 0.0
        self._P[1:3, :] = 0.0
        self._P[:, 1:3] = 0.0
        self._P[1, 1] = c.surface_speed_std ** 2
        self._P[2, 2] = _REST_V3_STD ** 2
        self._P[3, 3] += c.trim_noise ** 2 * dt
        self._P[0, 0] += 0.01 * dt

    # -- measurements -------------------------------------------------------------------------
    def update_depth(self, t_ns: int, z: float, variance: float = 0.0):
        """Fuse a depth ``z`` [m] (positive down) measured at ``t_ns`` with the sensor's
        ``variance`` [m^2] (added to ``depth_std**2``).

        Returns
        -------
        (y, S) : tuple of float
            Innovation [m] and its variance [m^2].

        Raises
        ------
        ValueError
            For a non-finite depth or variance, a depth outside :attr:`depth_range`, or a
            stamp that the time rules of the class refuse.
        """
        z = float(z)
        variance = float(variance)
        t_ns = int(t_ns)
        if not (math.isfinite(z) and math.isfinite(variance) and variance >= 0.0):
            raise ValueError(f'a depth needs a finite z and variance >= 0 (got {z}, {variance})')
        low, high = self.depth_range
        if not low <= z <= high:
            raise ValueError(f'depth {z:g} m is outside [{low:g}, {high:g}] m (the vehicle\'s '
                             'envelope)')
        if self.started and t_ns - self.t_ns > self._gap_ns:
            self.jumps += 1                 # a gap: the filter starts again here
            self._start(t_ns, z)
        elif self.started and self.t_ns - t_ns > self._gap_ns:
            jump, self._jump = self._jump, t_ns
            if jump is None or not 0 < t_ns - jump <= self._gap_ns:
                raise ValueError(f'depth at {t_ns / NS:.3f} s is {(self.t_ns - t_ns) / NS:.0f} '
                                 f's before the estimate ({self.t_ns / NS:.3f} s), more than '
                                 f'max_gap {self.config.max_gap:g} s: a next depth within '
                                 'max_gap after it starts the filter again there')
            self.jumps += 1                 # a clock set back, confirmed
            self._start(t_ns, z)
        elif t_ns < self.t_ns:
            raise ValueError(f'depth at {t_ns / NS:.3f} s is older than the estimate '
                             f'({self.t_ns / NS:.3f} s)')
        elif self.started and t_ns == self.t_ns:
            raise ValueError(f'a second depth at {t_ns / NS:.3f} s, the stamp of the estimate')
        elif not self.started:
            self._start(t_ns, z)
        self._jump = None
        self._predict(t_ns)
        R = self.config.depth_std ** 2 + variance
        P = self._P
        y = z - self._x[0]
        S = P[0, 0] + R
        if z < self.config.surface_depth or self._x[0] < self.config.surface_depth:
            K = np.zeros(N)
            K[0] = P[0, 0] / S
        else:
            K = P[:, 0] / S
        self._x = self._x + K * y
        KH = np.zeros((N, N))
        KH[:, 0] = K
        I_KH = np.eye(N) - KH
        self._P = I_KH @ P @ I_KH.T + R * np.outer(K, K)
        self.last_innovation = (float(y), float(S))
        return self.last_innovation

    def _start(self, t_ns, z):
        """Start (again) at the depth ``z`` [m] stamped ``t_ns``: at rest there, the trim
        kept. Of each input: the samples up to ``max_gap`` after ``t_ns`` (none further,
        which would be another clock's), the last one refused for its distance if it is
        that near and newer, and the one held at ``t_ns``, however old."""
        if self.started:
            c = self.config
            self._x = np.array([z, 0.0, 0.0, self._x[3]])
            self._P = np.diag([1.0, c.surface_speed_std ** 2, _REST_V3_STD ** 2,
                               self._P[3, 3]])
        self.started = True
        self._x[0] = z
        self.t_ns = t_ns
        end = t_ns + self._gap_ns
        for kind, series in self._inputs.items():
            kept = [item for item in series if item[3] <= end]
            far = self._far.get(kind)
            if far is not None and abs(far[0] - t_ns) <= self._gap_ns and \
                    (not kept or far[0] > kept[-1][3]):
                kept.append((far[0], far[1], 0.0, far[0]))
            held = [item for item in kept if item[3] <= t_ns][-1:]
            self._inputs[kind] = [(max(item[3], t_ns), *item[1:])
                                  for item in held + [i for i in kept if i[3] > t_ns]]
        self._far.clear()
        held = [item for item in self._q if item[0] <= t_ns][-1:]
        self._q = [(t_ns, q) for _, q in held] + [i for i in self._q if t_ns < i[0] <= end] \
            or [(t_ns, 0.0)]
        pitches = self._inputs['pitch']
        if self._last_pitch is None or not pitches or self._last_pitch[0] != pitches[-1][3]:
            self._last_pitch = (pitches[-1][3], pitches[-1][1]) if pitches else None

    # -- outputs ------------------------------------------------------------------------------
    @property
    def x(self) -> np.ndarray:
        """Estimate ``(z, v1, v3, dm)`` [m, m/s, m/s, kg]."""
        return self._x.copy()

    @property
    def P(self) -> np.ndarray:
        """Its covariance, 4 x 4 (the filter's; see :meth:`velocity` for the published)."""
        return self._P.copy()

    def pitch(self) -> Optional[float]:
        """The pitch [rad] held at the estimate's time (None before the first)."""
        return self._held(self._inputs['pitch'], self.t_ns, None)

    def velocity_covariance(self) -> np.ndarray:
        """Published 2 x 2 covariance of ``(v1, v3)``: the filter's plus the glide-angle
        model error ``speed_rel_std**2 v v'`` along the velocity."""
        v = self._x[1:3]
        return self._P[1:3, 1:3] + self.config.speed_rel_std ** 2 * np.outer(v, v)

    def velocity(self):
        """Body velocity ``(v1, v3, omega2)`` [m/s, m/s, rad/s] and its published 3 x 3
        covariance (omega2 is the measured pitch rate, given no variance)."""
        cov = np.zeros((3, 3))
        cov[:2, :2] = self.velocity_covariance()
        return (np.array([self._x[1], self._x[2], self._held(self._q, self.t_ns, 0.0)]),
                cov)

    def speed(self):
        """Speed through the water ``V`` [m/s] and its standard deviation [m/s]."""
        v1, v3 = self._x[1], self._x[2]
        V = math.hypot(v1, v3)
        if V < 1e-9:
            return 0.0, math.sqrt(max(self._P[1, 1], 0.0))
        j = np.array([v1, v3]) / V
        return V, math.sqrt(max(float(j @ self.velocity_covariance() @ j), 0.0))

    def vertical_speed(self) -> float:
        """Estimated depth rate through the water ``-v1 sin(theta) + v3 cos(theta)`` [m/s]
        """
        th = self.pitch() or 0.0
        return float(-self._x[1] * math.sin(th) + self._x[2] * math.cos(th))

    def horizontal_speed(self) -> float:
        """Estimated horizontal speed through the water ``v1 cos(theta) + v3 sin(theta)``."""
        th = self.pitch() or 0.0
        return float(self._x[1] * math.cos(th) + self._x[2] * math.sin(th))
