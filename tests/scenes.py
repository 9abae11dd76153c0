"""Generated test scenes: band-limited texture layers and stereo / motion pairs built from them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatImage = NDArray[np.float64]
Image = NDArray[np.uint8]


def texture(
    rng: np.random.Generator, height: int, width: int, contrast: float = 45.0
) -> FloatImage:
    """Band-limited random texture (white noise through a 9-tap binomial filter, twice over),
    mean 128 and standard deviation ``contrast`` grey levels, before quantisation."""
    kernel = np.array([1, 8, 28, 56, 70, 56, 28, 8, 1], np.float64) / 256.0
    pad = kernel.size
    noise = rng.standard_normal((height + 2 * pad, width + 2 * pad))
    for axis in (0, 1):
        noise = np.apply_along_axis(np.convolve, axis, noise, kernel, mode="same")
    out = noise[pad : pad + height, pad : pad + width]
    out = (out - out.mean()) / out.std()
    return np.asarray(128.0 + contrast * out, dtype=np.float64)


def quantise(
    image: FloatImage, rng: np.random.Generator | None = None, noise: float = 0.0
) -> Image:
    """Add Gaussian sensor noise of ``noise`` grey levels, round and clip to uint8."""
    out = image
    if rng is not None and noise > 0.0:
        out = image + rng.normal(0.0, noise, image.shape)
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)


@dataclass
class Pair:
    """A rendered stereo pair and, per pixel of each image, the index of the layer it shows."""

    left: Image
    right: Image
    left_labels: NDArray[np.int64]
    right_labels: NDArray[np.int64]
    disparities: list[int]
    dy: int


def layered_pair(
    layers: list[tuple[FloatImage, NDArray[np.bool_], int]],
    height: int,
    width: int,
    dy: int = 0,
    rng: np.random.Generator | None = None,
    noise: float = 0.0,
) -> Pair:
    """A stereo pair of fronto-parallel layers, back to front.

    Each layer is ``(scene, mask, disparity)`` with ``scene`` and ``mask`` covering a canvas that
    is ``margin`` pixels larger than the image on every side, where ``margin`` is
    ``(scene.shape[1] - width) // 2``. A scene point drawn at left ``(x, y)`` appears in the right
    image at ``(x - d, y - dy)``: left-referenced matching finds ``dx = -d`` and ``dy = -dy``.
    Later layers cover earlier ones in each image separately, so occlusion is real.
    """
    left = np.zeros((height, width))
    right = np.zeros((height, width))
    left_labels = np.full((height, width), -1, np.int64)
    right_labels = np.full((height, width), -1, np.int64)
    ys, xs = np.mgrid[0:height, 0:width]
    for k, (scene, mask, d) in enumerate(layers):
        m = (scene.shape[1] - width) // 2
        lm = mask[ys + m, xs + m]
        left[lm] = scene[ys + m, xs + m][lm]
        left_labels[lm] = k
        # The right image at (x, y) shows the scene point (x + d, y + dy).
        rm = mask[ys + m + dy, xs + m + d]
        right[rm] = scene[ys + m + dy, xs + m + d][rm]
        right_labels[rm] = k
    return Pair(
        quantise(left, rng, noise),
        quantise(right, rng, noise),
        left_labels,
        right_labels,
        [d for _, _, d in layers],
        dy,
    )
