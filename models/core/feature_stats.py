"""How many directions a set of features spreads over: a diagnostic of frozen representations.

    effective_rank(F)        # F (N, D): exp(entropy of the centred spectrum), in [1, min(N, D)]
    top_variance(F, k)       # the share of the variance in the k leading principal directions

A representation whose features of a demonstration's frames vary along a handful of directions (the
arm's position, say) can tell a policy little beyond what proprioception says; these numbers show it.
"""

from __future__ import annotations

import numpy as np


def _spectrum(x: np.ndarray) -> np.ndarray:
    """Normalised variance per principal direction of x (N, D), largest first (sums to 1)."""
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 2 or len(x) < 2:
        raise ValueError(f"features must be (N >= 2, D), got shape {x.shape}")
    s = np.linalg.svd(x - x.mean(0), compute_uv=False) ** 2  # (min(N, D),)
    total = s.sum()
    if total <= 0:
        return np.zeros_like(s)
    return s / total


def effective_rank(x: np.ndarray) -> float:
    """exp(-sum p log p) of the normalised centred spectrum (Roy & Vetterli 2007): k for k equal
    directions, 1 for one, 0 for constant features."""
    p = _spectrum(x)
    p = p[p > 0]
    return float(np.exp(-(p * np.log(p)).sum())) if len(p) else 0.0


def top_variance(x: np.ndarray, k: int) -> float:
    """The fraction of the total variance in the k leading principal directions."""
    return float(_spectrum(x)[:k].sum())
