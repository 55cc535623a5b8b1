"""Vehicle parameters: masses, hydrodynamic coefficients and actuator limits.

A vehicle is described by a plain YAML mapping whose keys are the symbols of Leonard and
Graver (2001), section III-C, plus an ``actuators`` mapping of limits. ROGUE ships as the
default (:func:`rogue`).

An optional ``three_d`` mapping (:class:`ThreeD`) adds what the 3-D model of section II needs
(:mod:`~glider_dynamics.model3d`): the lateral added mass and inertias, the side force and
the roll and yaw moments, rotational damping, and the turning actuators the vehicle has (a
moving mass that rotates about e1, a rudder). Files without it load as before and fly the
planar model only. The shipped vehicles are listed by :data:`SHIPPED_VEHICLES`; their
sources are in ``docs/vehicles.md``.
"""

import dataclasses
import math
import os
from importlib import resources

import yaml

from .exceptions import VehicleParameterError

#: Required scalar keys of a vehicle file, with their units.
VEHICLE_KEYS = {
    'm': 'kg', 'm_h': 'kg', 'm_bar': 'kg', 'm_f1': 'kg', 'm_f3': 'kg', 'J2': 'kg m^2',
    'K_D0': 'N (s/m)^2', 'K_D': 'N (s/m)^2', 'K_L0': 'N (s/m)^2', 'K_L': 'N (s/m)^2',
    'K_M0': 'N m (s/m)^2', 'K_M': 'N m (s/m)^2',
}
#: Optional scalar keys with their defaults.
#: ``rho0`` (the density at which ``m`` and the K coefficients hold) and ``epsilon`` (hull
#: compressibility) matter only in an :class:`~glider_dynamics.environment.Environment`.
OPTIONAL_KEYS = {'g': 9.81, 'rho0': 1025.0, 'epsilon': 0.0}
OPTIONAL_UNITS = {'g': 'm/s^2', 'rho0': 'kg/m^3', 'epsilon': '1/Pa'}
#: Keys of the ``actuators`` mapping, with their units.
ACTUATOR_KEYS = {
    'mb_min': 'kg', 'mb_max': 'kg', 'u4_max': 'kg/s', 'rp1_min': 'm', 'rp1_max': 'm',
    'rp3_min': 'm', 'rp3_max': 'm', 'rp3_nominal': 'm', 'u1_max': 'N', 'u3_max': 'N',
}


@dataclasses.dataclass(frozen=True)
class ActuatorLimits:
    """Physical limits of the ballast pump and the moving-mass drive.

    Attributes
    ----------
    mb_min, mb_max : float
        Ballast mass range [kg] (tank empty, tank full).
    u4_max : float
        Largest pump rate magnitude ``|dm_b/dt|`` [kg/s].
    rp1_min, rp1_max, rp3_min, rp3_max : float
        Travel of the moving mass along body e1 and e3 [m].
    rp3_nominal : float
        Default vertical moving-mass position used to design glides [m].
    u1_max, u3_max : float
        Largest magnitude of the moving-mass inputs ``u1 = dP_p1/dt``, ``u3 = dP_p3/dt`` [N].
    """

    mb_min: float
    mb_max: float
    u4_max: float
    rp1_min: float
    rp1_max: float
    rp3_min: float
    rp3_max: float
    rp3_nominal: float
    u1_max: float
    u3_max: float

    def __post_init__(self):
        for key in ACTUATOR_KEYS:
            _check_finite('actuators.' + key, getattr(self, key))
        for lo, hi in (('mb_min', 'mb_max'), ('rp1_min', 'rp1_max'), ('rp3_min', 'rp3_max')):
            if not getattr(self, lo) < getattr(self, hi):
                raise VehicleParameterError(
                    f'actuators.{lo} must be less than actuators.{hi} '
                    f'(got {getattr(self, lo)} and {getattr(self, hi)})', 'actuators.' + lo)
        if self.mb_min < 0.0:
            raise VehicleParameterError(
                f'actuators.mb_min must be >= 0 kg (got {self.mb_min})', 'actuators.mb_min')
        for key in ('u4_max', 'u1_max', 'u3_max'):
            if not getattr(self, key) > 0.0:
                raise VehicleParameterError(
                    f'actuators.{key} must be > 0 (got {getattr(self, key)})',
                    'actuators.' + key)
        if not self.rp3_min <= self.rp3_nominal <= self.rp3_max:
            raise VehicleParameterError(
                f'actuators.rp3_nominal must lie in [rp3_min, rp3_max] '
                f'(got {self.rp3_nominal})', 'actuators.rp3_nominal')


