"""The repeat subsystem's errors (drawn in `pickgrid.repeat`'s docstring)."""


class RepeatError(ValueError):
    """Repeat detection cannot run on this input; the message says what was expected and what arrived."""


class ExemplarError(RepeatError):
    """Earlier scans: images of the wrong shape or type, picks not (N, 3) finite, or none usable."""


class SceneError(RepeatError):
    """The new scan: images of the wrong shape or type, or a camera that does not see the top faces."""


class ProductSizeError(RepeatError):
    """Product size: not three finite positive numbers (width, length, height) in metres."""
