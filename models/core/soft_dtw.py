"""Soft-DTW (Cuturi & Blondel 2017): batched, variable lengths, Sakoe-Chiba band, analytic backward.

    from models.core.soft_dtw import soft_dtw, soft_dtw_divergence, dtw_path
    loss = soft_dtw(x, y, gamma=1.0)                       # x (B, N, d), y (B, M, d) -> (B,)
    loss = soft_dtw(x, y, x_lengths=lx, y_lengths=ly)      # padded batches; equal to unpadded pairs
    div = soft_dtw_divergence(x, y)                        # sdtw(x,y) - (sdtw(x,x) + sdtw(y,y)) / 2
    paths = dtw_path(cost)                                 # hard DTW alignment (gamma -> 0)

`soft_dtw_from_cost(D, ...)` takes any cost matrix (B, N, M); `soft_dtw` builds squared-L2 costs
(the paper code's choice; note that google-research uses 0.5 * squared L2) with one batched GEMM.
The dynamic programme runs in float64 whatever the input dtype. Gradients use the analytic
backward recursion, never autograd through the loop.

CPU kernel (numba, parallel over the batch): each pair is swept by anti-diagonals, whose cells are
independent, so the inner loop is vectorised (SIMD within a pair). The soft-min of three uses two
exps and one log (the minimum's term is exp(0) = 1), both inline polynomials accurate to ~1e-15
relative, and the forward stores each cell's soft-min weights, so the backward is multiply-adds
only (no exp; google-research's `sdtw_div` does the same). Calls that need no gradient (no input
requires grad, or grad mode off) run a value-only sweep that keeps three diagonals: O(N) memory
per pair, no table. Memory with gradients: two float64 weights per cell, (B, 2, N*M + N + 6).
Results do not depend on the number of threads (each pair is computed by one thread, in a fixed
order). Elsewhere (CUDA) a device-agnostic torch anti-diagonal sweep stores R and recomputes the
weights in its backward.

The band: cell (i, j) (1-based) is allowed when |i*m - j*n| <= band * max(n, m) for a pair of
lengths (n, m) -- a Sakoe-Chiba band of half-width `band` around the diagonal joining (1, 1) to
(n, m), so it stays finite when lengths differ (band >= 1 always admits a path).
Numerics: soft-min with max-subtraction; every exponent is <= 0 by construction, so no overflow at
small gamma (tested at 1e-3); terms below exp(-50) < 2e-22 are dropped.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import torch
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

_INF = np.inf
_LN2 = math.log(2.0)
_FM = {"contract"}  # fused multiply-adds allowed, no reassociation: lanes compute what scalars would
_PAD = 2  # zeroed weight slots before each pair's table


@intrinsic
def _f64_from_bits(typingctx, x):
    """The float64 whose IEEE-754 bits are the int64 x (an LLVM bitcast: free, vectorisable)."""

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return types.float64(types.int64), codegen


_LOG2E = 1.4426950408889634
_LN2_HI = 6.93145751953125e-1  # ln 2 split so that k * _LN2_HI is exact for |k| < 2**10
_LN2_LO = 1.42860682030941723212e-6


@numba.njit(inline="always", fastmath=_FM, error_model="numpy")
def _exp_neg(a):
    """exp(a) for a <= 0 (relative error < 1e-15), 0 below -50 (exp(-50) < 2e-22): 2^k exp(r),
    |r| <= ln2 / 2, Taylor to degree 12 evaluated by Estrin's scheme (short dependency chains)."""
    ok = a > -50.0
    x = a if ok else 0.0
    kf = math.floor(x * _LOG2E + 0.5)
    r = (x - kf * _LN2_HI) - kf * _LN2_LO
    r2 = r * r
    r4 = r2 * r2
    r8 = r4 * r4
    s0 = (1.0 + r) + r2 * (0.5 + r * 0.16666666666666666)
    s1 = (0.041666666666666664 + r * 0.008333333333333333) + r2 * (
        0.001388888888888889 + r * 0.0001984126984126984
    )
    s2 = (2.48015873015873e-05 + r * 2.7557319223985893e-06) + r2 * (
        2.755731922398589e-07 + r * 2.505210838544172e-08
    )
    p = (s0 + r4 * s1) + r8 * (s2 + r4 * 2.08767569878681e-09)
    return p * _f64_from_bits((np.int64(kf) + 1023) << 52) if ok else 0.0