#: Required keys of the optional ``three_d`` mapping, with their units (forces and moments in
#: the current frame, as in Zhang et al. 2013 and Mahmoudian et al. 2010).
THREE_D_KEYS = {
    'm_f2': 'kg', 'J1': 'kg m^2', 'J3': 'kg m^2',
    'K_beta': 'N (s/m)^2 / rad', 'K_MR': 'N m (s/m)^2 / rad', 'K_p': 'N m s (s/m)^2 / rad',
    'K_q': 'N m s (s/m)^2 / rad', 'K_MY': 'N m (s/m)^2 / rad', 'K_r': 'N m s (s/m)^2 / rad',
}
#: Optional keys of ``three_d`` with their defaults.
THREE_D_OPTIONAL = {'hull_cg': (0.0, 0.0, 0.0), 'D_f': ((0.0,) * 3,) * 3,
                    'translate_e3': False, 'servo_omega': 1.0, 'servo_zeta': 1.0}
#: Keys of ``three_d.roll_mass`` (present: the moving mass rotates about e1).
ROLL_MASS_KEYS = {'angle_max': 'rad', 'rate_max': 'rad/s'}
#: Keys of ``three_d.rudder`` (present: the vehicle has a rudder).
RUDDER_KEYS = {'angle_max': 'rad', 'rate_max': 'rad/s', 'K_SF_delta': 'N (s/m)^2 / rad',
               'K_MY_delta': 'N m (s/m)^2 / rad'}
#: Keys of the optional ``envelope`` mapping (the operating envelope), with their defaults
#: for a file without it: the full ocean depth and a speed no glider reaches.
ENVELOPE_KEYS = {'depth_max': 11000.0, 'speed_max': 3.0}
ENVELOPE_UNITS = {'depth_max': 'm', 'speed_max': 'm/s'}


@dataclasses.dataclass(frozen=True)
class Envelope:
    """The operating envelope of a vehicle: the physical bounds that inputs are checked
    against (:mod:`glider_ros.validation`).

    Attributes
    ----------
    depth_max : float
        Deepest depth the vehicle is flown to (its rated depth) [m], > 0.
    speed_max : float
        Largest speed through the water of a glide [m/s], > 0.
    """

    depth_max: float = ENVELOPE_KEYS['depth_max']
    speed_max: float = ENVELOPE_KEYS['speed_max']

    def __post_init__(self):
        _check_positive_keys(self, ENVELOPE_KEYS, 'envelope.')

    @classmethod
    def from_mapping(cls, data):
        """Build from the ``envelope`` mapping of a vehicle file (missing keys: their
        defaults); errors name the key."""
        if not isinstance(data, dict):
            raise VehicleParameterError("'envelope' must be a mapping", 'envelope')
        for key in data:
            if key not in ENVELOPE_KEYS:
                raise VehicleParameterError(f'unknown vehicle key envelope.{key}',
                                            f'envelope.{key}')
        return cls(**{key: _as_float(f'envelope.{key}', data[key]) for key in data})


@dataclasses.dataclass(frozen=True)
class RollMass:
    """A moving mass that rotates about body e1 (Seaglider, Spray, Seawing).

    At roll-mass angle ``gamma`` the mass sits at ``r_p = (r_p1, r_p3 sin gamma,
    r_p3 cos gamma)``: ``r_p3`` is its offset below the e1 axis at ``gamma = 0`` and positive
    ``gamma`` moves it to starboard (+e2), which rolls the vehicle to starboard.

    Attributes
    ----------
    angle_max : float
        Largest rotation ``|gamma|`` [rad].
    rate_max : float
        Largest rotation rate [rad/s] (for the simulator's rate limit).
    """

    angle_max: float
    rate_max: float

    def __post_init__(self):
        _check_positive_keys(self, ROLL_MASS_KEYS, 'three_d.roll_mass.')
        if not self.angle_max <= math.pi:
            raise VehicleParameterError(
                f'three_d.roll_mass.angle_max must be <= pi rad (got {self.angle_max})',
                'three_d.roll_mass.angle_max')


