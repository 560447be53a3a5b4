"""Paired intervals by a hierarchical bootstrap: training seeds, then the units within each group.

One resampling draw is shared by every method, so the difference of two methods' resampled means is
paired by seed and unit (Metaworld placements within a task; test videos within a corpus).
"""

from __future__ import annotations

import numpy as np


def hierarchical_bootstrap(x: np.ndarray, n: int, seed: int) -> np.ndarray:
    """x (M, T, S, P) successes of M methods on T tasks, S training seeds and P placements (every seed
    runs the same placements) -> (n, M) resampled means over tasks: the seeds are drawn with
    replacement, then the placements within each task, and every method gets the same draw (so a
    difference of two columns is paired by seed and placement)."""
    rng = np.random.default_rng(seed)
    _, t, s, p = x.shape
    seeds = np.zeros((n, s))
    np.add.at(seeds, (np.arange(n)[:, None], rng.integers(s, size=(n, s))), 1.0)  # (n, S) counts
    places = np.zeros((n, t, p))
    np.add.at(
        places,
        (np.arange(n)[:, None, None], np.arange(t)[None, :, None], rng.integers(p, size=(n, t, p))),
        1.0,
    )
    return np.einsum("bs,btp,mtsp->bm", seeds, places, x) / (s * p * t)