@numba.njit(inline="always", fastmath=_FM, error_model="numpy")
def _log_1_3(s):
    """log(s) for s in [1, 3] (the soft-min sum): 2 atanh(t), t = (u-1)/(u+1), u = s or s/2,
    |t| <= 0.2, the series to t^23 by Estrin's scheme (relative error < 1e-15)."""
    big = s > 1.5
    u = s * 0.5 if big else s
    t = (u - 1.0) / (u + 1.0)
    z = t * t
    z2 = z * z
    z4 = z2 * z2
    z8 = z4 * z4
    b0 = (1.0 + z * (1.0 / 3.0)) + z2 * (1.0 / 5.0 + z * (1.0 / 7.0))
    b1 = (1.0 / 9.0 + z * (1.0 / 11.0)) + z2 * (1.0 / 13.0 + z * (1.0 / 15.0))
    b2 = (1.0 / 17.0 + z * (1.0 / 19.0)) + z2 * (1.0 / 21.0 + z * (1.0 / 23.0))
    r = 2.0 * t * ((b0 + z4 * b1) + z8 * b2)
    return r + _LN2 if big else r


@numba.njit(inline="always")
def _in_band(i, j, n, m, band):
    return band <= 0.0 or abs(i * m - j * n) <= band * max(n, m)


@numba.njit(cache=True)
def _ranges(n, m, band, lo, hi):
    """lo[d]..hi[d]: the rows i of anti-diagonal d = i + j (1-based cells) inside the lengths and
    the band. A narrow band can leave a diagonal empty (lo > hi): diagonal steps jump over it."""
    c = band * max(n, m)
    for d in range(2, n + m + 1):
        a = max(1, d - m)
        b = min(n, d - 1)
        if band > 0.0:
            a = max(a, int(math.floor((d * n - c) / (n + m))) - 1)
            b = min(b, int(math.ceil((d * n + c) / (n + m))) + 1)
            while a <= b and not _in_band(a, d - a, n, m, band):
                a += 1
            while b >= a and not _in_band(b, d - b, n, m, band):
                b -= 1
        lo[d] = a
        hi[d] = b


@numba.njit(cache=True, fastmath=_FM, error_model="numpy")
def _forward_cells(r_dd, r_d, cur, dd, L, inv_g, gamma, w1, w2, store):
    """L cells of one anti-diagonal, vectorised: r_dd[k] = R(i-1, j-1), r_d[k] = R(i-1, j) and
    r_d[k+1] = R(i, j-1) give cur[k+1] = R(i, j), with dd[k] = D(i, j); when `store`, w1[k] and
    w2[k] get the soft-min weights of (i-1, j) and (i, j-1). The minimum's term is exp(0) = 1,
    so two exps and one log per cell."""
    for k in range(L):
        r0 = r_dd[k]
        r1 = r_d[k]
        r2 = r_d[k + 1]
        m01 = r0 if r0 < r1 else r1
        rmin = m01 if m01 < r2 else r2
        ok = rmin < _INF
        rs = rmin if ok else 0.0
        c2 = r2 <= m01  # r2 is the minimum: the others are r0, r1
        c1 = r1 <= r0  # else r1 is (others r0, r2), else r0 (others r1, r2)
        u = r0 if (c2 or c1) else r1
        v = r1 if c2 else r2
        eu = _exp_neg((rs - u) * inv_g)
        ev = _exp_neg((rs - v) * inv_g)
        s = 1.0 + eu + ev  # in [1, 3]
        cur[k + 1] = (dd[k] + rs - gamma * _log_1_3(s)) if ok else _INF
        if store:
            inv_s = (1.0 / s) if ok else 0.0
            w1[k] = (ev if c2 else (1.0 if c1 else eu)) * inv_s
            w2[k] = (1.0 if c2 else ev) * inv_s


@numba.njit(cache=True, fastmath=_FM, error_model="numpy")
def _backward_cells(e_up, w_up, e_left, w_left, e_diag, w1_diag, w2_diag, cur, L):
    """L cells of one anti-diagonal: E(i, j) = sum over the three successors of E(succ) times the
    weight succ gave (i, j) in the forward (the diagonal one is 1 - the other two)."""
    for k in range(L):
        cur[k] = (
            e_up[k + 1] * w_up[k + 1] + e_left[k] * w_left[k] + e_diag[k] * (1.0 - w1_diag[k] - w2_diag[k])
        )


