"""ROS-free core of the observer: a filterpy Kalman filter on the linearized glider model.

The filter state is the full model state ``s = (x, z, theta, omega2, v1, v3, rp1, rp3, pp1,
pp3, mb)``, propagated with the linearization (48) about the commanded glide path:

    ds/dt = f(s_d, 0) + A (s - s_d) + B u

``f(s_d, 0)`` is the steady drift of x and z along the glide (A has no x or z columns, so
x is dead-reckoned from the velocity estimate and z is corrected by the depth sensor). The
model is discretized exactly (zero-order hold) for each prediction interval, with process
noise from the actuator errors (Van Loan's method).

Measurements at the same stamp are fused as one batch: one joint Kalman update from the
stamp's prior with every measurement of the batch (in a fixed sensor order), done when the
estimate is next needed. With the diagonal R that is the same filter as fusing them one
after the other, and the estimate after a stamp depends only on the batch, not on the
order in which its measurements arrived nor on when the estimate was read in between.
The update is filterpy's Joseph form ``(I - K H) P (I - K H)' + K R K'`` with ``H`` a
selection of states, written with the products by ``H`` as indexing and ``S^-1`` applied
by a Cholesky solve.
"""

import math

import numpy as np
import scipy.linalg
from numpy import dot
from scipy.linalg import lapack

from glider_dynamics import GliderModel, linearize_full
from glider_dynamics.model import IX, N_STATE
from glider_dynamics.surface import MassHold
from glider_ros.validation import PLANAR_SENSORS, SENSOR_QUANTITIES

NS = 1_000_000_000
#: Measured states of each sensor, and the order in which same-stamp updates are fused.
SENSOR_STATES = {name: SENSOR_QUANTITIES[name] for name in PLANAR_SENSORS}
_isfinite = math.isfinite
_TWO_PI = 2.0 * math.pi
_THETA = IX['theta']
#: Default initial standard deviations [SI] about the glide equilibrium.
DEFAULT_P0_STD = dict(x=1.0, z=10.0, theta=0.3, omega2=0.1, v1=0.1, v3=0.05, rp1=0.02,
                      rp3=0.02, pp1=0.2, pp3=0.1, mb=0.3)


class LateMeasurementError(ValueError):
    """A measurement is older than the filter's current time."""


class PredictionError(ValueError):
    """The prediction to a measurement's stamp failed (a numeric error of the model, e.g.
    the extended model on an absurd input); the filter is left at its time before it."""


def van_loan(A, B, Qc, dt):
    """Discretize ``dx/dt = A x + B u + w`` with white ``w`` of spectral density ``Qc``.

    One matrix exponential of ``[[-A, Qc, 0], [0, A', 0], [0, B', 0]] dt`` (Van Loan's
    method with the input block appended): its middle diagonal block is ``F'``, the block
    below it ``G'`` and the one above it ``F^-1 Qd`` (without noise, ``[[A, B], [0, 0]] dt``
    gives F and G alone).

    Returns
    -------
    F, G, Qd : numpy.ndarray
        ``x[k+1] = F x[k] + G u[k] + w[k]``, ``cov(w[k]) = Qd``.
    """
    n, m = B.shape
    if not np.asarray(Qc).any():
        Mb = np.zeros((n + m, n + m))
        Mb[:n, :n] = A
        Mb[:n, n:] = B
        E = scipy.linalg.expm(Mb * dt)
        return E[:n, :n], E[:n, n:], np.zeros((n, n))
    M = np.zeros((2 * n + m, 2 * n + m))
    M[:n, :n] = -A
    M[:n, n:2 * n] = Qc
    M[n:2 * n, n:2 * n] = A.T
    M[2 * n:, n:2 * n] = B.T
    E = scipy.linalg.expm(M * dt)
    F = E[n:2 * n, n:2 * n].T
    Qd = dot(F, E[:n, n:2 * n])
    return F, E[2 * n:, n:2 * n].T, 0.5 * (Qd + Qd.T)