@dataclasses.dataclass(frozen=True)
class Rudder:
    """A rudder: side force ``K_SF_delta delta V^2`` and yaw moment ``K_MY_delta delta V^2``
    in the current frame, for rudder angle ``delta`` [rad].

    Positive ``delta`` turns the vehicle to starboard: ``K_MY_delta > 0`` (a yaw moment to
    starboard) and ``K_SF_delta < 0`` for a rudder aft of the centre of buoyancy.

    Attributes
    ----------
    angle_max, rate_max : float
        Largest deflection [rad] and deflection rate [rad/s].
    K_SF_delta : float
        Side-force slope [N (s/m)^2 / rad].
    K_MY_delta : float
        Yaw-moment slope [N m (s/m)^2 / rad].
    """

    angle_max: float
    rate_max: float
    K_SF_delta: float
    K_MY_delta: float

    def __post_init__(self):
        _check_positive_keys(self, {'angle_max': '', 'rate_max': ''}, 'three_d.rudder.')
        for key in ('K_SF_delta', 'K_MY_delta'):
            _check_finite('three_d.rudder.' + key, getattr(self, key))
        if not self.angle_max < math.pi / 2:
            raise VehicleParameterError(
                f'three_d.rudder.angle_max must be < pi/2 rad (got {self.angle_max})',
                'three_d.rudder.angle_max')