@numba.njit(parallel=True, cache=True, error_model="numpy")
def _forward_cpu(D, nx, ny, gamma, band, W, LO, HI, OFF):
    """Soft-DTW values (B,) of D (B, N, M). With W (B, 2, P) non-empty, also stores each cell's
    soft-min weights for (i-1, j) and (i, j-1) by anti-diagonal (OFF[b, d] + i indexes row i of
    diagonal d), with LO/HI the diagonals' rows; with W empty, keeps only three diagonals."""
    B = D.shape[0]
    out = np.empty(B)
    inv_g = 1.0 / gamma
    store = W.shape[2] > 0
    for b in numba.prange(B):
        n, m = nx[b], ny[b]
        lo, hi, off = LO[b], HI[b], OFF[b]
        _ranges(n, m, band, lo, hi)
        p2 = np.full(n + 2, _INF)  # R on diagonal d-2, by row i
        p1 = np.full(n + 2, _INF)  # d-1
        cur = np.full(n + 2, _INF)  # d
        p2[0] = 0.0
        dd = np.empty(n + 1)
        Db = D[b]
        o = _PAD
        wb = W[b] if store else W[0]
        if store:
            wb[:, :_PAD] = 0.0
        for d in range(2, n + m + 1):
            a, z = lo[d], hi[d]
            off[d] = o - a
            if a > z:
                cur[:] = _INF
            else:
                L = z - a + 1
                for k in range(L):  # gather the diagonal of D (strided) into a contiguous row
                    dd[k] = Db[a + k - 1, d - a - k - 1]
                if store:
                    _forward_cells(
                        p2[a - 1 :],
                        p1[a - 1 :],
                        cur[a - 1 :],
                        dd,
                        L,
                        inv_g,
                        gamma,
                        wb[0, o:],
                        wb[1, o:],
                        True,
                    )
                else:
                    _forward_cells(p2[a - 1 :], p1[a - 1 :], cur[a - 1 :], dd, L, inv_g, gamma, dd, dd, False)
                cur[a - 1] = _INF  # the rows next to the diagonal, read by the next two
                cur[z + 1] = _INF
                o += L
            p2, p1, cur = p1, cur, p2
        if store:
            wb[:, o : o + n + 2 * _PAD] = 0.0  # reads of absent neighbours land in a zeroed tail
            off[n + m + 1] = o - n - 1
        out[b] = p1[n]
    return out


@numba.njit(parallel=True, cache=True, error_model="numpy")
def _backward_cpu(W, vals, nx, ny, LO, HI, OFF, g, G):
    """G (B, N, M) <- g[b] * d sdtw_b / d D(b) from the stored weights (no exp); G starts zeroed."""
    B = G.shape[0]
    for b in numba.prange(B):
        n, m = nx[b], ny[b]
        if vals[b] == _INF:
            continue  # no alignment path: the gradient stays zero
        lo, hi, off = LO[b], HI[b], OFF[b]
        gb = g[b]
        w1, w2, Gb = W[b, 0], W[b, 1], G[b]
        e2b = np.zeros(n + 2)  # E on diagonal d+2, by row i
        e1b = np.zeros(n + 2)  # d+1
        cur = np.zeros(n + 2)  # d
        e1b[n] = 1.0  # diagonal n+m holds the end cell only
        Gb[n - 1, m - 1] = gb
        for d in range(n + m - 1, 1, -1):
            a, z = lo[d], hi[d]
            if a > z:
                cur[:] = 0.0
            else:
                L = z - a + 1
                o1, o2 = off[d + 1], off[d + 2]
                # successors of row i: (i+1, j) and (i, j+1) on d+1, (i+1, j+1) on d+2
                _backward_cells(
                    e1b[a:],
                    w1[o1 + a :],
                    e1b[a:],
                    w2[o1 + a :],
                    e2b[a + 1 :],
                    w1[o2 + a + 1 :],
                    w2[o2 + a + 1 :],
                    cur[a:],
                    L,
                )
                for k in range(L):  # scatter the diagonal into G (strided)
                    Gb[a + k - 1, d - a - k - 1] = cur[a + k] * gb
                cur[a - 1] = 0.0
                cur[z + 1] = 0.0
            e2b, e1b, cur = e1b, cur, e2b
    return G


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
    valid[:, 1 : N + 1, 1 : M + 1] = band_mask(nx, ny, N, M, band) & torch.isfinite(
        R[:, 1 : N + 1, 1 : M + 1]
    )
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
def _cpu_tables(B: int, N: int, M: int, store: bool):
    """Weight table (B, 2, P) -- (1, 2, 0) when nothing is stored -- and diagonal rows/offsets."""
    W = np.empty((B, 2, N * M + N + 3 * _PAD) if store else (1, 2, 0))
    LO = np.zeros((B, N + M + 2), np.int64)
    return W, LO, np.zeros_like(LO), np.zeros_like(LO)


