"""Deterministic band-limited surface textures for the prisms, with a few blur levels.

SAD matching needs texture that both cameras sample alike. White noise would alias differently
in the two images, so the texture is filtered noise: a 1/f amplitude spectrum between a short
and a long wavelength, which keeps a useful grey-level gradient whether the surface is near
(magnified) or far. Each further level halves the highest frequency kept; the renderer picks
the level by distance so that a pixel never spans more than about one texel of detail
(a cheap mipmap).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from stereo_sketch.config_types import check_types


@dataclass(frozen=True, slots=True)
class TextureConfig:
    """How prism surfaces look.

    Attributes:
        texel: texel size (m); the finest detail is two texels.
        max_wavelength: the longest wavelength kept (m); longer gives blotchier surfaces.
        slope: the amplitude spectrum falls as frequency**-slope; 0 is white within the band,
            1 is the "natural image" 1/f, which puts more contrast into large blotches and less
            into the pixel-to-pixel gradient that SAD needs.
        contrast: standard deviation of the finest level in grey levels; higher is easier to
            match and makes occlusion edges stronger.
        levels: blur levels; level ``l`` keeps wavelengths of at least ``2 * texel * 2**l``.
    """

    texel: float = 0.005
    max_wavelength: float = 0.12
    slope: float = 0.7
    contrast: float = 50.0
    levels: int = 4

    def __post_init__(self) -> None:
        check_types(self)
        if self.texel <= 0.0 or self.max_wavelength <= 2.0 * self.texel:
            raise ValueError("need texel > 0 and max_wavelength > 2 * texel")
        if self.levels < 1:
            raise ValueError(f"TextureConfig.levels must be >= 1, got {self.levels}")


def surface_texture(seed: int, rows: int, cols: int, config: TextureConfig) -> NDArray[np.float32]:
    """Zero-mean texture levels of shape (levels, rows, cols); periodic along the columns.

    The columns run around the prism's perimeter, so periodicity makes the seam invisible.
    """
    rng = np.random.default_rng(seed)
    noise = rng.standard_normal((rows, cols))
    spectrum = np.fft.rfft2(noise)
    fy = np.fft.fftfreq(rows)[:, None]
    fx = np.fft.rfftfreq(cols)[None, :]
    radius = np.hypot(fy, fx)  # cycles per texel
    low = config.texel / config.max_wavelength
    with np.errstate(divide="ignore"):
        amplitude = np.where(radius > 0.0, np.maximum(radius, low) ** -config.slope, 0.0)
    # A smooth high-pass below the longest wavelength keeps large blotches out.
    amplitude *= 1.0 - np.exp(-((radius / low) ** 2))
    out = np.empty((config.levels, rows, cols), dtype=np.float32)
    scale = 1.0
    for level in range(config.levels):
        cutoff = 0.5 / 2.0**level
        # Half amplitude at the cutoff, steep beyond it.
        filt = amplitude * np.exp(-math.log(2.0) * (radius / cutoff) ** 4)
        tex = np.fft.irfft2(spectrum * filt, s=(rows, cols))
        if level == 0:
            std = float(tex.std())
            scale = config.contrast / std if std > 0.0 else 0.0
        out[level] = (tex * scale).astype(np.float32)
    return out