@dataclasses.dataclass(frozen=True)
class ThreeD:
    """Parameters of the 3-D model (section II, eq. (18)) beyond those of the planar model.

    Hydrodynamic forces and moments are modelled in the current frame:
    ``D = (K_D0 + K_D alpha^2) V^2``, ``SF = K_beta beta V^2``,
    ``L = (K_L0 + K_L alpha) V^2``, ``T1 = (K_MR beta + K_p Omega1) V^2``,
    ``T2 = (K_M0 + K_M alpha + K_q Omega2) V^2``, ``T3 = (K_MY beta + K_r Omega3) V^2``, plus
    the rudder's terms.

    Attributes
    ----------
    m_f2 : float
        Added mass along e2 [kg].
    J1, J3 : float
        Roll and yaw inertia, body plus added [kg m^2] (``J2`` is the planar model's).
    K_beta, K_MR, K_p, K_q, K_MY, K_r : float
        Side force and roll, pitch and yaw moment coefficients (see above). ``K_q`` must be
        0 for the 3-D model to restrict to the planar model, which has no pitch damping.
    hull_cg : tuple of 3 float
        Centre of mass of the hull mass ``m_h`` relative to the centre of buoyancy [m] (the
        paper's ``m_w r_w`` with ``m_w = m_h``); default 0 as in the paper. Nonzero values
        are for the 3-D model only.
    D_f : tuple of 3 tuples of 3 float
        Added-mass cross term of the fluid kinetic energy (paper, before (13)) [kg m]:
        ``P += D_f^T Omega``, ``Pi += D_f v``; default 0 as in the paper.
    translate_e3 : bool
        The moving mass also moves along e3 (ROGUE's two-axis drive); otherwise it stays at
        ``actuators.rp3_nominal`` below the e1 axis.
    roll_mass : RollMass or None
        Present when the moving mass rotates about e1.
    rudder : Rudder or None
        Present when the vehicle has a rudder.
    servo_omega, servo_zeta : float
        Natural frequency [rad/s] and damping ratio of the moving-mass position servo
        (:class:`~glider_dynamics.model3d.MassServo`) that holds the mass at its setting.
    """

    m_f2: float
    J1: float
    J3: float
    K_beta: float
    K_MR: float
    K_p: float
    K_q: float
    K_MY: float
    K_r: float
    hull_cg: tuple = (0.0, 0.0, 0.0)
    D_f: tuple = ((0.0,) * 3,) * 3
    translate_e3: bool = False
    roll_mass: object = None
    rudder: object = None
    servo_omega: float = 1.0
    servo_zeta: float = 1.0

    def __post_init__(self):
        for key in list(THREE_D_KEYS) + ['servo_omega', 'servo_zeta']:
            _check_finite('three_d.' + key, getattr(self, key))
        for key in ('J1', 'J3', 'servo_omega', 'servo_zeta'):
            if not getattr(self, key) > 0.0:
                raise VehicleParameterError(
                    f'three_d.{key} must be > 0 (got {getattr(self, key)})', 'three_d.' + key)
        if self.m_f2 < 0.0:
            raise VehicleParameterError(
                f'three_d.m_f2 must be >= 0 (got {self.m_f2})', 'three_d.m_f2')
        for key in ('K_p', 'K_q', 'K_r'):
            if getattr(self, key) > 0.0:
                raise VehicleParameterError(
                    f'three_d.{key} must be <= 0: a rotational damping coefficient '
                    f'(got {getattr(self, key)})', 'three_d.' + key)
        for i, value in enumerate(self.hull_cg):
            _check_finite(f'three_d.hull_cg[{i}]', value)
        for i, row in enumerate(self.D_f):
            for j, value in enumerate(row):
                _check_finite(f'three_d.D_f[{i}][{j}]', value)

    @property
    def has_hull_offset(self):
        """True when ``hull_cg`` or ``D_f`` is nonzero (not representable in the plane)."""
        return any(self.hull_cg) or any(any(row) for row in self.D_f)

    @property
    def turning(self):
        """Names of the turning actuators: a subset of ``('roll_mass', 'rudder')``."""
        return tuple(n for n in ('roll_mass', 'rudder') if getattr(self, n) is not None)

    @classmethod
    def from_mapping(cls, data):
        """Build from the ``three_d`` mapping of a vehicle file; errors name the key."""
        if not isinstance(data, dict):
            raise VehicleParameterError("'three_d' must be a mapping", 'three_d')
        known = set(THREE_D_KEYS) | set(THREE_D_OPTIONAL) | {'roll_mass', 'rudder'}
        for key in data:
            if key not in known:
                raise VehicleParameterError(
                    f'unknown vehicle key three_d.{key}', f'three_d.{key}')
        for key in THREE_D_KEYS:
            if key not in data:
                raise VehicleParameterError(
                    f'missing vehicle key three_d.{key}', f'three_d.{key}')
        values = {key: _as_float('three_d.' + key, data[key]) for key in THREE_D_KEYS}
        for key in ('servo_omega', 'servo_zeta'):
            if key in data:
                values[key] = _as_float('three_d.' + key, data[key])
        if 'translate_e3' in data:
            if not isinstance(data['translate_e3'], bool):
                raise VehicleParameterError(
                    f"vehicle key 'three_d.translate_e3' must be true or false, got "
                    f"{data['translate_e3']!r}", 'three_d.translate_e3')
            values['translate_e3'] = data['translate_e3']
        if 'hull_cg' in data:
            values['hull_cg'] = _vector('three_d.hull_cg', data['hull_cg'])
        if 'D_f' in data:
            rows = data['D_f']
            if not isinstance(rows, (list, tuple)) or len(rows) != 3:
                raise VehicleParameterError(
                    "vehicle key 'three_d.D_f' must be a list of 3 rows of 3 numbers",
                    'three_d.D_f')
            values['D_f'] = tuple(_vector(f'three_d.D_f[{i}]', row) for i, row in
                                  enumerate(rows))
        if 'roll_mass' in data:
            values['roll_mass'] = RollMass(
                **_sub_mapping(data['roll_mass'], 'three_d.roll_mass', ROLL_MASS_KEYS))
        if 'rudder' in data:
            values['rudder'] = Rudder(**_sub_mapping(data['rudder'], 'three_d.rudder',
                                                     RUDDER_KEYS))
        return cls(**values)

    def to_mapping(self):
        """The ``three_d`` mapping that :meth:`from_mapping` accepts."""
        data = {key: getattr(self, key) for key in THREE_D_KEYS}
        data['hull_cg'] = list(self.hull_cg)
        data['D_f'] = [list(row) for row in self.D_f]
        data['translate_e3'] = self.translate_e3
        data['servo_omega'] = self.servo_omega
        data['servo_zeta'] = self.servo_zeta
        if self.roll_mass is not None:
            data['roll_mass'] = dataclasses.asdict(self.roll_mass)
        if self.rudder is not None:
            data['rudder'] = dataclasses.asdict(self.rudder)
        return data


