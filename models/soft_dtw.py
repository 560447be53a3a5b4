"""Soft-DTW (Cuturi & Blondel 2017): batched, variable lengths, Sakoe-Chiba band, analytic backward.

    from models.soft_dtw import soft_dtw, soft_dtw_divergence, dtw_path
    loss = soft_dtw(x, y, gamma=1.0)                       # x (B, N, d), y (B, M, d) -> (B,)
    loss = soft_dtw(x, y, x_lengths=lx, y_lengths=ly)      # padded batches; equal to unpadded pairs
    div = soft_dtw_divergence(x, y)                        # sdtw(x,y) - (sdtw(x,x) + sdtw(y,y)) / 2
    paths = dtw_path(cost)                                 # hard DTW alignment (gamma -> 0)

`soft_dtw_from_cost(D, ...)` takes any cost matrix (B, N, M); `soft_dtw` builds squared-L2 costs
(the paper code's choice; note that google-research uses 0.5 * squared L2). The dynamic programme
runs in float64 whatever the input dtype (accuracy costs nothing there), in a compiled numba kernel
parallel over the batch on the CPU and in a device-agnostic torch anti-diagonal sweep elsewhere
(CUDA). Gradients use the analytic backward recursion, never autograd through the loop.
Memory: one (B, N+2, M+2) float64 table of R kept for the backward (what the DP needs).

The band: cell (i, j) (1-based) is allowed when |i*m - j*n| <= band * max(n, m) for a pair of
lengths (n, m) -- a Sakoe-Chiba band of half-width `band` around the diagonal joining (1, 1) to
(n, m), so it stays finite when lengths differ (band >= 1 always admits a path).
Numerics: soft-min with max-subtraction; backward exponents are <= 0 by construction, so no
overflow at small gamma (tested at 1e-3).
"""

from __future__ import annotations

import math

import numba
import numpy as np
import torch

_INF = np.inf


# ---------------------------------------------------------------------------------------------
# CPU kernels (numba, float64, parallel over the batch)
# ---------------------------------------------------------------------------------------------
@numba.njit(cache=True, inline="always")
def _in_band(i, j, n, m, band):
    return band <= 0.0 or abs(i * m - j * n) <= band * max(n, m)


@numba.njit(parallel=True, cache=True)
def _forward_cpu(D, nx, ny, gamma, band):  # D (B, N, M) -> R (B, N+2, M+2)
    B, N, M = D.shape
    R = np.full((B, N + 2, M + 2), _INF)
    for b in numba.prange(B):
        n, m = nx[b], ny[b]
        R[b, 0, 0] = 0.0
        for i in range(1, n + 1):
            for j in range(1, m + 1):
                if not _in_band(i, j, n, m, band):
                    continue
                r0, r1, r2 = R[b, i - 1, j - 1], R[b, i - 1, j], R[b, i, j - 1]
                rmin = min(r0, min(r1, r2))
                if rmin == _INF:
                    continue
                s = math.exp((rmin - r0) / gamma) + math.exp((rmin - r1) / gamma) + math.exp((rmin - r2) / gamma)
                R[b, i, j] = D[b, i - 1, j - 1] + rmin - gamma * math.log(s)
    return R


