"""The orient subsystem's errors (drawn in `pickgrid.orient`'s docstring)."""


class OrientError(ValueError):
    """Anything wrong with the input of an orientation call; the API maps it to 422."""


class ViewsError(OrientError):
    """No views, mismatched image / pose counts, wrong image shapes or dtypes, non-rigid poses."""


class SegmentationError(OrientError):
    """The held product could not be found in a view (nothing within the depth band below the gripper)."""


class ModelError(OrientError):
    """A model that cannot be built (no keypoints at all) or bytes that are not a serialised model."""


class RingError(OrientError):
    """A ring-view query outside the ring, or a model without views to draw."""