@dataclasses.dataclass(frozen=True)
class Vehicle:
    """Parameters of the planar glider model, eqs. (19)-(29) of Leonard and Graver (2001).

    Attributes
    ----------
    m : float
        Mass of the displaced fluid [kg].
    m_h : float
        Uniformly distributed hull mass [kg].
    m_bar : float
        Movable point mass [kg].
    m_f1, m_f3 : float
        Added masses along body e1 and e3 [kg].
    J2 : float
        Pitch inertia, body plus added, ``J2 = (J_s + J_f)_22`` [kg m^2].
    K_D0, K_D : float
        Drag coefficients, ``D = (K_D0 + K_D alpha^2) V^2`` [N (s/m)^2].
    K_L0, K_L : float
        Lift coefficients, ``L = (K_L0 + K_L alpha) V^2`` [N (s/m)^2].
    K_M0, K_M : float
        Viscous moment coefficients, ``M_DL = (K_M0 + K_M alpha) V^2`` [N m (s/m)^2].
    g : float
        Gravitational acceleration [m/s^2].
    rho0 : float
        Reference density [kg/m^3]: ``m`` is the displaced mass and the K coefficients are
        ``1/2 rho0 S C`` at this density (used only with an environment).
    epsilon : float
        Hull compressibility [1/Pa]: the hull volume is ``(m / rho0) (1 - epsilon p)`` at
        gauge pressure p (used only with an environment).
    actuators : ActuatorLimits
        Limits of the ballast and moving-mass actuators.
    name : str
        A label for messages and plots.
    three_d : ThreeD or None
        The 3-D model's parameters and turning actuators; None for a planar-only vehicle.
    envelope : Envelope
        Operating envelope (rated depth, largest speed); defaults when the file has none.
    """

    m: float
    m_h: float
    m_bar: float
    m_f1: float
    m_f3: float
    J2: float
    K_D0: float
    K_D: float
    K_L0: float
    K_L: float
    K_M0: float
    K_M: float
    actuators: ActuatorLimits
    g: float = 9.81
    rho0: float = 1025.0
    epsilon: float = 0.0
    name: str = 'vehicle'
    three_d: object = None
    envelope: Envelope = dataclasses.field(default_factory=lambda: Envelope())

    def __post_init__(self):
        for key in list(VEHICLE_KEYS) + list(OPTIONAL_KEYS):
            _check_finite(key, getattr(self, key))
        for key in ('m', 'm_h', 'm_bar', 'J2', 'g', 'K_D', 'K_L', 'rho0'):
            if not getattr(self, key) > 0.0:
                raise VehicleParameterError(
                    f'{key} must be > 0 (got {getattr(self, key)})', key)
        if not 0.0 <= self.epsilon < 1e-6:
            raise VehicleParameterError(
                f'epsilon must be in [0, 1e-6) 1/Pa (got {self.epsilon})', 'epsilon')
        for key in ('m_f1', 'm_f3', 'K_D0'):
            if getattr(self, key) < 0.0:
                raise VehicleParameterError(
                    f'{key} must be >= 0 (got {getattr(self, key)})', key)
        if not self.m_bar < self.m:
            raise VehicleParameterError(
                f'm_bar must be less than m (got m_bar={self.m_bar}, m={self.m})', 'm_bar')
        if not self.m_h + self.m_bar < self.m + self.actuators.mb_max:
            raise VehicleParameterError(
                'the vehicle can never be made heavier than the displaced fluid: '
                'm_h + m_bar + actuators.mb_max must exceed m', 'actuators.mb_max')

    def require_planar(self):
        """Raise :class:`VehicleParameterError` when the planar model (19)-(29) cannot
        represent this vehicle (a hull centre of mass off the centre of buoyancy, or an
        added-mass cross term: terms the planar equations do not have)."""
        if self.three_d is not None and self.three_d.has_hull_offset:
            key = 'three_d.hull_cg' if any(self.three_d.hull_cg) else 'three_d.D_f'
            raise VehicleParameterError(
                f'vehicle {self.name} has {key} nonzero, which the planar model (19)-(29) '
                'does not represent: use the 3-D model (glider_dynamics.model3d)', key)

    def require_3d(self):
        """The :class:`ThreeD` parameters, or :class:`VehicleParameterError` naming the key."""
        if self.three_d is None:
            raise VehicleParameterError(
                f"vehicle {self.name} has no 'three_d' section: the 3-D model needs its "
                'lateral parameters (see docs/vehicles.md)', 'three_d')
        return self.three_d

    @property
    def neutral_ballast(self):
        """Ballast mass [kg] at which the vehicle is neutrally buoyant (m_0 = 0)."""
        return self.m - self.m_h - self.m_bar

    @classmethod
    def from_mapping(cls, data, name='vehicle'):
        """Build a vehicle from a mapping such as a parsed YAML file.

        Parameters
        ----------
        data : Mapping
            Keys of :data:`VEHICLE_KEYS`, optionally ``g``, and an ``actuators`` mapping
            with the keys of :data:`ACTUATOR_KEYS`.
        name : str
            Label for the vehicle.

        Raises
        ------
        VehicleParameterError
            On an unknown or missing key, or a non-finite or non-physical value; the message
            names the key.
        """
        if not isinstance(data, dict):
            raise VehicleParameterError(
                f'a vehicle description must be a mapping, got {type(data).__name__}')
        known = set(VEHICLE_KEYS) | set(OPTIONAL_KEYS) | {'actuators', 'name', 'three_d',
                                                          'envelope'}
        for key in data:
            if key not in known:
                raise VehicleParameterError(f'unknown vehicle key {key!r}', str(key))
        for key in VEHICLE_KEYS:
            if key not in data:
                raise VehicleParameterError(f'missing vehicle key {key!r}', key)
        if 'actuators' not in data:
            raise VehicleParameterError("missing vehicle key 'actuators'", 'actuators')
        act = data['actuators']
        if not isinstance(act, dict):
            raise VehicleParameterError("'actuators' must be a mapping", 'actuators')
        for key in act:
            if key not in ACTUATOR_KEYS:
                raise VehicleParameterError(
                    f'unknown vehicle key actuators.{key}', f'actuators.{key}')
        for key in ACTUATOR_KEYS:
            if key not in act:
                raise VehicleParameterError(
                    f'missing vehicle key actuators.{key}', f'actuators.{key}')
        values = {key: _as_float(key, data[key]) for key in VEHICLE_KEYS}
        for key, default in OPTIONAL_KEYS.items():
            values[key] = _as_float(key, data.get(key, default))
        limits = ActuatorLimits(
            **{key: _as_float('actuators.' + key, act[key]) for key in ACTUATOR_KEYS})
        three_d = ThreeD.from_mapping(data['three_d']) if 'three_d' in data else None
        envelope = Envelope.from_mapping(data['envelope']) if 'envelope' in data \
            else Envelope()
        return cls(actuators=limits, name=str(data.get('name', name)), three_d=three_d,
                   envelope=envelope, **values)

    @classmethod
    def from_yaml(cls, path):
        """Load a vehicle from a YAML file; see :meth:`from_mapping`.

        Raises
        ------
        VehicleParameterError
            If the file cannot be read or parsed, or its content is invalid.
        """
        try:
            with open(path, encoding='utf-8') as stream:
                data = yaml.safe_load(stream)
        except OSError as exc:
            raise VehicleParameterError(
                f'cannot read vehicle file {path}: {exc.strerror}') from exc
        except UnicodeDecodeError as exc:
            raise VehicleParameterError(
                f'vehicle file {path} is not UTF-8 text: {exc.reason} at byte '
                f'{exc.start}') from exc
        except yaml.YAMLError as exc:
            raise VehicleParameterError(
                f'vehicle file {path} is not valid YAML: {_one_line(exc)}') from exc
        except ValueError as exc:       # a scalar the YAML types cannot hold: an integer of
            raise VehicleParameterError(    # more than 4300 digits, a date 2024-13-45
                f'vehicle file {path} has a value YAML cannot read: {_one_line(exc)}') from exc
        name = os.path.splitext(os.path.basename(str(path)))[0]
        try:
            return cls.from_mapping(data, name=name)
        except VehicleParameterError as exc:
            raise VehicleParameterError(f'{path}: {exc}', exc.key) from exc

    def to_mapping(self):
        """Return the vehicle as a plain mapping that :meth:`from_mapping` accepts."""
        data = {key: getattr(self, key) for key in list(VEHICLE_KEYS) + list(OPTIONAL_KEYS)}
        data['actuators'] = dataclasses.asdict(self.actuators)
        data['name'] = self.name
        if self.three_d is not None:
            data['three_d'] = self.three_d.to_mapping()
        data['envelope'] = dataclasses.asdict(self.envelope)
        return data

    def replace(self, **changes):
        """Return a copy with some parameters changed (validated again)."""
        return dataclasses.replace(self, **changes)