@numba.njit(parallel=True, cache=True)
def _backward_cpu(D, R, nx, ny, gamma, band):  # -> E (B, N, M) = d sdtw / d D
    B, N, M = D.shape
    E_out = np.zeros((B, N, M))
    for b in numba.prange(B):
        n, m = nx[b], ny[b]
        E = np.zeros((n + 2, m + 2))
        Rb = np.full((n + 2, m + 2), -_INF)
        Db = np.zeros((n + 2, m + 2))
        for i in range(1, n + 1):
            for j in range(1, m + 1):
                r = R[b, i, j]
                Rb[i, j] = r if r < _INF else -_INF
                Db[i, j] = D[b, i - 1, j - 1]
        Rb[n + 1, m + 1] = R[b, n, m]
        E[n + 1, m + 1] = 1.0
        for i in range(n, 0, -1):
            for j in range(m, 0, -1):
                r = Rb[i, j]
                if r == -_INF:
                    continue
                e = 0.0
                if Rb[i + 1, j] > -_INF:
                    e += E[i + 1, j] * math.exp((Rb[i + 1, j] - r - Db[i + 1, j]) / gamma)
                if Rb[i, j + 1] > -_INF:
                    e += E[i, j + 1] * math.exp((Rb[i, j + 1] - r - Db[i, j + 1]) / gamma)
                if Rb[i + 1, j + 1] > -_INF:
                    e += E[i + 1, j + 1] * math.exp((Rb[i + 1, j + 1] - r - Db[i + 1, j + 1]) / gamma)
                E[i, j] = e
        for i in range(n):
            for j in range(m):
                E_out[b, i, j] = E[i + 1, j + 1]
    return E_out


@numba.njit(cache=True)
def _hard_path(D, n, m, band):  # one pair: DTW cost and the optimal path (k, 2), 0-based
    R = np.full((n + 1, m + 1), _INF)
    R[0, 0] = 0.0
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            if _in_band(i, j, n, m, band):
                R[i, j] = D[i - 1, j - 1] + min(R[i - 1, j - 1], min(R[i - 1, j], R[i, j - 1]))
    path = np.empty((n + m, 2), np.int64)
    k, i, j = 0, n, m
    while i > 0 and j > 0:
        path[k, 0], path[k, 1] = i - 1, j - 1
        k += 1
        a, b_, c = R[i - 1, j - 1], R[i - 1, j], R[i, j - 1]
        if a <= b_ and a <= c:
            i, j = i - 1, j - 1
        elif b_ <= c:
            i -= 1
        else:
            j -= 1
    return R[n, m], path[:k][::-1].copy()


# ---------------------------------------------------------------------------------------------
# Device-agnostic torch kernels (anti-diagonal sweeps), used for non-CPU tensors
# ---------------------------------------------------------------------------------------------
def band_mask(nx: torch.Tensor, ny: torch.Tensor, N: int, M: int, band: float) -> torch.Tensor:
    """(B, N, M) bool: cells inside each pair's lengths and band."""
    i = torch.arange(1, N + 1, device=nx.device).view(1, N, 1)
    j = torch.arange(1, M + 1, device=nx.device).view(1, 1, M)
    n, m = nx.view(-1, 1, 1), ny.view(-1, 1, 1)
    mask = (i <= n) & (j <= m)
    if band > 0:
        mask &= (i * m - j * n).abs() <= band * torch.maximum(n, m)
    return mask


def _diagonals(N: int, M: int, device):
    """Cell indices (1-based) of each anti-diagonal i + j = d, d = 2..N+M."""
    out = []
    for d in range(2, N + M + 1):
        i = torch.arange(max(1, d - M), min(N, d - 1) + 1, device=device)
        out.append((i, d - i))
    return out


def _forward_torch(D, nx, ny, gamma, band):
    B, N, M = D.shape
    Dm = torch.where(band_mask(nx, ny, N, M, band), D, torch.full_like(D, math.inf))
    R = torch.full((B, N + 2, M + 2), math.inf, dtype=D.dtype, device=D.device)
    R[:, 0, 0] = 0.0
    for i, j in _diagonals(N, M, D.device):
        prev = torch.stack([R[:, i - 1, j - 1], R[:, i - 1, j], R[:, i, j - 1]])  # (3, B, k)
        rmin = prev.min(0).values
        finite = torch.isfinite(rmin)
        safe = torch.where(finite, rmin, torch.zeros_like(rmin))
        soft = safe - gamma * torch.log(torch.exp((safe - prev) / gamma).sum(0))
        R[:, i, j] = torch.where(finite, Dm[:, i - 1, j - 1] + soft, rmin)
    return R


