"""Soft-DTW against a naive O(nm) reference DP: values, gradients, lengths, bands, small gamma."""

import math

import numpy as np
import pytest
import torch

from models.core.soft_dtw import dtw_path, soft_dtw, soft_dtw_divergence, soft_dtw_from_cost, squared_l2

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
        assert (x.grad[b, lx[b] :] == 0).all() and (y.grad[b, ly[b] :] == 0).all()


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
    torch.testing.assert_close(
        soft_dtw_divergence(x, x), torch.zeros(2, dtype=torch.float64), atol=1e-10, rtol=0
    )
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


# ---------------------------------------------------------------------------------------------
# The stored-weight CPU kernel against the previous kernel (R stored, three exps per cell in the
# backward), kept here as the reference it replaced.
# ---------------------------------------------------------------------------------------------
import numba  # noqa: E402

from models.core import soft_dtw as sd  # noqa: E402


@numba.njit(cache=True)
def _ref_forward(D, nx, ny, gamma, band):  # D (B, N, M) -> R (B, N+2, M+2)
    B, N, M = D.shape
    R = np.full((B, N + 2, M + 2), np.inf)
    for b in range(B):
        n, m = nx[b], ny[b]
        R[b, 0, 0] = 0.0
        for i in range(1, n + 1):
            for j in range(1, m + 1):
                if band > 0.0 and abs(i * m - j * n) > band * max(n, m):
                    continue
                r0, r1, r2 = R[b, i - 1, j - 1], R[b, i - 1, j], R[b, i, j - 1]
                rmin = min(r0, min(r1, r2))
                if rmin == np.inf:
                    continue
                s = (
                    math.exp((rmin - r0) / gamma)
                    + math.exp((rmin - r1) / gamma)
                    + math.exp((rmin - r2) / gamma)
                )
                R[b, i, j] = D[b, i - 1, j - 1] + rmin - gamma * math.log(s)
    return R


@numba.njit(cache=True)
def _ref_backward(D, R, nx, ny, gamma, band):  # -> E (B, N, M) = d sdtw / d D
    B, N, M = D.shape
    E_out = np.zeros((B, N, M))
    for b in range(B):
        n, m = nx[b], ny[b]
        if R[b, n, m] == np.inf:
            continue
        E = np.zeros((n + 2, m + 2))
        Rb = np.full((n + 2, m + 2), -np.inf)
        Db = np.zeros((n + 2, m + 2))
        for i in range(1, n + 1):
            for j in range(1, m + 1):
                Rb[i, j] = R[b, i, j] if R[b, i, j] < np.inf else -np.inf
                Db[i, j] = D[b, i - 1, j - 1]
        Rb[n + 1, m + 1] = R[b, n, m]
        E[n + 1, m + 1] = 1.0
        for i in range(n, 0, -1):
            for j in range(m, 0, -1):
                r = Rb[i, j]
                if r == -np.inf:
                    continue
                e = 0.0
                for di, dj in ((1, 0), (0, 1), (1, 1)):
                    if Rb[i + di, j + dj] > -np.inf:
                        e += E[i + di, j + dj] * math.exp(
                            (Rb[i + di, j + dj] - r - Db[i + di, j + dj]) / gamma
                        )
                E[i, j] = e
        for i in range(n):
            for j in range(m):
                E_out[b, i, j] = E[i + 1, j + 1]
    return E_out


def _new_kernel(D, nx, ny, gamma, band):
    B, N, M = D.shape
    W, LO, HI, OFF = sd._cpu_tables(B, N, M, store=True)
    v = sd._forward_cpu(D, nx, ny, gamma, band, W, LO, HI, OFF)
    G = np.zeros(D.shape)
    sd._backward_cpu(W, v, nx, ny, LO, HI, OFF, np.ones(B), G)
    Wv, LOv, HIv, OFFv = sd._cpu_tables(B, N, M, store=False)
    return v, G, sd._forward_cpu(D, nx, ny, gamma, band, Wv, LOv, HIv, OFFv)


