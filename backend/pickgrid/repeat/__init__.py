"""Repeat trays: suggestions for a new scan from a product's accepted picks on earlier scans.

Pure functions on numpy arrays (no web, database or worker). The web layer calls::

    look = learn_appearance([Exemplar(rgb, depth_m, camera, picks), ...], size=(w, l, h))
    result = detect_repeats(look, rgb, depth_m, camera)
    result.status, result.reason      # "ready" | "none", and why not
    result.suggestions                # [RepeatSuggestion(u, v, yaw, score, position, index)], best first

Scores are 0..1; those at or above HIGH_CONFIDENCE are offered without a click.

Errors (each message says what was expected and what arrived)::

    RepeatError (ValueError)
     +-- ExemplarError      earlier scans: bad images or picks, or no usable pick at all
     +-- SceneError         the new scan: bad images, or a camera that does not see the top faces
     +-- ProductSizeError   width, length or height not positive
"""

from pickgrid.repeat.appearance import Appearance, Exemplar, learn_appearance
from pickgrid.repeat.detect import (
    HIGH_CONFIDENCE,
    NONE_REASON,
    RepeatResult,
    RepeatSuggestion,
    detect_repeats,
)
from pickgrid.repeat.errors import ExemplarError, ProductSizeError, RepeatError, SceneError

__all__ = [
    "HIGH_CONFIDENCE",
    "NONE_REASON",
    "Appearance",
    "Exemplar",
    "ExemplarError",
    "ProductSizeError",
    "RepeatError",
    "RepeatResult",
    "RepeatSuggestion",
    "SceneError",
    "detect_repeats",
    "learn_appearance",
]
