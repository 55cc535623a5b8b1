"""The dead reckoning of operational Slocum and Spray gliders: the baseline the observer's is
judged against (``bench/dead_reckoning.py``, the campaigns' ``dr_error_slocum_m``).

Underwater the horizontal position x is dead-reckoned from the measured pitch theta, an
assumed constant angle of attack alpha and the depth rate of the pressure sensor:
``dx/dt = -(dz/dt) / tan(theta - alpha)``, in the paper's conventions (z positive down, the
glide angle xi = theta - alpha negative downward: dz/dt = -V sin(xi), dx/dt = V cos(xi)).
Over each interval between depth samples theta is the mean of the last two pitch samples.
A position fix (GPS at the surface) restarts it.
"""

import math


class ConstantAoaDeadReckoning:
    """x by the constant-angle-of-attack method, fed sample by sample.

    Parameters
    ----------
    alpha : float
        The assumed angle of attack [rad] (an operator configures the one of the design
        glide).
    x : float
        The starting position [m].
    """

    def __init__(self, alpha: float, x: float = 0.0):
        self.alpha = float(alpha)
        self.x = float(x)
        self._pitch = None          # (last, previous) pitch samples [rad]
        self._depth = None          # last depth sample [m]

    def pitch(self, theta: float) -> None:
        """A pitch sample [rad]."""
        theta = float(theta)
        self._pitch = (theta, self._pitch[0] if self._pitch else theta)

    def depth(self, z: float) -> float:
        """A depth sample [m]; returns the dead-reckoned x [m]."""
        z = float(z)
        if self._depth is not None and self._pitch is not None:
            theta = 0.5 * (self._pitch[0] + self._pitch[1])
            self.x -= (z - self._depth) / math.tan(theta - self.alpha)
        self._depth = z
        return self.x

    def fix(self, x: float) -> None:
        """A position fix [m]: x restarts from it."""
        self.x = float(x)