def test_stored_weight_backward_and_value_only_mode_against_the_previous_kernel():
    rng = np.random.default_rng(6)
    for trial in range(240):
        B = 3
        N, M = (int(v) for v in rng.integers(1, 16, 2))
        D = rng.uniform(0, 2, (B, N, M))
        nx, ny = rng.integers(1, N + 1, B), rng.integers(1, M + 1, B)
        gamma = (1e-3, 0.1, 1.0, 10.0)[trial % 4]
        band = (0.0, 0.0, 1.0, 1.5, 0.3, 0.05)[trial % 6]  # 0.3 and 0.05 leave diagonals empty
        R = _ref_forward(D, nx, ny, gamma, band)
        ref_v, ref_g = R[np.arange(B), nx, ny], _ref_backward(D, R, nx, ny, gamma, band)
        v, g, v_only = _new_kernel(D, nx, ny, gamma, band)
        np.testing.assert_array_equal(np.isinf(v), np.isinf(ref_v))
        np.testing.assert_allclose(v[np.isfinite(v)], ref_v[np.isfinite(v)], rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(g, ref_g, rtol=0, atol=1e-10)
        np.testing.assert_array_equal(v_only, v)  # the value-only sweep is the same arithmetic


def test_inline_exp_and_log_match_libm():
    @numba.njit
    def both(a, s):
        e, lg = np.empty_like(a), np.empty_like(s)
        for k in range(a.shape[0]):
            e[k] = sd._exp_neg(a[k])
            lg[k] = sd._log_1_3(s[k])
        return e, lg

    rng = np.random.default_rng(7)
    a = np.concatenate([[0.0, -1e-300, -49.999, -50.0, -60.0, -np.inf], -rng.uniform(0, 55, 20000)])
    s = np.concatenate([[1.0, 1.5, 1.5000001, 3.0], rng.uniform(1, 3, 20000)])
    e, lg = both(a, s)
    ref = np.where(a > -50, np.exp(a), 0.0)
    assert e[0] == 1.0 and e[4] == 0.0 and e[5] == 0.0
    np.testing.assert_allclose(e, ref, rtol=2e-15, atol=0)
    np.testing.assert_allclose(lg, np.log(s), rtol=2e-15, atol=1e-16)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_fused_squared_l2_path_equals_the_composed_one(dtype):
    rng = np.random.default_rng(8)
    x = torch.tensor(rng.normal(size=(4, 17, 6)), dtype=dtype, requires_grad=True)
    y = torch.tensor(rng.normal(size=(4, 11, 6)), dtype=dtype, requires_grad=True)
    y.data[0, 3] = x.data[0, 5]  # a cell whose cost rounds to <= 0: the clamp's gradient is exercised
    lx, ly = [17, 9, 4, 12], [11, 11, 2, 7]
    fused = soft_dtw(x, y, 0.5, lx, ly)
    (fused * torch.arange(1, 5, dtype=dtype)).sum().backward()
    gx, gy = x.grad.clone(), y.grad.clone()
    x.grad = y.grad = None
    composed = soft_dtw_from_cost(squared_l2(x, y), 0.5, lx, ly)
    (composed * torch.arange(1, 5, dtype=dtype)).sum().backward()
    tol = 1e-5 if dtype == torch.float32 else 1e-12
    assert fused.dtype == dtype
    torch.testing.assert_close(fused, composed, rtol=tol, atol=tol)
    torch.testing.assert_close(gx, x.grad, rtol=tol, atol=tol)
    torch.testing.assert_close(gy, y.grad, rtol=tol, atol=tol)
    d, neg = sd._squared_l2_inplace(x, y)
    assert torch.equal(d, squared_l2(x, y))  # bit for bit


def test_no_grad_calls_take_the_value_only_path_and_agree():
    rng = np.random.default_rng(9)
    x = torch.tensor(rng.normal(size=(3, 20, 4)), requires_grad=True)
    y = torch.tensor(rng.normal(size=(3, 15, 4)))
    with_grad = soft_dtw(x, y, 0.8)
    assert with_grad.grad_fn is not None
    with torch.no_grad():
        no_grad = soft_dtw(x, y, 0.8)
    detached = soft_dtw(x.detach(), y, 0.8)
    assert no_grad.grad_fn is None and detached.grad_fn is None
    assert torch.equal(no_grad, with_grad.detach()) and torch.equal(detached, no_grad)


def test_results_do_not_depend_on_the_number_of_threads():
    rng = np.random.default_rng(10)
    x = torch.tensor(rng.normal(size=(6, 40, 5)), dtype=torch.float32, requires_grad=True)
    y = torch.tensor(rng.normal(size=(6, 33, 5)), dtype=torch.float32)
    before = numba.get_num_threads()
    out = []
    try:
        for k in sorted({1, before}):
            numba.set_num_threads(k)
            x.grad = None
            v = soft_dtw(x, y, 0.4, band=1.5)
            v.sum().backward()
            out.append((v.detach().clone(), x.grad.clone()))
    finally:
        numba.set_num_threads(before)
    for v, g in out[1:]:
        assert torch.equal(v, out[0][0]) and torch.equal(g, out[0][1])
