"""The geometry subsystem's one error type."""


class GeometryError(ValueError):
    """An input array of the wrong shape or value: a non-rigid pose, a singular K, NaNs."""
