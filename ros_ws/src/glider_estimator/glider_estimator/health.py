"""Estimator health, ROS-free: when the estimate is unusable, and what to reset it to.

The observer checks its estimate before it publishes one (:meth:`EstimatorHealth.check`):
it is unhealthy when a state or a covariance entry is not finite, a variance is not > 0 or
beyond ``health.max_variance`` (every state but the dead-reckoned x, whose variance grows
without a fix), a correlation exceeds 1 (the covariance is no longer positive
semi-definite), or a state lies outside the vehicle's physical ranges
(:attr:`glider_ros.validation.InputLimits.state_ranges`: the pitch has none, a vehicle that
loops is in the attitude it had). Then the observer resets the filter
(:meth:`EstimatorHealth.recovery`) to the last healthy estimate it published, or, before
there is one, to the steady glide of its glide path (the measured states follow from the
next update), with the initial covariance, counts the reset, reports it on diagnostics as
ERROR and publishes the reset estimate: never a non-finite one.

A measurement much newer than the estimate (``health.reinit_gap``: a restarted observer
rejoining a run, or a long outage) re-initialises the filter at its stamp the same way.

:class:`GuardedFilter` is that protocol around the filter, which the observer node and fast
time (:mod:`glider_sim.fast_time`) both run, so a flight whose estimate fails is reset and
flown on alike in the graph and in fast time. It also holds the position fixes until the
first measurement newer than them that it fuses (:meth:`GuardedFilter.measurement`), so
that the estimate of every stamp is the same whatever the fix's arrival order among that
stamp's data.
"""

import dataclasses
import math
from typing import Callable, List, Optional, Sequence, Tuple

import numpy as np

from glider_dynamics.model import IX, N_STATE
from glider_ros.config import Param, period, positive
from glider_estimator.core import LateMeasurementError, PredictionError
from glider_estimator.navigation import LateFixError, NavigationError
from glider_ros.validation import NOISE_SIGMAS, NUMERIC_ERRORS, InputLimits

NS = 1_000_000_000

HEALTH_SCHEMA = (
    Param('health.max_variance', 1.0e4, 'a variance beyond this (any state but x) makes the '
          'estimate unhealthy: the filter is reset [SI^2]', positive),
    Param('health.reinit_gap', 10.0, 'a measurement this much newer than the estimate '
          're-initialises the filter at its stamp (restart, outage) [s]', period),
)
_NAMES = tuple(IX)
_NOT_X = np.array([i for i, name in enumerate(_NAMES) if name != 'x'])
_X = _NAMES.index('x')


@dataclasses.dataclass
class Snapshot:
    """A healthy estimate: stamp [ns], state (11) and covariance (11 x 11)."""

    t_ns: int
    x: np.ndarray
    P: np.ndarray


