"""The behaviour-cloning gate: what a frozen backbone gives a BC head, measured before any rollout.

    episode_action_mse(policy, feats, proprio, actions)   # per held-out episode, normalised actions
    placement_probe_r2(X, Y)                               # h -> object / goal position, by placement

Both read demonstrations only. The head is the exact BC head stage `bc` trained on the task's demo
subset; it is scored on the task's other recorded demonstrations (`held_out`: other placements of
the objects and the goal). The probe is a ridge map from a frame's features to a position, fitted
within one task and scored on a placement it did not see (leave one episode out), against predicting
the training placements' mean: R^2 > 0 means the features locate the object / goal at a new placement.
"""

from __future__ import annotations

import numpy as np
import torch

from models.bc_policy import BCPolicy

ALPHAS = (0.1, 1.0, 10.0, 100.0, 1000.0)  # ridge penalties, chosen per fold on its training episodes


@torch.no_grad()
def episode_action_mse(
    policy: BCPolicy,
    feats: list[torch.Tensor],
    proprio: list[torch.Tensor] | None,
    actions: list[torch.Tensor],
) -> np.ndarray:
    """The head's mean squared error on each episode's normalised actions: feats[i] (T_i, D) frozen
    features (D = 0 for proprioception only), proprio[i] (T_i, P) normalised, actions[i] (T_i, A)
    normalised with the training demos' statistics -> (E,)."""
    policy.eval()
    out = []
    for i, (f, a) in enumerate(zip(feats, actions, strict=True)):
        p = None if proprio is None else proprio[i]
        pred = policy.head_forward(policy.body(f), p)  # (T_i, A)
        out.append(float(((pred - a) ** 2).mean()))
    return np.asarray(out)


def _ridge_fit(x: np.ndarray, y: np.ndarray, alpha: float) -> tuple[np.ndarray, ...]:
    """Ridge on standardised x (N, D) -> y (N, k); returns what _ridge_predict needs."""
    mu, sd = x.mean(0), x.std(0) + 1e-6
    xs = (x - mu) / sd
    y_mu = y.mean(0)
    # dual form: (X X^T + alpha I)^-1 y, cheap when N < D (1280-D ImageNet features)
    k = xs @ xs.T  # (N, N)
    coef = np.linalg.solve(k + alpha * np.eye(len(k)), y - y_mu)  # (N, k)
    return mu, sd, xs.T @ coef, y_mu  # w (D, k)


def _ridge_predict(model: tuple[np.ndarray, ...], x: np.ndarray) -> np.ndarray:
    mu, sd, w, y_mu = model
    return ((x - mu) / sd) @ w + y_mu


def _fold(xs: list[np.ndarray], ys: list[np.ndarray], i: int, alpha: float) -> tuple[float, float]:
    """Episode i held out: (sum of squared errors of a fit on the others, sum of squares about their mean)."""
    xt = np.concatenate([x for j, x in enumerate(xs) if j != i])
    yt = np.concatenate([y for j, y in enumerate(ys) if j != i])
    pred = _ridge_predict(_ridge_fit(xt, yt, alpha), xs[i])
    return float(((pred - ys[i]) ** 2).sum()), float(((ys[i] - yt.mean(0)) ** 2).sum())


def placement_probe_r2(xs: list[np.ndarray], ys: list[np.ndarray], alphas=ALPHAS) -> float:
    """R^2 of a ridge map from features xs[i] (T_i, D) to targets ys[i] (T_i, k), each episode (one
    placement) held out in turn; the penalty is chosen on the other episodes alone (an inner leave-one-
    episode-out). 1 - sum SSE / sum of squares about the training episodes' mean (0: no better than
    the mean of the placements seen). Needs at least 3 episodes."""
    if len(xs) < 3:
        raise ValueError(f"a placement probe needs at least 3 episodes, got {len(xs)}")
    sse = sst = 0.0
    for i in range(len(xs)):
        train_x, train_y = xs[:i] + xs[i + 1 :], ys[:i] + ys[i + 1 :]
        inner = [sum(_fold(train_x, train_y, j, a)[0] for j in range(len(train_x))) for a in alphas]
        e, t = _fold(xs, ys, i, alphas[int(np.argmin(inner))])
        sse, sst = sse + e, sst + t
    return 1.0 - sse / max(sst, 1e-12)
