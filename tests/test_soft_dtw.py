"""Soft-DTW against a naive O(nm) reference DP: values, gradients, lengths, bands, small gamma."""

import math

import numpy as np
import pytest
import torch

from models.soft_dtw import dtw_path, soft_dtw, soft_dtw_divergence, soft_dtw_from_cost, squared_l2

BACKENDS = ["numba", "torch"]


def naive_sdtw(D: np.ndarray, gamma: float, band: float = 0.0) -> float:
    """The textbook recursion, one cell at a time, in float64."""
    n, m = D.shape
    R = np.full((n + 1, m + 1), np.inf)
    R[0, 0] = 0.0
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            if band > 0 and abs(i * m - j * n) > band * max(n, m):
                continue
            prev = np.array([R[i - 1, j - 1], R[i - 1, j], R[i, j - 1]])
            if np.isinf(prev).all():
                continue
            mn = prev.min()
            R[i, j] = D[i - 1, j - 1] + mn - gamma * math.log(np.exp(-(prev - mn) / gamma).sum())
    return R[n, m]


def naive_grad(D: np.ndarray, gamma: float, band: float = 0.0, eps: float = 1e-6) -> np.ndarray:
    """Central finite differences of the naive recursion with respect to D."""
    g = np.zeros_like(D)
    for idx in np.ndindex(D.shape):
        Dp, Dm = D.copy(), D.copy()
        Dp[idx] += eps
        Dm[idx] -= eps
        vp, vm = naive_sdtw(Dp, gamma, band), naive_sdtw(Dm, gamma, band)
        g[idx] = 0.0 if not (np.isfinite(vp) and np.isfinite(vm)) else (vp - vm) / (2 * eps)
    return g


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("gamma", [1e-3, 0.1, 1.0, 10.0])
def test_values_and_gradients_against_reference(backend, gamma):
    rng = np.random.default_rng(int(gamma * 1000))
    for _ in range(3):
        n, m = rng.integers(2, 7, size=2)
        D = torch.tensor(rng.uniform(0, 2, (1, n, m)), dtype=torch.float64, requires_grad=True)
        v = soft_dtw_from_cost(D, gamma, backend=backend)
        v.sum().backward()
        np.testing.assert_allclose(v.item(), naive_sdtw(D[0].detach().numpy(), gamma), rtol=1e-10, atol=1e-10)
        if gamma >= 0.1:  # finite differences are meaningless at a hard minimum
            np.testing.assert_allclose(D.grad[0].numpy(), naive_grad(D[0].detach().numpy(), gamma), atol=1e-5)
        assert torch.isfinite(D.grad).all()


@pytest.mark.parametrize("backend", BACKENDS)
def test_unequal_lengths_in_a_batch_equal_unpadded_pairs(backend):
    rng = np.random.default_rng(1)
    lx, ly = [5, 3, 7], [4, 7, 2]
    x = torch.tensor(rng.normal(size=(3, 7, 4)), requires_grad=True)
    y = torch.tensor(rng.normal(size=(3, 7, 4)), requires_grad=True)
    v = soft_dtw(x, y, 0.5, x_lengths=lx, y_lengths=ly, backend=backend)
    v.sum().backward()
    for b in range(3):
        xb = x[b : b + 1, : lx[b]].detach().clone().requires_grad_(True)
        yb = y[b : b + 1, : ly[b]].detach().clone().requires_grad_(True)
        vb = soft_dtw(xb, yb, 0.5, backend=backend)
        vb.sum().backward()
        torch.testing.assert_close(v[b], vb[0], atol=1e-10, rtol=0)
        torch.testing.assert_close(x.grad[b, : lx[b]], xb.grad[0], atol=1e-10, rtol=0)
        assert (x.grad[b, lx[b]:] == 0).all() and (y.grad[b, ly[b]:] == 0).all()