class EstimatorHealth:
    """Health checks and resets of the observer's estimate (see the module docstring).

    Parameters
    ----------
    limits : InputLimits
        Physical ranges of the states.
    P0 : array_like, shape (11, 11)
        Covariance of a reset estimate (the filter's initial one).
    max_variance : float
        Largest healthy variance of any state but x [SI^2].
    """

    def __init__(self, limits: InputLimits, P0, max_variance: float = 1.0e4):
        self.limits = limits
        self.P0 = np.array(P0, dtype=float)
        self.max_variance = float(max_variance)
        self.last_good: Optional[Snapshot] = None
        self.resets = 0
        self.reinits = 0
        self.last_problem = ''
        self._state_ranges = ranges = limits.state_ranges     # the pitch unwrapped
        self._ranged = [(i, *ranges[name]) for i, name in enumerate(_NAMES) if name in ranges]

    def _healthy(self, x, P) -> bool:
        """The conditions of :meth:`check` in few operations (the estimate of every step is
        checked: fast time runs this 10 times per simulated second); False when any fails
        or cannot be evaluated, and :meth:`check` then finds which."""
        if x.shape != (N_STATE,) or P.shape != (N_STATE, N_STATE):
            return False
        xs, var = x.tolist(), P.diagonal().tolist()
        # A sum is finite only when every term is (a huge one that overflows errs to False).
        if not (math.isfinite(sum(xs)) and math.isfinite(sum(var)) and min(var) > 0.0
                and max(var[:_X] + var[_X + 1:]) <= self.max_variance):   # x's: unbounded
            return False
        for k, lo, hi in self._ranged:
            widen = NOISE_SIGMAS * math.sqrt(var[k])
            if not lo - widen <= xs[k] <= hi + widen:
                return False
        std = np.sqrt(P.diagonal())
        return bool((abs(P) <= std[:, None] * (std * (1.0 + 1e-6)) + 1e-300).all())

    def check(self, x, P) -> Optional[str]:
        """None for a healthy estimate, else what is wrong (one line)."""
        x = np.asarray(x, dtype=float)
        P = np.asarray(P, dtype=float)
        if self._healthy(x, P):
            return None
        if x.shape != (N_STATE,) or P.shape != (N_STATE, N_STATE):
            return f'estimate of shape {x.shape} / covariance {P.shape}'
        if not np.all(np.isfinite(x)):
            bad = [n for n, v in zip(_NAMES, x) if not math.isfinite(v)]
            return f'non-finite estimate ({", ".join(bad)})'
        if not np.all(np.isfinite(P)):
            return 'non-finite covariance'
        var = np.diag(P)
        if not np.all(var > 0.0):
            k = int(np.argmin(var))
            return f'variance of {_NAMES[k]} is {var[k]:.3g} (not > 0)'
        big = var[_NOT_X] > self.max_variance
        if np.any(big):
            k = int(_NOT_X[np.argmax(big)])
            return (f'variance of {_NAMES[k]} is {var[k]:.3g}, beyond the sane range '
                    f'(health.max_variance {self.max_variance:g})')
        std = np.sqrt(var)
        if not (abs(P) <= std[:, None] * (std * (1.0 + 1e-6)) + 1e-300).all():
            return 'covariance is not positive semi-definite (a correlation above 1)'
        bad = self.limits.in_range('estimate', _NAMES, x, std, self._state_ranges)
        if bad:
            return bad.message
        return None

    def good(self, t_ns: int, x, P):
        """Remember a healthy estimate (the one just published)."""
        self.last_good = Snapshot(int(t_ns), np.array(x, dtype=float), np.array(P, dtype=float))

    def recovery(self, prior, problem: Optional[str] = None
                 ) -> Tuple[np.ndarray, np.ndarray, str]:
        """The estimate to reset to: the last healthy one, else ``prior`` (the steady glide
        state, shape (11,)); with the initial covariance. With a ``problem`` it is a reset
        (counted in ``resets``), without one a re-initialisation (``reinits``): then the
        prior is taken, the last healthy estimate being of another time.

        Returns
        -------
        x, P : numpy.ndarray
        source : str
            ``'the last healthy estimate (t = ... s)'`` or ``'the steady glide'``.
        """
        if problem is None:
            self.reinits += 1
            self.last_good = None
            return np.array(prior, dtype=float), self.P0.copy(), 'the steady glide'
        self.resets += 1
        self.last_problem = problem
        if self.last_good is not None:
            snap = self.last_good
            return (snap.x.copy(), self.P0.copy(),
                    f'the last healthy estimate (t = {snap.t_ns / NS:.3f} s)')
        return np.array(prior, dtype=float), self.P0.copy(), 'the steady glide'


