"""Running mean/std normalizer (openai-baselines HER): statistics in float64, clipped outputs."""

from __future__ import annotations

import numpy as np


class Normalizer:
    """Normalizes x to clip((x - mean) / std, -clip, clip) with std >= eps.

    Statistics are exact running sums over every vector passed to `update`, so the result does
    not depend on how the data was chunked.
    """

    def __init__(self, size: int, eps: float = 0.01, clip: float = 5.0) -> None:
        self.size, self.eps, self.clip = size, eps, clip
        self.sum = np.zeros(size, np.float64)
        self.sumsq = np.zeros(size, np.float64)
        self.count = 0
        self.mean = np.zeros(size, np.float32)
        self.std = np.ones(size, np.float32)

    def update(self, x: np.ndarray) -> None:
        """Add a batch of vectors (..., size) to the statistics and recompute mean and std."""
        x = np.asarray(x, np.float64).reshape(-1, self.size)
        self.sum += x.sum(axis=0)
        self.sumsq += np.square(x).sum(axis=0)
        self.count += x.shape[0]
        self._recompute()

    def _recompute(self) -> None:
        mean = self.sum / max(self.count, 1)
        var = np.maximum(self.eps**2, self.sumsq / max(self.count, 1) - np.square(mean))
        self.mean = mean.astype(np.float32)
        self.std = np.sqrt(var).astype(np.float32)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """Normalize (..., size) -> (..., size) float32."""
        return np.clip((x - self.mean) / self.std, -self.clip, self.clip).astype(np.float32)

    def state_dict(self) -> dict:
        return {"sum": self.sum.tolist(), "sumsq": self.sumsq.tolist(), "count": self.count,
                "size": self.size}

    def load_state_dict(self, state: dict) -> None:
        if state["size"] != self.size:
            raise ValueError(f"normalizer size {state['size']} != {self.size}")
        self.sum = np.asarray(state["sum"], np.float64)
        self.sumsq = np.asarray(state["sumsq"], np.float64)
        self.count = int(state["count"])
        self._recompute()
