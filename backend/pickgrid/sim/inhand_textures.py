"""Procedural, seeded textures for the in-hand simulator: product prints, the wall, the conveyor belt.

Every texture is an (H, W, 3) uint8 RGB image. Product prints wrap around the product's sides: column 0
and column W-1 meet, so every mark is drawn three times, shifted by -W, 0 and +W, to keep the seam continuous.
"""

from __future__ import annotations

import cv2
import numpy as np

_LETTERS = "ABCDEFGHJKLMNPRSTUVWXYZ0123456789"
_FONTS = (cv2.FONT_HERSHEY_SIMPLEX, cv2.FONT_HERSHEY_DUPLEX, cv2.FONT_HERSHEY_TRIPLEX)


def _colour(rng: np.random.Generator, lo: int = 0, hi: int = 256) -> tuple[int, int, int]:
    r, g, b = (int(c) for c in rng.integers(lo, hi, size=3))
    return r, g, b


def _text(canvas: np.ndarray, rng: np.random.Generator, n: int, wrap: bool = True) -> None:
    h, w = canvas.shape[:2]
    for _ in range(n):
        word = "".join(rng.choice(list(_LETTERS), size=int(rng.integers(3, 8))))
        scale = float(rng.uniform(0.6, 2.2)) * h / 512
        x, y = int(rng.integers(0, w)), int(rng.integers(int(30 * scale), h))
        thickness = max(1, int(round(scale * rng.uniform(1.5, 3.0))))
        font, colour = int(rng.choice(_FONTS)), _colour(rng, 0, 160)
        for shift in (-w, 0, w) if wrap else (0,):
            cv2.putText(canvas, word, (x + shift, y), font, scale, colour, thickness, cv2.LINE_AA)


def _logos(canvas: np.ndarray, rng: np.random.Generator, n: int, wrap: bool = True) -> None:
    h, w = canvas.shape[:2]
    for _ in range(n):
        x, y = int(rng.integers(0, w)), int(rng.integers(0, h))
        size = int(rng.integers(h // 24, h // 7))
        colour, inner = _colour(rng), _colour(rng)
        round_logo = rng.random() < 0.5
        pts = rng.integers(-size, size, size=(int(rng.integers(3, 6)), 2))
        for shift in (-w, 0, w) if wrap else (0,):
            if round_logo:
                cv2.circle(canvas, (x + shift, y), size, colour, -1, cv2.LINE_AA)
                cv2.circle(canvas, (x + shift, y), size // 2, inner, -1, cv2.LINE_AA)
            else:
                poly = (pts + np.array([x + shift, y])).astype(np.int32)
                cv2.fillPoly(canvas, [poly], colour, cv2.LINE_AA)


def label_print(
    seed: int, size: tuple[int, int] = (512, 1536), n_words: int = 40, n_logos: int = 14
) -> np.ndarray:
    """A busy wrap-around label: bands of colour, words and logos. `size` = (rows, columns)."""
    rng = np.random.default_rng(seed)
    h, w = size
    canvas = np.empty((h, w, 3), np.uint8)
    canvas[:] = _colour(rng, 150, 256)
    for _ in range(3):
        y0 = int(rng.integers(0, h))
        cv2.rectangle(
            canvas, (0, y0), (w, y0 + int(rng.integers(h // 20, h // 6))), _colour(rng, 60, 256), -1
        )
    _logos(canvas, rng, n_logos)
    _text(canvas, rng, n_words)
    return canvas


def half_turn_print(seed: int, size: tuple[int, int] = (512, 1536)) -> np.ndarray:
    """A print that repeats exactly every half turn: one half-width label tiled twice."""
    h, w = size
    half = label_print(seed, (h, w // 2), n_words=20, n_logos=7)
    return np.concatenate([half, half], axis=1)


def plain_print(seed: int, size: tuple[int, int] = (512, 1536)) -> np.ndarray:
    """A featureless print: one colour with a faint smooth vertical gradient (a plain soup can)."""
    rng = np.random.default_rng(seed)
    h, w = size
    base = np.array(_colour(rng, 90, 220), float)
    ramp = np.linspace(-12.0, 12.0, h)[:, None, None]
    return np.clip(base + ramp + np.zeros((h, w, 3)), 0, 255).astype(np.uint8)


def wall_texture(seed: int, size: tuple[int, int] = (768, 1024)) -> np.ndarray:
    """A cluttered wall: posters, cables, stains; gives the background plenty of SIFT features."""
    rng = np.random.default_rng(seed + 7919)
    h, w = size
    canvas = np.empty((h, w, 3), np.uint8)
    canvas[:] = _colour(rng, 170, 230)
    for _ in range(6):
        x0, y0 = int(rng.integers(0, w)), int(rng.integers(0, h))
        cv2.rectangle(
            canvas,
            (x0, y0),
            (x0 + int(rng.integers(60, 200)), y0 + int(rng.integers(60, 250))),
            _colour(rng),
            -1,
        )
    _text(canvas, rng, 25, wrap=False)
    _logos(canvas, rng, 10, wrap=False)
    return canvas


def belt_texture(seed: int, size: tuple[int, int] = (256, 1024)) -> np.ndarray:
    """A dark conveyor belt with cleats and scuffs."""
    rng = np.random.default_rng(seed + 104729)
    h, w = size
    canvas = np.full((h, w, 3), 45, np.uint8)
    for x in range(0, w, 64):
        cv2.line(canvas, (x, 0), (x, h), (80, 80, 80), 3)
    for _ in range(60):
        c = (int(rng.integers(0, w)), int(rng.integers(0, h)))
        cv2.circle(canvas, c, int(rng.integers(2, 8)), _colour(rng, 30, 120), -1)
    return canvas
