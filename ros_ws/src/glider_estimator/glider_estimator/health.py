"""Estimator health, ROS-free: when the estimate is unusable, and what to reset it to.

The observer checks its estimate before it publishes one (:meth:`EstimatorHealth.check`):
it is unhealthy when a state or a covariance entry is not finite, a variance is not > 0 or
beyond ``health.max_variance`` (every state but the dead-reckoned x, whose variance grows
without a fix), a correlation exceeds 1 (the covariance is no longer positive
semi-definite), or a state lies outside the vehicle's physical ranges
(:class:`glider_ros.validation.InputLimits`). Then the observer resets the filter
(:meth:`EstimatorHealth.recovery`) to the last healthy estimate it published, or, before
there is one, to the steady glide of its glide path (the measured states follow from the
next update), with the initial covariance, counts the reset, reports it on diagnostics as
ERROR and publishes the reset estimate: never a non-finite one.

A measurement much newer than the estimate (``health.reinit_gap``: a restarted observer
rejoining a run, or a long outage) re-initialises the filter at its stamp the same way.
"""

import dataclasses
import math
from typing import Optional, Tuple

import numpy as np

from glider_dynamics.model import IX, N_STATE
from glider_ros.config import Param, positive
from glider_ros.validation import InputLimits

NS = 1_000_000_000

HEALTH_SCHEMA = (
    Param('health.max_variance', 1.0e4, 'a variance beyond this (any state but x) makes the '
          'estimate unhealthy: the filter is reset [SI^2]', positive),
    Param('health.reinit_gap', 10.0, 'a measurement this much newer than the estimate '
          're-initialises the filter at its stamp (restart, outage) [s]', positive),
)
_NAMES = tuple(IX)
_NOT_X = np.array([i for i, name in enumerate(_NAMES) if name != 'x'])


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

    def check(self, x, P) -> Optional[str]:
        """None for a healthy estimate, else what is wrong (one line)."""
        x = np.asarray(x, dtype=float)
        P = np.asarray(P, dtype=float)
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
        if np.any(np.abs(P) > np.outer(std, std) * (1.0 + 1e-6) + 1e-300):
            return 'covariance is not positive semi-definite (a correlation above 1)'
        bad = self.limits.in_range('estimate', _NAMES, x, std)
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
