"""Domain exceptions of glider_dynamics.

Every exception subclasses :class:`ValueError`, as python-control's ``ControlDimension`` does,
so that callers which only know about ``ValueError`` still catch them.
"""


class GliderError(ValueError):
    """Base class of every error raised by glider_dynamics."""


class VehicleParameterError(GliderError):
    """A vehicle description is missing a key, has an unknown key, or a non-physical value.

    Attributes
    ----------
    key : str or None
        The offending key (dotted for nested keys, e.g. ``actuators.mb_max``).
    """

    def __init__(self, message, key=None):
        super().__init__(message)
        self.key = key


class InfeasibleGlideError(GliderError):
    """No steady glide exists for the requested glide angle, speed or ballast."""


class DesignError(GliderError):
    """An LQR design has no finite solution (the Riccati solver failed, e.g. for weights
    that differ by hundreds of orders of magnitude)."""


class DimensionError(GliderError):
    """An array argument has the wrong shape."""


class InfeasibleSpiralError(InfeasibleGlideError):
    """No steady spiral (helical glide) exists for the requested settings, radius or glide
    angle, or the solver could not reach one from the straight glide."""