def _backward_torch(D, R, nx, ny, gamma, band):
    B, N, M = D.shape
    valid = torch.zeros((B, N + 2, M + 2), dtype=torch.bool, device=D.device)
    valid[:, 1 : N + 1, 1 : M + 1] = band_mask(nx, ny, N, M, band) & torch.isfinite(R[:, 1 : N + 1, 1 : M + 1])
    bidx = torch.arange(B, device=D.device)
    Rb = torch.where(valid, R, torch.full_like(R, -math.inf))
    Rb[bidx, nx + 1, ny + 1] = R[bidx, nx, ny]
    Db = torch.zeros_like(R)
    Db[:, 1 : N + 1, 1 : M + 1] = torch.where(valid[:, 1 : N + 1, 1 : M + 1], D, torch.zeros_like(D))
    E = torch.zeros_like(R)
    E[bidx, nx + 1, ny + 1] = 1.0
    for i, j in reversed(_diagonals(N, M, D.device)):
        r = Rb[:, i, j]
        ok = valid[:, i, j]
        r_safe = torch.where(ok, r, torch.zeros_like(r))
        e = torch.zeros_like(r)
        for di, dj in ((1, 0), (0, 1), (1, 1)):
            nb = Rb[:, i + di, j + dj]
            term = torch.exp(torch.clamp((nb - r_safe - Db[:, i + di, j + dj]) / gamma, max=0.0))
            e = e + torch.where(nb > -math.inf, E[:, i + di, j + dj] * term, torch.zeros_like(e))
        E[:, i, j] = torch.where(ok, e, E[:, i, j])  # keeps the terminal 1 at (n+1, m+1) of short pairs
    return torch.where(valid[:, 1 : N + 1, 1 : M + 1], E[:, 1 : N + 1, 1 : M + 1], torch.zeros_like(D))


# ---------------------------------------------------------------------------------------------
# Autograd function and public API
# ---------------------------------------------------------------------------------------------
class _SoftDTW(torch.autograd.Function):
    @staticmethod
    def forward(ctx, D, nx, ny, gamma, band, backend):  # D (B, N, M) -> (B,)
        D64 = D.detach().to(torch.float64)
        ctx.numba = backend == "numba" or (backend == "auto" and D.device.type == "cpu")
        if ctx.numba:
            nxn, nyn = nx.cpu().numpy().astype(np.int64), ny.cpu().numpy().astype(np.int64)
            R = torch.from_numpy(_forward_cpu(D64.numpy(), nxn, nyn, float(gamma), float(band)))
        else:
            R = _forward_torch(D64, nx, ny, float(gamma), float(band))
        bidx = torch.arange(D.shape[0], device=R.device)
        ctx.save_for_backward(D64, R, nx, ny)
        ctx.gamma, ctx.band = float(gamma), float(band)
        return R[bidx, nx.to(R.device), ny.to(R.device)].to(D.dtype)

    @staticmethod
    def backward(ctx, grad):  # grad (B,) -> dD (B, N, M)
        D64, R, nx, ny = ctx.saved_tensors
        if ctx.numba:
            E = torch.from_numpy(_backward_cpu(D64.numpy(), R.numpy(), nx.cpu().numpy().astype(np.int64),
                                               ny.cpu().numpy().astype(np.int64), ctx.gamma, ctx.band))
        else:
            E = _backward_torch(D64, R, nx, ny, ctx.gamma, ctx.band)
        return (grad.to(torch.float64).view(-1, 1, 1) * E.to(grad.device)).to(grad.dtype), None, None, None, None, None


def _lengths(lengths, B: int, full: int, device) -> torch.Tensor:
    if lengths is None:
        return torch.full((B,), full, dtype=torch.long, device=device)
    lengths = torch.as_tensor(lengths, dtype=torch.long, device=device)
    if lengths.shape != (B,) or (lengths < 1).any() or (lengths > full).any():
        raise ValueError(f"lengths must be (B,) = ({B},) integers in 1..{full}, got {lengths.tolist()}")
    return lengths


