"""Small numerical helpers shared by the engine tests."""

from __future__ import annotations

import numpy as np


def rms(a: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(a))))
