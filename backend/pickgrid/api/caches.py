"""Decoded object models and their ring views, kept in memory on the app state (one per app).

A model blob never changes once written (its name is its hash), so entries never go stale.
"""

from __future__ import annotations

from functools import lru_cache

from pickgrid.orient import ObjectModel, RingView, render_ring
from pickgrid.store.blobs import BlobStore

CACHED_MODELS = 32  # decoded object models kept in memory


class ObjectModels:
    """`model(sha)`: a stored object model, decoded once (its matcher index stays with it);
    `ring(sha)`: its ring view (the image served as ring.png and the map clicks on it go through)."""

    def __init__(self, blobs: BlobStore, size: int = CACHED_MODELS) -> None:
        self._blobs = blobs
        self.model = lru_cache(maxsize=size)(self._load_model)
        self.ring = lru_cache(maxsize=size)(self._render_ring)
        self.ring_png = lru_cache(maxsize=size)(self._ring_png)

    def _load_model(self, sha: str) -> ObjectModel:
        return ObjectModel.from_bytes(self._blobs.read(sha))

    def _render_ring(self, sha: str) -> RingView:
        return render_ring(self.model(sha))

    def _ring_png(self, sha: str) -> bytes:
        return bytes(self.ring(sha).to_png())
