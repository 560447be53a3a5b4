"""Linear probes: ridge against the normal equations, out-of-fold predictions that never see their own
episode, paired bootstrap intervals, and fold assignment by episode."""

from __future__ import annotations

import numpy as np
import pytest

from models.core.intervals import percentile_interval
from models.core.linear_probe import GroupedRidge, episode_bootstrap, grouped_ridge_oof, r2_score
from pipelines.evaluation.representation_probe import fold_ids


def ridge_path(X, Y, Xq, alphas):
    """Reference: ridge on standardised features by an SVD of the training rows."""
    mu, sd = X.mean(0), X.std(0)
    sd = np.where(sd > 1e-8, sd, 1.0)
    U, s, Vt = np.linalg.svd((X - mu) / sd, full_matrices=False)
    UtY = U.T @ (Y - Y.mean(0))
    return np.stack(
        [((Xq - mu) / sd) @ Vt.T @ ((s / (s * s + a))[:, None] * UtY) + Y.mean(0) for a in alphas]
    )


def test_grouped_ridge_equals_the_normal_equations_on_every_training_set():
    rng = np.random.default_rng(0)
    X, Y = rng.normal(size=(60, 6)) * [1, 2, 3, 4, 5, 6] + 3.0, rng.normal(size=(60, 2))
    outer, inner = np.repeat(np.arange(3), 20), np.tile(np.repeat(np.arange(4), 5), 3)
    ridge = GroupedRidge(X, outer, inner)
    for train in (outer != 0, (outer != 1) & (inner != 2)):
        query = ~train
        for alpha in (1e-9, 0.5, 30.0):
            Xt = X[train]
            mu, sd = Xt.mean(0), Xt.std(0)
            Xs = (Xt - mu) / sd
            W = np.linalg.solve(Xs.T @ Xs + alpha * np.eye(6), Xs.T @ (Y[train] - Y[train].mean(0)))
            want = ((X[query] - mu) / sd) @ W + Y[train].mean(0)
            np.testing.assert_allclose(ridge.predict(train, Y, query, [alpha])[0], want, rtol=1e-8, atol=1e-9)
            np.testing.assert_allclose(
                ridge_path(Xt, Y[train], X[query], [alpha])[0], want, rtol=1e-8, atol=1e-9
            )
    # a vanishing penalty is ordinary least squares with an intercept
    A = np.c_[X[outer != 0], np.ones(40)]
    coef = np.linalg.lstsq(A, Y[outer != 0], rcond=None)[0]
    np.testing.assert_allclose(
        ridge.predict(outer != 0, Y, outer == 0, [1e-10])[0],
        np.c_[X[outer == 0], np.ones(20)] @ coef,
        atol=1e-6,
    )
    with pytest.raises(ValueError, match="whole atoms"):
        ridge.predict(np.arange(60) < 7, Y, outer == 0, [1.0])


def test_r2_score():
    Y = np.array([[1.0, 2.0], [2.0, 4.0], [3.0, 9.0]])
    assert r2_score(Y, Y) == 1.0
    assert r2_score(Y, np.broadcast_to(Y.mean(0), Y.shape)) == pytest.approx(0.0)
    constant = np.c_[Y, np.full(3, 7.0)]  # a dimension that never varies has no R² and is left out
    assert r2_score(constant, np.c_[Y, np.zeros(3)]) == 1.0


def _episodes(n_tasks=3, per_task=6, length=20, dim=5, seed=0):
    rng = np.random.default_rng(seed)
    episode = np.repeat(np.arange(n_tasks * per_task), length)
    stratum = episode // per_task
    rank = episode % per_task
    return rng, episode, stratum, rank, dim


def test_out_of_fold_probe_recovers_a_linear_target_and_not_noise():
    rng, episode, stratum, rank, dim = _episodes()
    X = rng.normal(size=(len(episode), dim))
    Y = X @ rng.normal(size=(dim, 3)) + 0.05 * rng.normal(size=(len(episode), 3))
    oof, alphas = grouped_ridge_oof(X, Y, rank, rank, [0.01, 1.0, 100.0])
    assert r2_score(Y, oof) > 0.99 and len(alphas) == 6
    noise = rng.normal(size=(len(episode), 50))
    oof_noise, _ = grouped_ridge_oof(noise, Y, rank, rank, [0.01, 1.0, 100.0, 1e4])
    assert r2_score(Y, oof_noise) < 0.05


def test_out_of_fold_predictions_never_see_their_own_episode():
    """An episode-identity feature predicts a per-episode offset perfectly in sample, not out of fold."""
    rng, episode, stratum, rank, _ = _episodes()
    n_eps = episode.max() + 1
    X = np.eye(n_eps)[episode]  # one-hot episode id
    Y = rng.normal(size=(n_eps, 1))[episode]  # a constant per episode
    in_sample = ridge_path(X, Y, X, [1e-6])[0]
    assert r2_score(Y, in_sample) > 0.999
    oof, _ = grouped_ridge_oof(X, Y, rank, rank, [1e-6, 1.0])
    assert r2_score(Y, oof) < 0.0  # nothing learned carries over to unseen episodes


def test_paired_bootstrap():
    rng, episode, stratum, rank, _ = _episodes()
    Y = rng.normal(size=(len(episode), 2))
    good = Y + 0.3 * rng.normal(size=Y.shape)
    bad = Y + 1.0 * rng.normal(size=Y.shape)
    boot = episode_bootstrap({"good": good, "bad": bad, "same": good.copy()}, Y, episode, stratum, 300, 0)
    assert np.array_equal(boot["good"], boot["same"])  # the same resamples for every method
    d = percentile_interval(boot["good"] - boot["bad"], r2_score(Y, good) - r2_score(Y, bad))
    assert d["ci95_low"] > 0 and d["ci95_low"] <= d["mean"] <= d["ci95_high"]
    again = episode_bootstrap({"good": good}, Y, episode, stratum, 300, 0)
    assert np.array_equal(again["good"], boot["good"])  # seeded


def test_folds_hold_out_one_demonstration_of_every_task():
    tasks = ["a"] * 6 + ["b"] * 6 + ["c"] * 4
    outer, inner = fold_ids(tasks, 4, seed=0)
    for f in range(4):
        assert sorted({tasks[i] for i in np.flatnonzero(outer == f)}) == ["a", "b", "c"]
    for t in "abc":
        members = [i for i, x in enumerate(tasks) if x == t]
        assert sorted(inner[members]) == list(range(len(members)))  # inner folds: one episode each
    assert np.array_equal(fold_ids(tasks, 4, seed=0)[0], outer)


def test_percentile_interval_is_the_central_quantile_range():
    """The one bootstrap interval: its bounds are the 2.5th and 97.5th percentiles (other levels
    alike), the point estimate is passed through, and `digits` rounds all three."""
    from models.core.intervals import percentile_interval

    v = np.arange(1001, dtype=np.float64)  # percentiles of 0..1000 are exact: q * 1000
    r = percentile_interval(v, 7.123456)
    assert r == {"mean": 7.123456, "ci95_low": 25.0, "ci95_high": 975.0}
    assert percentile_interval(v, 0.0, level=0.9)["ci95_low"] == 50.0
    assert percentile_interval(v / 3, 1 / 3, digits=4) == {
        "mean": 0.3333,
        "ci95_low": 8.3333,
        "ci95_high": 325.0,
    }
