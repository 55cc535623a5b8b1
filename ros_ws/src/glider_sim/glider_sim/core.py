"""ROS-free core of the simulator: the plant, its actuators and its sensors.

Time advances in whole steps of ``step`` seconds (the lockstep period); inside a step the
nonlinear model is integrated with RK4 at ``substep`` or finer, the command held. Times are
kept as integer nanoseconds so that stamps are exact and runs are bit-for-bit repeatable.
"""

import collections
import dataclasses
import math

import numpy as np

from glider_dynamics import GliderModel
from glider_dynamics.model import IX, as_state
from glider_dynamics.surface import MassHold
from glider_ros.validation import PLANAR_SENSORS, SENSOR_QUANTITIES, hold_in_travel

#: Measured quantities of each sensor, in message order.
SENSOR_FIELDS = {name: SENSOR_QUANTITIES[name] for name in PLANAR_SENSORS}
NS = 1_000_000_000
_INF = math.inf
_TWO_PI = 2.0 * math.pi


class SimConfigError(ValueError):
    """A simulator setting is invalid (the message names it)."""


class PlantDivergedError(ArithmeticError):
    """The simulated state left the finite numbers or the model's range of speeds."""


#: Speed through the water beyond which the glider model is meaningless [m/s].
MAX_SPEED = 20.0


@dataclasses.dataclass(frozen=True)
class SensorConfig:
    """One sensor: its sample rate [Hz] (0 disables it) and noise standard deviations
    (one per field of :data:`SENSOR_FIELDS`, in SI units)."""

    name: str
    rate: float
    noise: tuple


@dataclasses.dataclass
class StepReport:
    """What happened to the actuators during one step.

    Attributes
    ----------
    commanded : numpy.ndarray, shape (3,)
        The command received.
    applied : numpy.ndarray, shape (3,)
        The input the plant actually received (saturated, with actuator errors).
    saturated : tuple of str
        Actuators that hit a limit this step: ``u1``, ``u3``, ``u4`` (command magnitude)
        and ``rp1``, ``rp3``, ``mb`` (travel or tank range).
    """

    commanded: np.ndarray
    applied: np.ndarray
    saturated: tuple


class _Normals:
    """A generator's N(0, 1) stream drawn in blocks (``rng.normal(0, 1, n)`` fills its output
    one draw after the other, so the numbers are those of draws of any size in turn)."""

    def __init__(self, rng, block=512):
        self._rng, self._block = rng, block
        self._buffer, self._next = [], 0

    def take(self, n):
        """The next ``n`` numbers of the stream, as a list of floats."""
        k = self._next
        if k + n > len(self._buffer):
            self._buffer = self._buffer[k:] + self._rng.normal(0.0, 1.0, self._block).tolist()
            k = 0
        self._next = k + n
        return self._buffer[k:k + n]


def period_in_steps(rate, step_ns, name):
    """Sample period of a sensor as a whole number of steps (0 for a disabled sensor)."""
    if not math.isfinite(rate) or rate < 0.0:
        raise SimConfigError(f'{name}: rate must be >= 0 Hz (got {rate})')
    if rate == 0.0:
        return 0
    steps = NS / (rate * step_ns)
    n = round(steps)
    if n < 1 or abs(steps - n) > 1e-6 * max(1.0, steps):
        raise SimConfigError(
            f'{name}: rate {rate} Hz is not the step rate {NS / step_ns:g} Hz divided by '
            'a whole number')
    return n