#: The vehicle files shipped in ``glider_dynamics/vehicles`` (and ``share/glider_dynamics/
#: config``), by name.
SHIPPED_VEHICLES = ('rogue', 'seawing', 'slocum')


def vehicle_path(name):
    """Path of a shipped vehicle file (a name of :data:`SHIPPED_VEHICLES`)."""
    if name not in SHIPPED_VEHICLES:
        raise VehicleParameterError(
            f'no shipped vehicle {name!r} (shipped: {", ".join(SHIPPED_VEHICLES)})')
    return str(resources.files(__package__).joinpath('vehicles', name + '.yaml'))


def shipped_vehicle(name):
    """Load a shipped vehicle by name: ``'rogue'``, ``'seawing'`` or ``'slocum'``."""
    return Vehicle.from_yaml(vehicle_path(name))


def rogue_path():
    """Path of the shipped ROGUE vehicle file."""
    return vehicle_path('rogue')


def slocum_shallow_path():
    """Path of the shipped shallow Slocum of the real-data tools (planar, from gliderflight's
    published parameters; docs/real_gliders.md). Not in :data:`SHIPPED_VEHICLES`, whose
    ``slocum`` is the 3-D model's."""
    return str(resources.files(__package__).joinpath('vehicles', 'slocum_shallow.yaml'))