def _numpy_cost(D: torch.Tensor) -> np.ndarray:
    D = D.detach()
    if D.dtype not in (torch.float32, torch.float64):
        D = D.to(torch.float64)
    return D.contiguous().numpy()


def _cpu_sweep(D, nx, ny, gamma, band, store: bool):
    """The forward on the CPU: values (B,) as float64 numpy, and what the backward needs (the
    weight table and the diagonals' rows/offsets; empty when not `store`)."""
    W, LO, HI, OFF = _cpu_tables(D.shape[0], D.shape[1], D.shape[2], store)
    nxn, nyn = nx.numpy(), ny.numpy()
    v = _forward_cpu(_numpy_cost(D), nxn, nyn, float(gamma), float(band), W, LO, HI, OFF)
    return v, (W, v, nxn, nyn, LO, HI, OFF)


def _cpu_grad(tables, grad: torch.Tensor, shape, dtype: torch.dtype) -> torch.Tensor:
    """grad (B,) times d sdtw / d D, (B, N, M) in `dtype`, from the forward's tables."""
    W, v, nxn, nyn, LO, HI, OFF = tables
    g = grad.detach().to(torch.float64).contiguous().numpy()
    G = np.zeros(tuple(shape), np.float32 if dtype == torch.float32 else np.float64)
    _backward_cpu(W, v, nxn, nyn, LO, HI, OFF, g, G)
    return torch.from_numpy(G).to(dtype)


def _cpu_value(D, nx, ny, gamma, band):  # -> (B,) in D's dtype, no table
    return torch.from_numpy(_cpu_sweep(D, nx, ny, gamma, band, store=False)[0]).to(D.dtype)


class _SoftDTWCPU(torch.autograd.Function):
    @staticmethod
    def forward(ctx, D, nx, ny, gamma, band):  # D (B, N, M) -> (B,)
        v, ctx.tables = _cpu_sweep(D, nx, ny, gamma, band, store=True)
        ctx.cost = (D.shape, D.dtype)
        return torch.from_numpy(v).to(D.dtype)

    @staticmethod
    def backward(ctx, grad):  # grad (B,) -> dD (B, N, M)
        return _cpu_grad(ctx.tables, grad, *ctx.cost), None, None, None, None