class SimulatorCore:
    """The simulated glider: integrates the plant, applies actuator limits and errors, and
    samples noisy sensors.

    Parameters
    ----------
    vehicle : Vehicle
        The true vehicle (may differ from the one the observer and controller assume).
    s0 : array_like, shape (11,)
        Initial state.
    step : float
        Lockstep period [s]: commands are held for a step; sensors sample on step times.
    substep : float
        Largest RK4 step inside a step [s].
    sensors : sequence of SensorConfig
    seed : int
        Seed of the sensor and actuator noise (independent streams per sensor).
    current : tuple of float
        Water current (horizontal, vertical) [m/s].
    actuator_bias, actuator_noise : tuple of float
        Bias and standard deviation, held over each step, added to the applied
        ``(u1, u3, u4)`` [N, N, kg/s].
    position_fix : tuple of float
        ``(rate [Hz], noise std [m], max_depth [m])`` of the GPS fix of x, available only
        at depths down to ``max_depth``; rate 0 disables it.
    """

    def __init__(self, vehicle, s0, step=0.1, substep=0.02, sensors=(), seed=0,
                 current=(0.0, 0.0), actuator_bias=(0.0, 0.0, 0.0),
                 actuator_noise=(0.0, 0.0, 0.0), position_fix=(0.0, 1.0, 0.5)):
        if not (math.isfinite(step) and step > 0.0):
            raise SimConfigError(f'step must be > 0 s (got {step})')
        if not (math.isfinite(substep) and substep > 0.0):
            raise SimConfigError(f'substep must be > 0 s (got {substep})')
        for name, values in (('current', current), ('actuator_bias', actuator_bias),
                             ('actuator_noise', actuator_noise)):
            if not all(math.isfinite(v) for v in values):
                raise SimConfigError(f'{name} must be finite (got {list(values)})')
        if min(actuator_noise) < 0.0:
            raise SimConfigError('actuator_noise must be >= 0')
        self.vehicle = vehicle
        self.model = GliderModel(vehicle, current)
        self.step_ns = int(round(step * NS))
        self.n_sub = max(1, math.ceil(step / substep - 1e-9))
        self.state = as_state(s0).copy()
        if not np.all(np.isfinite(self.state)):
            raise SimConfigError('initial state must be finite')
        self.k = 0
        self.command = np.zeros(3)
        self.hold = None                # a MassHold of the moving mass, or None (u1, u3)
        self.bias = np.asarray(actuator_bias, dtype=float)
        self.noise = np.asarray(actuator_noise, dtype=float)
        self._bias, self._noise = self.bias.tolist(), self.noise.tolist()
        self._noisy = bool(np.any(self.noise > 0.0))
        seeds = np.random.SeedSequence(seed).spawn(len(SENSOR_FIELDS) + 2)
        self._actuator_rng = np.random.default_rng(seeds[0])
        self._actuator_normals = _Normals(self._actuator_rng)
        rate, std, depth = (float(v) for v in position_fix)
        if not (math.isfinite(std) and std > 0.0 and math.isfinite(depth)):
            raise SimConfigError('position_fix: noise must be > 0 and max_depth finite')
        self._fix = (period_in_steps(rate, self.step_ns, 'position_fix'), std, depth,
                     np.random.default_rng(seeds[-1]))
        self.sensors = {}
        for cfg in sensors:
            if cfg.name not in SENSOR_FIELDS:
                raise SimConfigError(f'unknown sensor {cfg.name!r}')
            noise = np.asarray(cfg.noise, dtype=float)
            if noise.shape != (len(SENSOR_FIELDS[cfg.name]),) or not np.all(noise >= 0.0) \
                    or not np.all(np.isfinite(noise)):
                raise SimConfigError(
                    f'{cfg.name}: noise needs {len(SENSOR_FIELDS[cfg.name])} values >= 0')
            period = period_in_steps(cfg.rate, self.step_ns, cfg.name)
            index = list(SENSOR_FIELDS).index(cfg.name) + 1
            self.sensors[cfg.name] = (period, noise, np.random.default_rng(seeds[index]))
        self._variances = {name: noise ** 2 for name, (_, noise, _) in self.sensors.items()}
        # Per sensor: the measured state indices, the noise on floats, and its generator's
        # N(0, 1) stream (drawn in blocks: the same numbers as draws one sample at a time).
        self._sampling = {name: ([IX[f] for f in SENSOR_FIELDS[name]], noise.tolist(),
                                 _Normals(rng), (noise ** 2).tolist())
                          for name, (_, noise, rng) in self.sensors.items()}
        self.saturation_counts = {name: 0 for name in ('u1', 'u3', 'u4', 'rp1', 'rp3', 'mb')}

    @property
    def t_ns(self):
        """Current time [ns]."""
        return self.k * self.step_ns

    @property
    def t(self):
        """Current time [s]."""
        return self.t_ns / NS

    def set_command(self, u):
        """Hold the command ``(u1, u3, u4)`` [N, N, kg/s] from now on.

        Raises
        ------
        ValueError
            If ``u`` is not three finite numbers (the held command is unchanged).
        """
        u = np.array(u, dtype=float)
        if u.shape != (3,) or not all(map(math.isfinite, u.tolist())):
            raise ValueError(f'a command must be three finite numbers (got {u.tolist()})')
        self.command = u

    def set_mass_hold(self, hold):
        """From now on hold the moving mass at ``hold = (rp1, rp3)`` [m] with the vehicle's
        own position servo (:class:`~glider_dynamics.surface.MassHold`: the command's u1 and
        u3 are ignored), or drive it by the command's forces (``None``, the default). A
        position beyond the mass's travel is held at the end of the travel, as a servo does
        (:func:`glider_ros.validation.hold_in_travel`).

        Raises
        ------
        ValueError
            If ``hold`` is not None or two finite numbers (the hold is unchanged).
        """
        if hold is None:
            self.hold = None
            return
        rp1, rp3 = hold_in_travel(self.vehicle, hold)
        if self.hold is None or (self.hold.rp1, self.hold.rp3) != (rp1, rp3):
            self.hold = MassHold.of(self.vehicle, rp1, rp3)

    def advance(self):
        """Integrate one step with the held command; returns a :class:`StepReport`."""
        lim = self.vehicle.actuators
        cmd = self.command
        c1, c3, c4 = cmd.tolist()
        hit = []
        # The command saturated (min/max on floats: np.clip's values, NaN excepted, which
        # set_command refuses).
        if abs(c1) > lim.u1_max:
            c1 = math.copysign(lim.u1_max, c1)
            hit.append('u1')
        if abs(c3) > lim.u3_max:
            c3 = math.copysign(lim.u3_max, c3)
            hit.append('u3')
        if abs(c4) > lim.u4_max:
            c4 = math.copysign(lim.u4_max, c4)
            hit.append('u4')
        b1, b3, b4 = self._bias
        if self._noisy:                 # (command + bias) + N(0, 1) noise, as on arrays
            e1, e3, e4 = self._actuator_normals.take(3)
            n1, n3, n4 = self._noise
            a1, a3, a4 = c1 + b1 + e1 * n1, c3 + b3 + e3 * n3, c4 + b4 + e4 * n4
        else:
            a1, a3, a4 = c1 + b1, c3 + b3, c4 + b4
        h = self.step_ns / NS / self.n_sub
        # The substeps on plain floats in one call of the RK4 kernel, the pump cut at the
        # tank's ends and the hard stops applied at every substep (the same bits as
        # GliderModel.step and apply_limits around each substep).
        try:
            if self.hold is None:
                state = self.model._rk4(self.state.tolist(), a1, a3, a4, h, self.n_sub, hit)
            else:                       # the servo's forces replace u1 and u3
                state = self.hold.rk4(self.model, self.state.tolist(), a4, h, self.n_sub, hit)
        except (ValueError, OverflowError, ZeroDivisionError) as exc:  # math.sin(inf), ...
            raise PlantDivergedError(
                f'the simulated glider left the model at t = {self.t:.2f} s ({exc})') from exc
        speed = math.hypot(state[4], state[5])
        if not (all(-_INF < v < _INF for v in state) and speed < MAX_SPEED):
            raise PlantDivergedError(
                f'the simulated glider left the model at t = {(self.k + 1) * h * self.n_sub:.2f}'
                f' s (speed {speed:.3g} m/s, state finite: {bool(np.all(np.isfinite(state)))})')
        self.state = np.array(state)
        self.k += 1
        counts = self.saturation_counts
        for name in hit:
            counts[name] += 1
        return StepReport(cmd.copy(), np.array([a1, a3, a4]), tuple(hit))

    def sensors_due(self):
        """Names of the sensors that sample at the current step, in a fixed order."""
        return [name for name, (period, _, _) in self.sensors.items()
                if period and self.k % period == 0]

    def measure(self, name):
        """A noisy sample of sensor ``name`` at the current state.

        Returns
        -------
        values : numpy.ndarray
            The fields of :data:`SENSOR_FIELDS` [SI]; the pitch wrapped to [-pi, pi] [rad],
            as an attitude sensor reads it (the state's pitch is unwrapped: a vehicle that
            loops goes on past +-pi).
        variances : numpy.ndarray
            The noise variance of each field [SI^2].
        """
        values, variances = self.sample(name)
        return np.array(values), np.array(variances)

    def sample(self, name):
        """:meth:`measure` as lists of floats (the same numbers)."""
        index, noise, normals, variances = self._sampling[name]
        item = self.state.item
        values = [item(i) + e * n for i, e, n in zip(index, normals.take(len(index)), noise)]
        if name == 'pitch':             # an attitude sensor reads the angle wrapped to +-pi
            values[0] = math.remainder(values[0], _TWO_PI)     # (the model's is unwrapped)
        return values, list(variances)

    def position_fix(self):
        """A GPS fix ``(x [m], variance [m^2])`` if one is due now and the vehicle is
        shallow enough, else None."""
        period, std, max_depth, rng = self._fix
        if not period or self.k % period or self.state[IX['z']] > max_depth:
            return None
        return self.state[IX['x']] + rng.normal() * std, std * std