def slocum_shallow():
    """The shallow Slocum glider of :func:`slocum_shallow_path`."""
    return Vehicle.from_yaml(slocum_shallow_path())


def rogue():
    """The ROGUE vehicle of Leonard and Graver (2001), section III-C."""
    return Vehicle.from_yaml(rogue_path())


def load_vehicle(path=None):
    """Load the vehicle file at ``path``, or ROGUE when ``path`` is None or empty."""
    return Vehicle.from_yaml(path) if path else rogue()


def _as_float(key, value):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise VehicleParameterError(
            f'vehicle key {key!r} must be a number, got {value!r}', key)
    try:
        return float(value)
    except OverflowError:               # a YAML integer beyond the floats: 10**400
        raise VehicleParameterError(
            f'vehicle key {key!r} must be finite (got an integer beyond the floats)',
            key) from None


def _vector(key, value):
    if not isinstance(value, (list, tuple)) or len(value) != 3:
        raise VehicleParameterError(
            f'vehicle key {key!r} must be a list of 3 numbers, got {value!r}', key)
    return tuple(_as_float(f'{key}[{i}]', v) for i, v in enumerate(value))


def _sub_mapping(data, prefix, keys):
    if not isinstance(data, dict):
        raise VehicleParameterError(f'{prefix!r} must be a mapping', prefix)
    for key in data:
        if key not in keys:
            raise VehicleParameterError(f'unknown vehicle key {prefix}.{key}',
                                        f'{prefix}.{key}')
    for key in keys:
        if key not in data:
            raise VehicleParameterError(f'missing vehicle key {prefix}.{key}',
                                        f'{prefix}.{key}')
    return {key: _as_float(f'{prefix}.{key}', data[key]) for key in keys}


def _check_positive_keys(obj, keys, prefix):
    for key in keys:
        _check_finite(prefix + key, getattr(obj, key))
        if not getattr(obj, key) > 0.0:
            raise VehicleParameterError(
                f'{prefix}{key} must be > 0 (got {getattr(obj, key)})', prefix + key)


def _check_finite(key, value):
    if not math.isfinite(value):
        raise VehicleParameterError(f'vehicle key {key!r} must be finite (got {value})', key)


def _one_line(exc):
    return ' '.join(str(exc).split())
