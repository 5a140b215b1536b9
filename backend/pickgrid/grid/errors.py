"""The grid subsystem's errors (drawn in `pickgrid.grid`'s docstring)."""


class GridError(ValueError):
    """Grid inference cannot run on this input; the message says what was expected and what arrived."""


class SeedError(GridError):
    """Seeds: fewer than 2, the wrong shape, off the image, duplicated, or the first two coincide."""


class DepthError(GridError):
    """Depth: the wrong shape, or no valid depth around the seeds to fit the pick-face plane."""


class ImageError(GridError):
    """The colour image: not (H, W, 3) uint8, or a size that does not match the depth image."""


class ObjectSizeError(GridError):
    """Product size: not three finite positive numbers (width, length, height) in metres."""


class GridSpecError(GridError):
    """A grid dict (from the UI or a saved template) that is missing fields or holds bad values."""


class GridRangeError(GridSpecError):
    """A grid value that is finite but out of any physical range (a 1e30 m step, a stagger of 5)."""


class GridBudgetError(GridError):
    """The request needs more work than one grid request may do (too many sites, or out of time)."""