class ControlLatency:
    """Wall time from the publication of each message that asks for a command to the arrival
    of the command that answers it (the simulator's control-latency instrumentation).

    The first answer stamped t answers every message sent stamped t: in lockstep the
    observer publishes one estimate per step, from all of the step's sensor messages, and
    the controller answers it with one command (an answer carries only the stamp). So a
    step with four sensor messages gives four samples, one per message, ranked in the
    order they were sent. Later answers of the same stamp, and answers of stamps older
    than the last ``keep_stamps``, count as ``unpaired``.

    Memory is bounded however long the run: the samples are kept in a uniform reservoir of
    ``max_samples`` (Vitter's algorithm R, drawn from a generator seeded with ``seed``, so
    which samples are kept is reproducible), and the last ``recent`` in a ring for
    :meth:`summary` with ``last``. Until ``max_samples`` arrive the reservoir holds every
    sample in order.
    """

    def __init__(self, keep_stamps=64, max_samples=100_000, recent=10_000, seed=0):
        self._sent = collections.OrderedDict()     # t_ns -> [publish wall time ns, ...]
        self._keep = int(keep_stamps)
        self._max = int(max_samples)
        self._ns = np.zeros(self._max, dtype=np.int64)
        self._k = np.zeros(self._max, dtype=np.int16)  # the message's rank in its stamp
        self._recent = collections.deque(maxlen=int(recent))
        self._rng = np.random.default_rng(seed)
        self.count = 0                             # samples seen
        self.unpaired = 0

    @property
    def samples_ns(self):
        """The reservoir's latencies [ns] (every sample, in order, until it is full)."""
        return self._ns[:min(self.count, self._max)].tolist()

    @property
    def samples_k(self):
        """The ranks of :attr:`samples_ns` in their stamps (0, 1, ...)."""
        return self._k[:min(self.count, self._max)].tolist()

    def sent(self, t_ns, wall_ns):
        """A message stamped ``t_ns`` that asks for an answer was published at ``wall_ns``."""
        times = self._sent.get(t_ns)
        if times is None:
            self._sent[t_ns] = [wall_ns]
            while len(self._sent) > self._keep:
                self._sent.popitem(last=False)
        elif times:
            times.append(wall_ns)

    @property
    def pending(self):
        """Stamps sent (among the last ``keep_stamps``) whose answer has not arrived."""
        return sum(1 for times in self._sent.values() if times)

    def _add(self, latency_ns, k):
        i = self.count
        self.count += 1
        self._recent.append((latency_ns, k))
        if i >= self._max:
            i = int(self._rng.integers(0, i + 1))
            if i >= self._max:
                return
        self._ns[i] = latency_ns
        self._k[i] = k

    def answered(self, t_ns, wall_ns):
        """An answer stamped ``t_ns`` arrived at ``wall_ns``; returns the latency [ns] of the
        first message it answers, or None when it answers nothing sent (recently)."""
        times = self._sent.get(t_ns)
        if not times:
            self.unpaired += 1
            return None
        self._sent[t_ns] = []                      # answered: later ones are unpaired
        for k, sent in enumerate(times):
            self._add(wall_ns - sent, k)
        return wall_ns - times[0]

    def summary(self, last=None):
        """``{n, p50, p90, p99, max, mean}`` in milliseconds over the reservoir (over the last
        ``last`` samples, at most ``recent``, when given), plus ``unpaired``, ``seen`` (all
        samples so far) and ``by_rank``: ``[{n, p50, p99}, ...]`` for the first, second, ...
        message of a stamp; only ``n`` and ``unpaired`` without samples."""
        if last:
            tail = list(self._recent)[-last:]
            ns = np.array([x[0] for x in tail], dtype=float)
            ranks = np.array([x[1] for x in tail], dtype=int)
        else:
            size = min(self.count, self._max)
            ns, ranks = self._ns[:size].astype(float), self._k[:size].astype(int)
        out = {'n': int(len(ns)), 'unpaired': self.unpaired}
        if len(ns):
            ms = ns / 1e6
            p50, p90, p99 = np.percentile(ms, [50.0, 90.0, 99.0])
            out.update(p50=float(p50), p90=float(p90), p99=float(p99), max=float(ms.max()),
                       mean=float(ms.mean()), seen=self.count)
            out['by_rank'] = []
            for k in range(int(ranks.max()) + 1):
                sel = ms[ranks == k]
                if len(sel):
                    q50, q99 = np.percentile(sel, [50.0, 99.0])
                    out['by_rank'].append({'n': int(len(sel)), 'p50': float(q50),
                                           'p99': float(q99)})
        return out