def _squared_l2_inplace(x: torch.Tensor, y: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
    """squared_l2(x, y) bit for bit, with one (B, N, M) temporary instead of three, and the mask of
    the cells its clamp at 0 zeroed (None when there are none): no autograd."""
    with torch.no_grad():
        d = (x * x).sum(-1, keepdim=True) + (y * y).sum(-1).unsqueeze(1)  # (B, N, M)
        xy = torch.bmm(x, y.transpose(1, 2))  # (B, N, M)
        d.sub_(xy.mul_(2.0))
        del xy
        neg = d < 0
        if not bool(neg.any()):
            neg = None
        return d.clamp_min_(0.0), neg


class _SoftDTWSquaredL2CPU(torch.autograd.Function):
    """soft_dtw_from_cost(squared_l2(x, y)) with the cost matrix freed after the forward: the
    backward needs only the stored weights, x and y (dx = 2 (x * rowsum(G) - G y), G = dsdtw/dD),
    each gradient built in one buffer."""

    @staticmethod
    def forward(ctx, x, y, nx, ny, gamma, band):  # x (B, N, d), y (B, M, d) -> (B,)
        D, ctx.neg = _squared_l2_inplace(x, y)
        v, ctx.tables = _cpu_sweep(D, nx, ny, gamma, band, store=True)
        del D
        ctx.save_for_backward(x, y)
        return torch.from_numpy(v).to(x.dtype)

    @staticmethod
    def backward(ctx, grad):  # grad (B,) -> dx (B, N, d), dy (B, M, d)
        x, y = ctx.saved_tensors
        G = _cpu_grad(ctx.tables, grad, (x.shape[0], x.shape[1], y.shape[1]), x.dtype)  # (B, N, M)
        if ctx.neg is not None:
            G.masked_fill_(ctx.neg, 0.0)  # the clamp's gradient
        dx = dy = None
        if ctx.needs_input_grad[0]:  # one (B, N, d) buffer
            dx = torch.bmm(G, y).mul_(-2.0).addcmul_(x, G.sum(2, keepdim=True), value=2.0)
        if ctx.needs_input_grad[1]:
            dy = torch.bmm(G.transpose(1, 2), x).mul_(-2.0).addcmul_(y, G.sum(1).unsqueeze(-1), value=2.0)
        return dx, dy, None, None, None, None


class _SoftDTWTorch(torch.autograd.Function):
    @staticmethod
    def forward(ctx, D, nx, ny, gamma, band):  # D (B, N, M) -> (B,)
        D64 = D.detach().to(torch.float64)
        R = _forward_torch(D64, nx, ny, float(gamma), float(band))
        bidx = torch.arange(D.shape[0], device=R.device)
        ctx.save_for_backward(D64, R, nx, ny)
        ctx.gamma, ctx.band = float(gamma), float(band)
        return R[bidx, nx, ny].to(D.dtype)

    @staticmethod
    def backward(ctx, grad):  # grad (B,) -> dD (B, N, M)
        D64, R, nx, ny = ctx.saved_tensors
        E = _backward_torch(D64, R, nx, ny, ctx.gamma, ctx.band)
        return (grad.to(torch.float64).view(-1, 1, 1) * E).to(grad.dtype), None, None, None, None


def _lengths(lengths, B: int, full: int, device) -> torch.Tensor:
    if lengths is None:
        return torch.full((B,), full, dtype=torch.long, device=device)
    lengths = torch.as_tensor(lengths, dtype=torch.long, device=device)
    if lengths.shape != (B,) or (lengths < 1).any() or (lengths > full).any():
        raise ValueError(f"lengths must be (B,) = ({B},) integers in 1..{full}, got {lengths.tolist()}")
    return lengths


def soft_dtw_from_cost(
    D: torch.Tensor,
    gamma: float = 1.0,
    x_lengths=None,
    y_lengths=None,
    band: float = 0.0,
    backend: str = "auto",
) -> torch.Tensor:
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
    if backend == "torch" or (backend == "auto" and D.device.type != "cpu"):
        nx, ny = _lengths(x_lengths, B, N, D.device), _lengths(y_lengths, B, M, D.device)
        return _SoftDTWTorch.apply(D, nx, ny, gamma, band)
    nx, ny = _lengths(x_lengths, B, N, "cpu"), _lengths(y_lengths, B, M, "cpu")
    if torch.is_grad_enabled() and D.requires_grad:
        return _SoftDTWCPU.apply(D, nx, ny, gamma, band)
    return _cpu_value(D, nx, ny, gamma, band)


def squared_l2(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """Pairwise squared Euclidean costs: x (B, N, d), y (B, M, d) -> (B, N, M), >= 0."""
    d = (x * x).sum(-1, keepdim=True) + (y * y).sum(-1).unsqueeze(1) - 2.0 * torch.bmm(x, y.transpose(1, 2))
    return d.clamp_min(0.0)


def soft_dtw(
    x: torch.Tensor,
    y: torch.Tensor,
    gamma: float = 1.0,
    x_lengths=None,
    y_lengths=None,
    band: float = 0.0,
    backend: str = "auto",
) -> torch.Tensor:
    """Soft-DTW (B,) between sequences x (B, N, d) and y (B, M, d) under squared-L2 cost."""
    if x.dim() == 2:
        x, y = x.unsqueeze(0), y.unsqueeze(0)
    cpu = backend == "numba" or (backend == "auto" and x.device.type == "cpu")
    if not cpu or x.dtype not in (torch.float32, torch.float64) or y.dtype != x.dtype:
        return soft_dtw_from_cost(squared_l2(x, y), gamma, x_lengths, y_lengths, band, backend)
    if x.dim() != 3 or y.dim() != 3 or x.shape[0] != y.shape[0] or x.shape[2] != y.shape[2]:
        raise ValueError(
            f"x (B, N, d) and y (B, M, d) must agree in B and d, got {tuple(x.shape)}, {tuple(y.shape)}"
        )
    if x.device.type != "cpu" or y.device.type != "cpu":
        raise ValueError("the numba backend needs CPU tensors")
    if gamma <= 0:
        raise ValueError(f"gamma must be > 0 (use dtw_path for gamma -> 0), got {gamma}")
    B, N, M = x.shape[0], x.shape[1], y.shape[1]
    nx, ny = _lengths(x_lengths, B, N, "cpu"), _lengths(y_lengths, B, M, "cpu")
    if torch.is_grad_enabled() and (x.requires_grad or y.requires_grad):
        return _SoftDTWSquaredL2CPU.apply(x, y, nx, ny, gamma, band)
    return _cpu_value(_squared_l2_inplace(x, y)[0], nx, ny, gamma, band)


def soft_dtw_divergence(
    x: torch.Tensor, y: torch.Tensor, gamma: float = 1.0, x_lengths=None, y_lengths=None, band: float = 0.0
) -> torch.Tensor:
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
