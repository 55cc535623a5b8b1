"""The simulated water: a horizontal current field (uniform or a depth profile, with an
optional slow drift) and the sea surface's parameters; ROS-free.

``CurrentField.at(z, t)`` is the current (north, east) [m/s] at depth ``z`` [m] and time
``t`` [s]: the profile ``(depths, north, east)`` interpolated linearly in depth and held
beyond its ends (one depth: uniform), plus ``drift * t``. The planar simulator flies along
north, so it takes the north component (and the vertical current of
``disturbance.current``).
"""

import dataclasses
import math
from typing import Tuple

import numpy as np


class CurrentFieldError(ValueError):
    """A current profile is unusable (the message names the problem)."""


@dataclasses.dataclass(frozen=True)
class CurrentField:
    """Horizontal current over depth and time.

    Attributes
    ----------
    depths : tuple of float
        Increasing depths of the profile [m].
    north, east : tuple of float
        The current at each depth [m/s].
    drift : tuple of float
        Rate of change of the whole profile (north, east) [m/s^2].
    """

    depths: Tuple[float, ...] = (0.0,)
    north: Tuple[float, ...] = (0.0,)
    east: Tuple[float, ...] = (0.0,)
    drift: Tuple[float, float] = (0.0, 0.0)

    def __post_init__(self):
        n = len(self.depths)
        if n < 1 or len(self.north) != n or len(self.east) != n:
            raise CurrentFieldError(
                f'current profile: depths, north and east need the same length >= 1 (got '
                f'{len(self.depths)}, {len(self.north)}, {len(self.east)})')
        values = list(self.depths) + list(self.north) + list(self.east) + list(self.drift)
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in values):
            raise CurrentFieldError('current profile: values must be finite numbers')
        if any(b <= a for a, b in zip(self.depths, self.depths[1:])):
            raise CurrentFieldError('current profile: depths must increase')
        object.__setattr__(self, '_z', np.asarray(self.depths, dtype=float))
        object.__setattr__(self, '_n', np.asarray(self.north, dtype=float))
        object.__setattr__(self, '_e', np.asarray(self.east, dtype=float))

    @classmethod
    def uniform(cls, north: float = 0.0, east: float = 0.0) -> 'CurrentField':
        """A current the same at every depth [m/s]."""
        return cls((0.0,), (float(north),), (float(east),))

    @property
    def constant(self) -> bool:
        """The same current everywhere and always."""
        return len(self.depths) == 1 and self.drift == (0.0, 0.0)

    def at(self, z: float, t: float = 0.0) -> Tuple[float, float]:
        """The current (north, east) [m/s] at depth ``z`` [m] and time ``t`` [s]."""
        if len(self.depths) == 1:
            n, e = self.north[0], self.east[0]
        else:
            n = float(np.interp(z, self._z, self._n))
            e = float(np.interp(z, self._z, self._e))
        return n + self.drift[0] * t, e + self.drift[1] * t

    def depth_average(self, z0: float, z1: float, t: float = 0.0) -> Tuple[float, float]:
        """The current averaged over depth between ``z0`` and ``z1`` [m] at time ``t``."""
        zs = np.linspace(min(z0, z1), max(z0, z1), 201)
        c = np.array([self.at(z, t) for z in zs])
        return float(c[:, 0].mean()), float(c[:, 1].mean())