def _floats(values):
    """``values`` (array_like) flattened to a list of floats; a list as float(v) of each."""
    if type(values) is list:
        try:
            return [float(v) for v in values]
        except TypeError as exc:
            raise ValueError(f'not a list of numbers: {values!r}') from exc
    return np.asarray(values, dtype=float).reshape(-1).tolist()


def _plan(arrived):
    """The fused update's selection for a batch of sensors (in their order of arrival): the
    sensors in SENSOR_STATES order, their measured state indices as an array and a list,
    and the position of theta (or None)."""
    names = tuple(name for name in SENSOR_STATES if name in arrived)
    states = [s for name in names for s in SENSOR_STATES[name]]
    idx = [IX[s] for s in states]
    return names, np.array(idx), idx, (states.index('theta') if 'theta' in states else None)


_PLANS = {}


class GlideObserver:
    """Kalman filter about a glide path, with asynchronous sensor updates.

    Parameters
    ----------
    vehicle : Vehicle
        The vehicle the observer assumes.
    eq : GlideEquilibrium
        The glide path to linearize about.
    input_noise : tuple of float
        Standard deviation of the error between commanded and applied ``(u1, u3, u4)``
        [N, N, kg/s], held over ``noise_period``.
    noise_period : float
        Hold period of the actuator errors [s]; the spectral density is
        ``input_noise**2 * noise_period``.
    state_noise : dict, optional
        Extra white process noise per state, as a standard deviation growth [SI/sqrt(s)].
    x0 : array_like, shape (11,), optional
        Initial estimate (default: the glide equilibrium at x = z = 0).
    p0_std : dict, optional
        Initial standard deviations (default :data:`DEFAULT_P0_STD`).
    t0_ns : int
        Time of the initial estimate [ns].
    model : str
        ``'linear'`` or ``'extended'``.
    plant : GliderModel, optional
        The model the extended filter propagates (default: the vehicle's planar model).
    """

    def __init__(self, vehicle, eq, input_noise=(0.01, 0.01, 1e-4), noise_period=0.1,
                 state_noise=None, x0=None, p0_std=None, t0_ns=0, model='linear', plant=None):
        if model not in ('linear', 'extended'):
            raise ValueError(f"model must be 'linear' or 'extended' (got {model!r})")
        self.model = model
        # The extended model's plant (e.g. a SurfaceGliderModel: the sea surface).
        self._plant = GliderModel(vehicle) if plant is None else plant
        self._min_step = float(getattr(self._plant, 'min_step', 0.0))
        self.vehicle = vehicle
        self.input_noise = np.asarray(input_noise, dtype=float)
        self.noise_period = float(noise_period)
        self.state_noise = np.zeros(N_STATE)
        for name, value in (state_noise or {}).items():
            self.state_noise[IX[name]] = value
        std = dict(DEFAULT_P0_STD, **(p0_std or {}))
        # The estimate and covariance arrays are never changed in place (each operation
        # makes new ones), so the batch prior can hold them without copies.
        self._P = np.diag([std[name] ** 2 for name in IX])
        self._x = (eq.state() if x0 is None else np.asarray(x0, dtype=float)).copy()
        self.t_ns = int(t0_ns)
        # (stamp, (u, MassHold or None)): the held inputs from each stamp on.
        self._inputs = [(self.t_ns, (np.zeros(3), None))]
        self._batch_prior = None        # (t_ns, x, P) before the current stamp's batch
        self._batch = {}                # sensor -> (values, variances) as lists
        self._stale = False             # the batch changed since the estimate was fused
        self._R = {}                    # (sensors, variances) -> diag(R)
        self.set_glide(eq)

    # -- model --------------------------------------------------------------------------------
    def set_glide(self, eq):
        """Re-linearize about a new glide path; the estimate and covariance are kept."""
        self.eq = eq
        self._s_d = eq.state()
        self._A, self._B = linearize_full(self.vehicle, eq)
        self._drift = GliderModel(self.vehicle).derivatives(self._s_d, np.zeros(3))
        self._drift[2:] = 0.0
        self._Qs = np.diag(self.state_noise ** 2)
        self._cache = {}

    def _discrete(self, dt_ns):
        found = self._cache.get(dt_ns)
        if found is None:
            if len(self._cache) > 64:
                self._cache.clear()
            F, G, Qd = van_loan(self._A, self._B, self._Qs, dt_ns / NS)
            # Actuator errors held over each interval (as the simulator applies them),
            # scaled to the interval when it differs from the hold period.
            scale = dt_ns / NS / self.noise_period
            Qd = Qd + dot(G * (self.input_noise ** 2 / scale), G.T)
            found = self._cache[dt_ns] = (F, G, Qd, self._drift * (dt_ns / NS))
        return found

    # -- inputs -------------------------------------------------------------------------------
    def set_input(self, t_ns, u, hold=None):
        """The command ``u = (u1, u3, u4)`` heard at stamp ``t_ns`` holds from then on;
        with ``hold = (rp1, rp3)`` [m] the vehicle's own servo holds the moving mass there
        (the command's mass hold, :class:`~glider_dynamics.surface.MassHold` with the
        assumed vehicle's gains: the model's u1 and u3 are the servo's).

        A command older than the filter time takes effect at the filter time.

        Returns
        -------
        bool
            False when the command was late (older than the filter time).
        """
        u = np.array(u, dtype=float)
        if u.shape != (3,) or not all(map(_isfinite, u.tolist())):
            raise ValueError(f'a command must be three finite numbers (got {u.tolist()})')
        if hold is not None:
            hold = MassHold.of(self.vehicle, *hold)
        late = t_ns < self.t_ns
        t_ns = max(int(t_ns), self.t_ns)
        inputs = self._inputs
        while inputs and inputs[-1][0] > t_ns:
            inputs.pop()                # a newer stamp already given is superseded
        if inputs and inputs[-1][0] == t_ns:
            inputs[-1] = (t_ns, (u, hold))
        else:
            inputs.append((t_ns, (u, hold)))
        return not late

    def _input_at(self, t_ns):
        u = self._inputs[0][1]
        for stamp, value in self._inputs:
            if stamp <= t_ns:
                u = value
        return u

    # -- filter -------------------------------------------------------------------------------
    def predict_to(self, t_ns):
        """Propagate the estimate to ``t_ns`` through the held inputs."""
        t_ns = int(t_ns)
        t = self.t_ns
        if t_ns < t:
            raise LateMeasurementError(
                f'cannot predict back from {t / NS:.3f} s to {t_ns / NS:.3f} s')
        if self._stale:
            self._settle()
        if t_ns == t:
            return
        self._batch_prior, self._batch = None, {}
        inputs = self._inputs
        if len(inputs) == 1:            # one input over the whole interval
            self._predict(t_ns - t, inputs[0][1])
        else:
            breaks = [stamp for stamp, _ in inputs if t < stamp < t_ns] + [t_ns]
            for end in breaks:
                self._predict(end - t, self._input_at(t))
                t = end
            u = self._input_at(t_ns)
            inputs = [(t_ns, u)] + [i for i in inputs if i[0] > t_ns]
        self._inputs = [(t_ns, inputs[0][1])] if len(inputs) == 1 else inputs
        self.t_ns = t_ns

    def _predict(self, dt_ns, held):
        u, hold = held
        if self.model == 'extended':
            dt = dt_ns / NS
            x = self._x
            if hold is None:
                A, B = self._plant.jacobian(x, u)
            else:
                A, B = hold.jacobian(self._plant, x, u)
            F, G, Qd = van_loan(A, B, self._Qs, dt)
            scale = dt / self.noise_period
            Qd = Qd + dot(G * (self.input_noise ** 2 / scale), G.T)
            # self._plant.integrate(x, u, dt, 0.02) without its argument conversions: the
            # step is 0.02 s, raised to the plant's min_step where it has one
            # (SurfaceGliderModel: the observer's predictions of a slow vehicle).
            steps = max(1, math.ceil(dt / max(0.02, self._min_step) - 1e-9))
            u1, u3, u4 = u.tolist()
            if hold is None:
                self._x = np.array(self._plant._rk4(x.tolist(), u1, u3, u4, dt / steps, steps))
            else:
                self._x = np.array(hold.rk4(self._plant, x.tolist(), u4, dt / steps, steps))
            self._P = dot(dot(F, self._P), F.T) + Qd
            return
        if hold is not None:            # the linear model: the servo's forces at the start
            u = np.array([*hold.forces(self._plant, self._x.tolist(), float(u[2])), u[2]])
        F, G, Q, drift = self._discrete(dt_ns)
        # Deviation from the glide (s_d has x = z = 0), driven by the input and the drift.
        s_d = self._s_d
        d = self._x - s_d
        off = d.item(_THETA)
        turns = 0.0
        if not -math.pi <= off <= math.pi:  # a looped estimate: the model's attitude is
            turns = off - math.remainder(off, _TWO_PI)    # periodic, so deviate from the
            d[_THETA] = off - turns                       # glide by the nearest pitch of it
        self._x = s_d + (dot(F, d) + (G @ u + drift))
        if turns:                           # and keep the estimate unwrapped
            self._x[_THETA] += turns
        self._P = dot(dot(F, self._P), F.T) + Q

    def update(self, t_ns, sensor, z, R):
        """Fuse a measurement of ``sensor`` taken at ``t_ns``.

        Parameters
        ----------
        t_ns : int
            Measurement stamp [ns]; not older than the last fused stamp.
        sensor : str
            A key of :data:`SENSOR_STATES`.
        z : array_like
            Measured values [SI] in the order of :data:`SENSOR_STATES`.
        R : array_like
            Their variances [SI^2] (> 0).

        Raises
        ------
        LateMeasurementError
            For a stamp older than the current batch.
        PredictionError
            When the prediction to a new stamp fails.
        ValueError
            For an unknown sensor or non-finite or wrongly shaped values.
        """
        names = SENSOR_STATES.get(sensor) if isinstance(sensor, str) else None
        if names is None:
            raise ValueError(f'unknown sensor {sensor!r}')
        z, R = _floats(z), _floats(R)
        if len(z) != len(names) or len(R) != len(names):
            raise ValueError(f'{sensor} needs {len(names)} values and variances')
        if not (all(map(_isfinite, z)) and all(map(_isfinite, R)) and min(R) > 0.0):
            raise ValueError(f'{sensor}: values must be finite and variances > 0')
        t_ns = int(t_ns)
        prior = self._batch_prior
        if prior is None or t_ns != prior[0]:
            if t_ns < self.t_ns:
                raise LateMeasurementError(
                    f'{sensor} at {t_ns / NS:.3f} s is older than the estimate '
                    f'({self.t_ns / NS:.3f} s)')
            try:
                self.predict_to(t_ns)
            except (ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
                raise PredictionError(f'prediction to {t_ns / NS:.3f} s: '
                                      f'{type(exc).__name__}: {exc}') from exc
            self._batch_prior = (t_ns, self._x, self._P)
            self._batch = {}
        self._batch[sensor] = (z, R)    # a repeat replaces the earlier one
        self._stale = True

    def _settle(self):
        """The estimate of the current stamp: the batch fused in one update from its prior
        (filterpy's ``update(x, P, z, diag(R), H)`` for the selection matrix H of the
        batch's states, Joseph form)."""
        batch = self._batch
        _, x, P = self._batch_prior
        arrived = tuple(batch)
        plan = _PLANS.get(arrived)
        if plan is None:
            plan = _PLANS[arrived] = _plan(arrived)
        names, idx, idx_list, k_theta = plan
        z, r = [], []
        for name in names:
            z += batch[name][0]
            r += batch[name][1]
        xl = x.tolist()
        pred = [xl[i] for i in idx_list]
        if k_theta is not None:         # wrap the pitch innovation to (-pi, pi]
            p = pred[k_theta]
            z[k_theta] = p + math.remainder(z[k_theta] - p, _TWO_PI)
        y = np.array([a - b for a, b in zip(z, pred)])          # z - H x
        key = (names, tuple(r))
        Rd = self._R.get(key)
        if Rd is None:
            if len(self._R) > 64:
                self._R.clear()
            Rd = self._R[key] = (np.diag(r), np.array(r))
        PHt = P.take(idx, axis=1)                                # P H'
        S = PHt.take(idx, axis=0) + Rd[0]                        # H P H' + R
        _, KT, info = lapack.dposv(S, PHt.T)                     # S^-1 H P = K'
        if info != 0:                   # S not positive definite: a general solve
            KT = np.linalg.solve(S, PHt.T)
        self._x = x + dot(y, KT)
        MP = P - dot(KT.T, P.take(idx, axis=0))                  # (I - K H) P
        # (I - K H) P (I - K H)' + K R K' = MP - (MP H' - K R) K'
        self._P = MP - dot(MP.take(idx, axis=1) - KT.T * Rd[1], KT)
        self._stale = False

    # -- outputs ------------------------------------------------------------------------------
    @property
    def x(self):
        """Current estimate, shape (11,) [SI, rad]."""
        if self._stale:
            self._settle()
        return self._x.copy()

    @property
    def P(self):
        """Current covariance, shape (11, 11)."""
        if self._stale:
            self._settle()
        return self._P.copy()

    def velocity(self):
        """Estimated body velocity ``(v1, v3, omega2)`` and its 3 x 3 covariance."""
        if self._stale:
            self._settle()
        idx = [IX['v1'], IX['v3'], IX['omega2']]
        return self._x[idx], self._P[np.ix_(idx, idx)]

    def reset_x(self, x, variance):
        """Reset the dead-reckoned horizontal position to a fix ``x`` [m] (e.g. GPS).

        A measurement of the current stamp given after it fuses the stamp's batch again
        from its prior (without the fix)."""
        if not (math.isfinite(x) and math.isfinite(variance) and variance > 0.0):
            raise ValueError('a position fix needs a finite x and a variance > 0')
        if self._stale:
            self._settle()
        i = IX['x']
        P = self._P.copy()
        P[i, :] = 0.0
        P[:, i] = 0.0
        P[i, i] = variance
        s = self._x.copy()
        s[i] = x
        self._x, self._P = s, P

    def restore(self, t_ns, x, P):
        """Re-initialise the filter: estimate ``x`` (11) with covariance ``P`` (11 x 11) at
        ``t_ns`` [ns] (a reset after a failure, or a restarted observer rejoining a run).
        The current stamp's batch is dropped; the inputs held from ``t_ns`` on are kept.

        Raises
        ------
        ValueError
            For a wrongly shaped or non-finite ``x`` or ``P``.
        """
        x = np.array(x, dtype=float)
        P = np.array(P, dtype=float)
        if x.shape != (N_STATE,) or P.shape != (N_STATE, N_STATE) \
                or not (np.isfinite(x).all() and np.isfinite(P).all()):
            raise ValueError('restore needs a finite state (11) and covariance (11 x 11)')
        t_ns = int(t_ns)
        u = self._input_at(t_ns)
        self._inputs = [(t_ns, u)] + [item for item in self._inputs if item[0] > t_ns]
        self.t_ns = t_ns
        self._x, self._P = x, P
        self._batch_prior, self._batch = None, {}
        self._stale = False
