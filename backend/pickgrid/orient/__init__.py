"""Auto-orientation: the object scan, in-hand registration, the ring view."""