@pytest.mark.parametrize("backend", BACKENDS)
def test_band_stays_finite_with_unequal_lengths(backend):
    rng = np.random.default_rng(2)
    for n, m, band in [(6, 3, 1.0), (3, 8, 1.0), (9, 9, 2.0), (10, 4, 1.5)]:
        D = torch.tensor(rng.uniform(0, 1, (1, n, m)), requires_grad=True)
        v = soft_dtw_from_cost(D, 0.3, band=band, backend=backend)
        v.sum().backward()
        assert torch.isfinite(v).all() and torch.isfinite(D.grad).all()
        np.testing.assert_allclose(v.item(), naive_sdtw(D[0].detach().numpy(), 0.3, band), rtol=1e-10)
        np.testing.assert_allclose(D.grad[0].numpy(), naive_grad(D[0].detach().numpy(), 0.3, band), atol=1e-5)


def test_gradcheck_through_squared_l2():
    rng = np.random.default_rng(3)
    x = torch.tensor(rng.normal(size=(2, 5, 3)), requires_grad=True)
    y = torch.tensor(rng.normal(size=(2, 4, 3)), requires_grad=True)
    assert torch.autograd.gradcheck(lambda a, b: soft_dtw(a, b, 0.7), (x, y))
    assert torch.autograd.gradcheck(lambda a, b: soft_dtw(a, b, 0.7, backend="torch", band=1.0), (x, y))


def test_small_gamma_no_nan_and_approaches_hard_dtw():
    rng = np.random.default_rng(4)
    x = torch.tensor(rng.normal(size=(1, 30, 2)) * 10, dtype=torch.float32, requires_grad=True)
    y = torch.tensor(rng.normal(size=(1, 25, 2)) * 10, dtype=torch.float32)
    v = soft_dtw(x, y, gamma=1e-3)
    v.backward()
    assert torch.isfinite(v).all() and torch.isfinite(x.grad).all()
    cost, path = dtw_path(squared_l2(x, y)[0])
    assert abs(v.item() - cost) < 1e-3 * 30 * 25 * 0.01 + 1e-2
    assert tuple(path[0]) == (0, 0) and tuple(path[-1]) == (29, 24)
    assert (np.diff(path, axis=0) >= 0).all() and (np.diff(path, axis=0).sum(1) >= 1).all()


def test_hard_path_on_known_alignment():
    x = np.array([0.0, 0.0, 1.0, 2.0, 2.0])
    y = np.array([0.0, 1.0, 2.0])
    D = (x[:, None] - y[None]) ** 2
    cost, path = dtw_path(D)
    assert cost == 0.0 and path.tolist() == [[0, 0], [1, 0], [2, 1], [3, 2], [4, 2]]


def test_divergence_zero_on_identity_and_positive_otherwise():
    rng = np.random.default_rng(5)
    x = torch.tensor(rng.normal(size=(2, 6, 3)))
    y = torch.tensor(rng.normal(size=(2, 8, 3)))
    torch.testing.assert_close(soft_dtw_divergence(x, x), torch.zeros(2, dtype=torch.float64), atol=1e-10, rtol=0)
    assert (soft_dtw_divergence(x, y) > 0).all()


def test_float32_inputs_keep_dtype_and_non_leaf_grads():
    x = torch.randn(2, 5, 3, requires_grad=True)
    h = torch.nn.Linear(3, 3)(x)  # non-leaf
    v = soft_dtw(h, torch.randn(2, 4, 3))
    assert v.dtype == torch.float32
    v.sum().backward()
    assert x.grad is not None and torch.isfinite(x.grad).all()


def test_bad_arguments():
    with pytest.raises(ValueError, match="gamma must be > 0"):
        soft_dtw_from_cost(torch.zeros(1, 2, 2), gamma=0)
    with pytest.raises(ValueError, match="lengths must be"):
        soft_dtw_from_cost(torch.zeros(1, 2, 2), x_lengths=[3])