class GuardedFilter:
    """The observer's filter behind its health checks (see the module docstring).

    Parameters
    ----------
    core : glider_estimator.core.GlideObserver
        The filter (``ObserverConfig.build``).
    health : EstimatorHealth
        Its checks and resets (:meth:`glider_estimator.config.ObserverConfig.build_guarded`
        makes both).
    x0 : float
        The dead-reckoned x of a re-initialised estimate [m] (``initial.x``).
    reinit_gap : float
        A measurement this much newer than the estimate re-initialises it [s].
    on_reset : callable, optional
        ``on_reset(t_ns, problem, source, reinit)`` after each reset (``reinit``: a
        re-initialisation) with what was wrong and what the estimate was reset to.
    on_reject : callable, optional
        ``on_reject(kind, message)`` for each measurement not fused, before the estimate is
        checked (the node's rejection counter).
    nav : glider_estimator.navigation.Navigator, optional
        Navigating: it takes the ``heading`` and ``roll`` measurements and the ``(x, y)``
        position fixes.
    on_fix : callable, optional
        ``on_fix(fix, what)`` after each position fix applied (``fix`` as
        :meth:`add_fix` took it, ``what`` it did).
    """

    def __init__(self, core, health: EstimatorHealth, x0: float, reinit_gap: float,
                 on_reset: Optional[Callable[[int, str, str, bool], None]] = None,
                 on_reject: Optional[Callable[[str, str], None]] = None, nav=None,
                 on_fix: Optional[Callable[[tuple, str], None]] = None):
        self.core = core
        self.health = health
        self.x0 = float(x0)
        self.reinit_gap_ns = int(round(reinit_gap * NS))
        self.on_reset = on_reset
        self.on_reject = on_reject
        self.nav = nav
        self.on_fix = on_fix
        self.fixes: List[tuple] = []            # pending, in arrival order
        self.fixes_applied = 0
        self.last_fix: Optional[int] = None     # stamp of the last planar fix applied [ns]
        self.last_fused: Optional[int] = None   # stamp of the last measurement fused [ns]

    def add_fix(self, fix: tuple):
        """A position fix to apply before the first fused measurement newer than it:
        ``(t_ns, x, variance)`` [ns, m, m^2], navigating ``(t_ns, x, y, variance)``."""
        self.fixes.append(tuple(fix))

    def measurement(self, t_ns: int, sensor: str, values: Sequence[float],
                    variances: Sequence[float]) -> bool:
        """A measurement stamped ``t_ns`` [ns]: :meth:`catch_up`, the pending fixes older
        than it when it is newer than the last one fused, then :meth:`fuse`; True when it
        was fused."""
        last = self.last_fused
        self.catch_up(t_ns)
        if self.fixes and (last is None or t_ns > last):
            self._apply_fixes(t_ns)
        if not self.fuse(t_ns, sensor, values, variances):
            return False
        self.last_fused = t_ns
        return True

    def _apply_fixes(self, t_ns):
        keep = []
        for fix in sorted(self.fixes, key=lambda f: f[0]):     # in stamp order
            if fix[0] >= t_ns:
                keep.append(fix)
                continue
            if self.nav is not None:
                stamp, x, y, var = fix
                try:
                    what = self.nav.fix(stamp, x, y, var)
                except LateFixError as exc:             # older than one applied before
                    self._reject('late fix', str(exc))
                    continue
                except NavigationError as exc:          # while submerged (a bad driver)
                    self._reject('submerged fix', str(exc))
                    continue
            else:
                stamp, x, var = fix
                if self.last_fix is not None and stamp < self.last_fix:
                    # (as the navigator's LateFixError) x would go back to an old position
                    self._reject('late fix', f'fix at {stamp / NS:.3f} s is older than the '
                                             f'last fix applied ({self.last_fix / NS:.3f} s): '
                                             'out of order')
                    continue
                before = float(self.core.x[0])
                try:
                    self.core.reset_x(x, var)
                except ValueError as exc:               # not finite, no variance
                    self._reject('position fix', str(exc))
                    continue
                self.last_fix = stamp
                what = f'x reset from {before:.2f} m to {x:.2f} m'
            self.fixes_applied += 1
            if self.on_fix is not None:
                self.on_fix(fix, what)
        self.fixes = keep

    def catch_up(self, t_ns: int) -> bool:
        """Re-initialise the estimate at ``t_ns`` [ns] when a measurement of that stamp is
        more than ``reinit_gap`` newer than it (a restart or an outage); True if it did."""
        gap = t_ns - self.core.t_ns
        if gap <= self.reinit_gap_ns:
            return False
        self.reset(t_ns, f'a measurement {gap / NS:.1f} s newer than the estimate (a restart '
                         'or an outage)', reinit=True)
        return True

    def fuse(self, t_ns: int, sensor: str, values: Sequence[float],
             variances: Sequence[float]) -> bool:
        """Fuse a measurement of ``sensor`` stamped ``t_ns`` [ns]: ``values`` [SI] and their
        ``variances`` [SI^2] (``GlideObserver.update``; ``heading`` and ``roll`` go to the
        navigator); True when it was fused.

        One that is not goes to ``on_reject``: as ``'late measurement'`` (older than the
        estimate's batch), as ``'prediction'`` (the filter could not be predicted to its
        stamp: it is reset there, and goes on from it) or as ``'measurement'`` (the filter,
        or the navigator, could not fuse it; after the filter, the estimate is then
        checked, and reset if unhealthy).
        """
        if sensor in ('heading', 'roll') and self.nav is not None:
            fuse = self.nav.measure_heading if sensor == 'heading' else self.nav.measure_roll
            try:
                fuse(t_ns, float(values[0]), float(variances[0]))
            except NavigationError as exc:
                self._reject('measurement', str(exc))
                return False
            return True
        try:
            self.core.update(t_ns, sensor, values, variances)
        except LateMeasurementError as exc:
            self._reject('late measurement', str(exc))
            return False
        except PredictionError as exc:
            self._prediction_failed(t_ns, str(exc))
            return False
        except NUMERIC_ERRORS as exc:
            self._reject('measurement', f'{sensor}: {type(exc).__name__}: {exc}')
            self.check(t_ns)
            return False
        return True

    def _prediction_failed(self, t_ns, problem):
        # Reset at the stamp: left behind, the filter would refuse every later stamp alike
        # (healthy, never reset) and publish its old time's estimate under the new stamps.
        self._reject('prediction', problem)
        self.reset(t_ns, problem)

    def _reject(self, kind, message):
        if self.on_reject is not None:
            self.on_reject(kind, message)

    def check(self, t_ns: int) -> Tuple[np.ndarray, np.ndarray]:
        """The estimate ``(x, P)`` of ``t_ns`` [ns], reset first when it is unhealthy."""
        try:
            x, P = self.core.x, self.core.P
            problem = self.health.check(x, P)
        except NUMERIC_ERRORS as exc:
            problem = f'{type(exc).__name__}: {exc}'
        if problem is None:
            return x, P
        self.reset(t_ns, problem)
        return self.core.x, self.core.P

    def estimate(self, t_ns: int) -> Tuple[np.ndarray, np.ndarray]:
        """The estimate ``(x, P)`` to publish at ``t_ns`` [ns]: predicted to ``t_ns`` when
        no measurement of that stamp was fused (all refused), :meth:`check`, then remembered
        as the last healthy one."""
        if self.core.t_ns < t_ns:
            try:
                self.core.predict_to(t_ns)
            except NUMERIC_ERRORS as exc:
                self._prediction_failed(t_ns, f'prediction to {t_ns / NS:.3f} s: '
                                              f'{type(exc).__name__}: {exc}')
        x, P = self.check(t_ns)
        self.health.good(t_ns, x, P)
        return x, P

    def reset(self, t_ns: int, problem: str, reinit: bool = False) -> str:
        """Reset the filter at ``t_ns`` [ns] (:meth:`EstimatorHealth.recovery`) because of
        ``problem``; returns what it was reset to."""
        x, P, source = self.health.recovery(self.core.eq.state(x=self.x0),
                                            None if reinit else problem)
        self.core.restore(t_ns, x, P)
        if self.on_reset is not None:
            self.on_reset(t_ns, problem, source, reinit)
        return source