def soft_dtw_from_cost(D: torch.Tensor, gamma: float = 1.0, x_lengths=None, y_lengths=None,
                       band: float = 0.0, backend: str = "auto") -> torch.Tensor:
    """Soft-DTW values (B,) of cost matrices D (B, N, M); differentiable in D.

    Pairs shorter than the padding use only D[b, :x_lengths[b], :y_lengths[b]]; `band` > 0
    restricts alignments to the Sakoe-Chiba band described in the module docstring.
    `backend`: "auto" (numba on CPU tensors, torch elsewhere), "numba" (CPU only) or "torch".
    """
    if backend not in ("auto", "numba", "torch"):
        raise ValueError(f"backend must be auto, numba or torch, not {backend!r}")
    if backend == "numba" and D.device.type != "cpu":
        raise ValueError("the numba backend needs CPU tensors")
    if D.dim() != 3:
        raise ValueError(f"cost must be (B, N, M), got {tuple(D.shape)}")
    if gamma <= 0:
        raise ValueError(f"gamma must be > 0 (use dtw_path for gamma -> 0), got {gamma}")
    B, N, M = D.shape
    nx, ny = _lengths(x_lengths, B, N, D.device), _lengths(y_lengths, B, M, D.device)
    return _SoftDTW.apply(D, nx, ny, gamma, band, backend)


def squared_l2(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """Pairwise squared Euclidean costs: x (B, N, d), y (B, M, d) -> (B, N, M), >= 0."""
    d = (x * x).sum(-1, keepdim=True) + (y * y).sum(-1).unsqueeze(1) - 2.0 * torch.bmm(x, y.transpose(1, 2))
    return d.clamp_min(0.0)


def soft_dtw(x: torch.Tensor, y: torch.Tensor, gamma: float = 1.0, x_lengths=None, y_lengths=None,
             band: float = 0.0, backend: str = "auto") -> torch.Tensor:
    """Soft-DTW (B,) between sequences x (B, N, d) and y (B, M, d) under squared-L2 cost."""
    if x.dim() == 2:
        x, y = x.unsqueeze(0), y.unsqueeze(0)
    return soft_dtw_from_cost(squared_l2(x, y), gamma, x_lengths, y_lengths, band, backend)


def soft_dtw_divergence(x: torch.Tensor, y: torch.Tensor, gamma: float = 1.0, x_lengths=None, y_lengths=None,
                        band: float = 0.0) -> torch.Tensor:
    """sdtw(x, y) - (sdtw(x, x) + sdtw(y, y)) / 2, (B,): zero for x == y, differentiable."""
    xy = soft_dtw(x, y, gamma, x_lengths, y_lengths, band)
    xx = soft_dtw(x, x, gamma, x_lengths, x_lengths, band)
    yy = soft_dtw(y, y, gamma, y_lengths, y_lengths, band)
    return xy - 0.5 * (xx + yy)


def dtw_path(D: torch.Tensor | np.ndarray, x_lengths=None, y_lengths=None, band: float = 0.0):
    """Hard DTW (gamma -> 0): per pair, (cost, path) with path an (L, 2) array of 0-based (i, j)
    from (0, 0) to (n-1, m-1). Accepts one (N, M) matrix or a batch (B, N, M)."""
    D = D.detach().cpu().numpy() if isinstance(D, torch.Tensor) else np.asarray(D)
    single = D.ndim == 2
    D = np.asarray(D[None] if single else D, dtype=np.float64)
    B, N, M = D.shape
    nx = np.full(B, N) if x_lengths is None else np.asarray(x_lengths)
    ny = np.full(B, M) if y_lengths is None else np.asarray(y_lengths)
    out = [_hard_path(np.ascontiguousarray(D[b]), int(nx[b]), int(ny[b]), float(band)) for b in range(B)]
    return out[0] if single else out
