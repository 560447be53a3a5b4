"""Principal directions of frame embeddings, fast on many rows: an eigendecomposition of the D x D
covariance (one matrix product, then torch's eigh in float64) instead of an SVD of the N x D data
(40 s for 20000 x 1280 on one core, against about 2 s here)."""

from __future__ import annotations

import numpy as np
import torch


def pca_basis(X: np.ndarray, k: int, seed: int = 0, max_rows: int = 10000) -> np.ndarray:
    """(k, D) orthonormal top-k principal directions of the rows of X (N, D), from at most `max_rows`
    rows drawn with the seed, centred on their mean; each direction's sign is fixed so that its
    largest-magnitude entry is positive (the same data give the same basis)."""
    X = np.asarray(X, dtype=np.float64)
    rng = np.random.default_rng(seed)
    sample = X[rng.choice(len(X), size=min(len(X), max_rows), replace=False)] if len(X) > max_rows else X
    sample = sample - sample.mean(0)
    k = min(k, X.shape[1], len(sample))
    if sample.shape[0] < sample.shape[1]:  # fewer rows than dimensions: the Gram matrix is smaller
        w, u = _eigh(sample @ sample.T)  # (n,), (n, n) ascending
        top = np.argsort(-w)[:k]
        vt = (u[:, top].T @ sample) / np.sqrt(np.maximum(w[top], 1e-12))[:, None]  # (k, D)
    else:
        w, v = _eigh(sample.T @ sample)  # (D,), (D, D) ascending
        vt = v[:, np.argsort(-w)[:k]].T  # (k, D)
    flip = np.sign(vt[np.arange(len(vt)), np.abs(vt).argmax(1)])
    return vt * np.where(flip == 0, 1.0, flip)[:, None]


def _eigh(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    w, v = torch.linalg.eigh(torch.from_numpy(np.ascontiguousarray(a, dtype=np.float64)))
    return w.numpy(), v.numpy()
