"""Small numerical helpers shared by the engine tests."""

from __future__ import annotations

import numpy as np


def gaussian_downsample_matrix(small: int, factor: int, margin: int, sigma_small: float = 0.5):
    """Rows of weights that average a ``factor``x supersampled signal into ``small`` pixels.

    The large signal covers the small window plus ``margin`` small pixels on each side, so
    large sample k (centre k + ½) sits at small coordinate (k + ½)/factor - margin. Row c is
    a Gaussian of std ``sigma_small`` small pixels (σ = 4 large pixels at 8x: the issue's
    reference) centred on small pixel centre c + ½, normalised to sum 1.
    """
    large = (small + 2 * margin) * factor
    centres = (np.arange(large) + 0.5) / factor - margin
    target = np.arange(small) + 0.5
    weights = np.exp(-0.5 * ((centres[None, :] - target[:, None]) / sigma_small) ** 2)
    return weights / weights.sum(axis=1, keepdims=True)


def supersampled(image: np.ndarray, wy: np.ndarray, wx: np.ndarray) -> np.ndarray:
    """Apply separable downsample matrices to an (H, W) or (H, W, C) image."""
    if image.ndim == 2:
        return wy @ image @ wx.T
    return np.stack([wy @ image[..., c] @ wx.T for c in range(image.shape[2])], axis=-1)


def rms(a: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(a))))
