"""Linear probes: how much of a target a frozen representation holds linearly, measured on held-out
episodes, with a paired bootstrap interval.

    oof, chosen = grouped_ridge_oof(X, Y, outer, inner, alphas)  # (N, K) out-of-fold predictions
    r2 = r2_score(Y, oof)                                       # mean over the K target dimensions
    boot = episode_bootstrap({"a": oof_a, "b": oof_b}, Y, episode, stratum, n=2000, seed=0)

Every prediction of a frame comes from a ridge model fitted without its episode (folds are groups of
episodes), and the ridge penalty is chosen by an inner cross-validation over the training episodes
only, so no choice sees the frames it is scored on. Features and targets are standardised with the
training fold's statistics.
"""

from __future__ import annotations

import numpy as np


def r2_score(Y: np.ndarray, P: np.ndarray) -> float:
    """1 - SSE/SST per target dimension, averaged over the dimensions that vary (sklearn's uniform
    average; a constant dimension, e.g. a gripper command that never changes, has no R²)."""
    sse = ((Y - P) ** 2).sum(0)
    sst = ((Y - Y.mean(0)) ** 2).sum(0)
    varies = sst > 1e-12 * max(1.0, float(sst.max(initial=0.0)))
    return float(np.mean(1.0 - sse[varies] / sst[varies])) if varies.any() else float("nan")


class GroupedRidge:
    """Ridge fits of targets on features X (N, D) with an intercept, for any training set that is a union
    of atoms (frames sharing an (outer, inner) fold pair), from per-atom sufficient statistics.

    Features are standardised by the training set's mean and standard deviation and the penalty
    alpha * |W|^2 applies to the standardised weights, i.e. for each training set
    W_s = (Xsᵀ Xs + alpha I)^-1 Xsᵀ (Y - mean Y); one eigendecomposition per training set serves
    every alpha and every target."""

    def __init__(self, X: np.ndarray, outer: np.ndarray, inner: np.ndarray):
        self.X = np.asarray(X, dtype=np.float64)
        pairs = np.stack([outer, inner], 1)
        self.atoms, self.atom_of = np.unique(pairs, axis=0, return_inverse=True)
        self.atom_of = self.atom_of.ravel()
        rows = [np.flatnonzero(self.atom_of == a) for a in range(len(self.atoms))]
        self.n = np.array([len(r) for r in rows], dtype=np.float64)
        self.sx = np.stack([self.X[r].sum(0) for r in rows])  # (A, D)
        self.gram = np.stack([self.X[r].T @ self.X[r] for r in rows])  # (A, D, D)
        self._basis: dict[tuple[int, ...], tuple] = {}

    def _fit_basis(self, atoms: tuple[int, ...]):
        if atoms not in self._basis:
            idx = list(atoms)
            n = self.n[idx].sum()
            mu = self.sx[idx].sum(0) / n
            scatter = self.gram[idx].sum(0) - n * np.outer(mu, mu)  # centred Xᵀ X
            sd = np.sqrt(np.clip(np.diag(scatter) / n, 0.0, None))
            sd = np.where(sd > 1e-8, sd, 1.0)
            lam, Q = np.linalg.eigh(scatter / np.outer(sd, sd))  # standardised scatter
            self._basis[atoms] = (n, mu, sd, np.clip(lam, 0.0, None), Q)
        return self._basis[atoms]

    def predict(
        self, train_rows: np.ndarray, Y: np.ndarray, query_rows: np.ndarray, alphas: list[float]
    ) -> np.ndarray:
        """(len(alphas), M, K) predictions at X[query_rows] of fits on the rows `train_rows` (a boolean
        mask that must be a union of atoms) of Y (N, K)."""
        atoms = tuple(int(a) for a in np.unique(self.atom_of[train_rows]))
        if not np.array_equal(np.isin(self.atom_of, atoms), train_rows):
            raise ValueError("training rows must be whole atoms (fold pairs)")
        n, mu, sd, lam, Q = self._fit_basis(atoms)
        Yt = Y[train_rows]
        y_mean = Yt.mean(0)
        b = (self.X[train_rows] - mu).T @ (Yt - y_mean) / sd[:, None]  # Xsᵀ Yc, (D, K)
        Qb = Q.T @ b
        Xq = (self.X[query_rows] - mu) / sd  # (M, D)
        XqQ = Xq @ Q
        return np.stack([XqQ @ (Qb / (lam + a)[:, None]) + y_mean for a in alphas])


def grouped_ridge_oof(
    X: np.ndarray,
    Y: np.ndarray,
    outer: np.ndarray,
    inner: np.ndarray,
    alphas: list[float],
    ridge: GroupedRidge | None = None,
) -> tuple[np.ndarray, list[float]]:
    """Out-of-fold ridge predictions (N, K) and the penalty chosen in each outer fold.

    `outer` (N,) names each frame's outer fold; `inner` (N,) its inner fold, used only within an
    outer training set to pick the penalty (highest mean inner R²; ties to the larger penalty).
    `ridge`: a GroupedRidge of (X, outer, inner) to reuse across targets."""
    ridge = ridge or GroupedRidge(X, outer, inner)
    oof = np.full(Y.shape, np.nan)
    chosen = []
    for f in np.unique(outer):
        tr, te = outer != f, outer == f
        scores = np.zeros(len(alphas))
        for g in np.unique(inner[tr]):
            fit, val = tr & (inner != g), tr & (inner == g)
            if not fit.any() or not val.any():
                continue
            preds = ridge.predict(fit, Y, val, alphas)
            scores += np.nan_to_num(np.array([r2_score(Y[val], p) for p in preds]), nan=-np.inf)
        best = max(range(len(alphas)), key=lambda i: (round(scores[i], 12), alphas[i]))
        oof[te] = ridge.predict(tr, Y, te, [alphas[best]])[0]
        chosen.append(float(alphas[best]))
    return oof, chosen


def episode_bootstrap(
    preds: dict[str, np.ndarray], Y: np.ndarray, episode: np.ndarray, stratum: np.ndarray, n: int, seed: int
) -> dict[str, np.ndarray]:
    """R² of each method's predictions on `n` bootstrap resamples of the episodes (with replacement,
    within each stratum, e.g. the task), the same resamples for every method, so differences are
    paired: name -> (n,) R² values."""
    rng = np.random.default_rng(seed)
    eps_of = {s: np.unique(episode[stratum == s]) for s in np.unique(stratum)}
    rows_of = {e: np.flatnonzero(episode == e) for e in np.unique(episode)}
    out = {k: np.empty(n) for k in preds}
    for b in range(n):
        picked = [e for s in sorted(eps_of) for e in rng.choice(eps_of[s], len(eps_of[s]), replace=True)]
        idx = np.concatenate([rows_of[e] for e in picked])
        for k, p in preds.items():
            out[k][b] = r2_score(Y[idx], p[idx])
    return out
