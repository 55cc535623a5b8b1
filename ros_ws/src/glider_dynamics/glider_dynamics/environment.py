"""The water around the glider: in-situ density and the buoyancy it gives a compressible hull.

Real gliders fly in water whose density changes with depth, and their hulls shrink under
pressure. The buoyancy force is then (Merckelbach et al. 2019, eq. 2; gliderflight's
``compute_FB_and_Fg``)::

    F_B = g rho (V_g (1 - epsilon p) + dV)

with in-situ density rho [kg/m^3], hull volume V_g [m^3] at the surface, hull
compressibility epsilon [1/Pa], gauge pressure p [Pa] and the volume dV [m^3] that a
buoyancy engine adds. :func:`net_buoyancy` is the one place this is computed: the planar
model (:class:`~glider_dynamics.model.GliderModel` with an ``environment``), the flight
observer for real logs and any other model share it.

An :class:`Environment` gives the density as a constant or a profile over depth. Without
one, the models keep the constant displaced mass ``m`` of the vehicle file (the paper's
model; ROGUE and every existing result are unchanged).
"""

import dataclasses
import math

import numpy as np

from .exceptions import GliderError

G = 9.81


class EnvironmentParameterError(GliderError, ValueError):
    """An unusable density profile or environment setting."""


def net_buoyancy(rho, pressure, hull_volume, volume_change=0.0, epsilon=0.0, g=G):
    """Buoyancy force ``F_B = g rho (V_g (1 - epsilon p) + dV)`` [N].

    Parameters
    ----------
    rho : float or array_like
        In-situ density [kg/m^3].
    pressure : float or array_like
        Gauge pressure [Pa] (0 at the surface).
    hull_volume : float
        Hull volume at the surface ``V_g`` [m^3].
    volume_change : float or array_like
        Volume added by the buoyancy engine ``dV`` [m^3] (positive: more buoyant).
    epsilon : float
        Hull compressibility [1/Pa].
    g : float
        Gravitational acceleration [m/s^2].

    Returns
    -------
    float or numpy.ndarray
        The buoyancy force [N], upward; subtract ``m_g g`` for the net upward force.
    """
    return g * np.multiply(rho, np.add(np.multiply(hull_volume,
                                                   np.subtract(1.0, np.multiply(epsilon,
                                                                                pressure))),
                                       volume_change))


@dataclasses.dataclass(frozen=True)
class DensityProfile:
    """In-situ density over depth, linearly interpolated, held beyond its ends.

    Attributes
    ----------
    depth : tuple of float
        Increasing depths [m].
    density : tuple of float
        Density at each depth [kg/m^3].
    """

    depth: tuple
    density: tuple

    def __post_init__(self):
        z = np.asarray(self.depth, dtype=float)
        r = np.asarray(self.density, dtype=float)
        if z.ndim != 1 or z.shape != r.shape or z.size < 1:
            raise EnvironmentParameterError('a density profile needs as many densities as depths')
        if not (np.all(np.isfinite(z)) and np.all(np.isfinite(r))):
            raise EnvironmentParameterError('a density profile must be finite')
        if np.any(np.diff(z) <= 0.0):
            raise EnvironmentParameterError('the depths of a density profile must increase')
        if np.any(r < 900.0) or np.any(r > 1100.0):
            raise EnvironmentParameterError('densities must lie in 900-1100 kg/m^3')
        object.__setattr__(self, 'depth', tuple(z.tolist()))
        object.__setattr__(self, 'density', tuple(r.tolist()))

    def __call__(self, z):
        """Density [kg/m^3] at depth ``z`` [m] (float or array)."""
        return np.interp(z, self.depth, self.density)

    def pressure(self, z):
        """Hydrostatic gauge pressure ``g * integral_0^z rho dz`` [Pa] at depth ``z`` [m]."""
        zs = np.concatenate(([0.0], np.asarray(self.depth)[np.asarray(self.depth) > 0.0]))
        rs = self(zs)
        cum = np.concatenate(([0.0], np.cumsum(0.5 * (rs[1:] + rs[:-1]) * np.diff(zs))))
        zq = np.maximum(np.asarray(z, dtype=float), 0.0)
        k = np.clip(np.searchsorted(zs, zq, side='right') - 1, 0, len(zs) - 1)
        part = cum[k] + 0.5 * (rs[k] + self(zq)) * (zq - zs[k])
        return G * part


@dataclasses.dataclass(frozen=True)
class Environment:
    """The water a model glider flies in.

    Attributes
    ----------
    density : float or DensityProfile
        Constant in-situ density [kg/m^3] or a profile over depth.
    compressible : bool
        Whether the hull shrinks with pressure by the vehicle's ``epsilon``.
    """

    density: object = 1025.0
    compressible: bool = True

    def __post_init__(self):
        if not isinstance(self.density, DensityProfile):
            rho = float(self.density)
            if not (math.isfinite(rho) and 900.0 <= rho <= 1100.0):
                raise EnvironmentParameterError(f'density must lie in 900-1100 kg/m^3 (got {rho})')
            object.__setattr__(self, 'density', rho)

    def rho(self, z):
        """In-situ density [kg/m^3] at depth ``z`` [m]."""
        if isinstance(self.density, DensityProfile):
            return float(self.density(z))
        return self.density

    def pressure(self, z, g=G):
        """Gauge pressure [Pa] at depth ``z`` [m] (hydrostatic; 0 above the surface)."""
        if isinstance(self.density, DensityProfile):
            return float(self.density.pressure(z)) * g / G
        return g * self.density * max(float(z), 0.0)

    def displaced_mass(self, vehicle, z):
        """Mass of the water the hull displaces at depth ``z`` [kg]: the vehicle's ``m``
        (its displaced mass at ``rho0``) at the local density and compressed volume,
        ``F_B / g`` of :func:`net_buoyancy` with ``V_g = m / rho0`` and ``dV = 0``."""
        eps = vehicle.epsilon if self.compressible else 0.0
        return float(net_buoyancy(self.rho(z), self.pressure(z, vehicle.g),
                                  vehicle.m / vehicle.rho0, 0.0, eps, vehicle.g)) / vehicle.g

    def force_scale(self, vehicle, z):
        """Factor ``rho(z) / rho0`` on the lift, drag and moment coefficients."""
        return self.rho(z) / vehicle.rho0
