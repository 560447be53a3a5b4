"""Exact dynamic programmes that cut a sequence into ordered events: a monotone Viterbi that reads
boundaries from event prototypes, and the least-squares K-segment partition (change points).

Given K ordered event prototypes and a cost C[t, k] of frame t under prototype k (e.g. squared
distance), `monotone_segmentation` assigns every frame to exactly one event so that the events come
in order, each takes at least one frame, and the total cost is least. Each frame pays exactly one
cost, so a term common to every prototype (such as ||x_t||^2 of a squared distance) cannot move a
boundary: the readout depends on which prototype a frame is closer to, not on how large the
prototypes are (unlike a DTW path between decoded and input frames, which is pulled to the diagonal
when the decoded frames are faint).
"""

from __future__ import annotations

import numpy as np


def monotone_segmentation(cost: np.ndarray) -> list[int]:
    """cost (T, K) -> the K exclusive end frames (strictly increasing, the last == T) of the least-cost
    ordered assignment of frames to events (events in order, each >= 1 frame). K > T: the first
    T events one frame each (every frame its own event)."""
    C = np.asarray(cost, dtype=np.float64)
    T, K = C.shape
    if T < 1 or K < 1:
        raise ValueError(f"cost must be (T >= 1, K >= 1), got {C.shape}")
    K = min(K, T)
    C = C[:, :K]
    D = np.full((T, K), np.inf)  # D[t, k]: frames 0..t, frame t in event k
    stay = np.zeros((T, K), dtype=bool)  # frame t-1 was in event k too
    D[0, 0] = C[0, 0]
    for t in range(1, T):
        prev_stay = D[t - 1]
        prev_move = np.concatenate([[np.inf], D[t - 1, :-1]])
        stay[t] = prev_stay <= prev_move  # ties: the event goes on
        D[t] = C[t] + np.minimum(prev_stay, prev_move)
    ends, k = [], K - 1
    for t in range(T - 1, 0, -1):
        if not stay[t, k]:
            ends.append(t)  # frame t starts event k: event k - 1 ends at t (exclusive)
            k -= 1
    return sorted(ends) + [T]


def adapted_segmentation(x: np.ndarray, P0: np.ndarray, prior: float | None, iters: int = 10):
    """x (T, D) frames, P0 (K, D) ordered templates -> (ends, P (K, D) the templates it ended with):
    monotone_segmentation under squared distance, then (unless `prior` is None) the templates are
    re-estimated from the frames assigned to them, each shrunk to its starting template as if it had
    `prior` frames of its own (a MAP estimate), and the frames re-assigned, until nothing moves or
    `iters` rounds. The starting templates decide which local optimum a video reaches; the video's
    own frames say where exactly its events are."""
    x, P0 = np.asarray(x, np.float64), np.asarray(P0, np.float64)
    P = P0
    ends = monotone_segmentation(((x[:, None, :] - P[None]) ** 2).sum(-1))
    for _ in range(iters if prior is not None else 0):
        e = np.concatenate([[0], ends])
        sums = np.stack([x[a:b].sum(0) for a, b in zip(e[:-1], e[1:], strict=True)])  # (K', D)
        P = P0.copy()
        n = np.diff(e)[:, None]
        P[: len(n)] = (prior * P0[: len(n)] + sums) / (prior + n)
        new = monotone_segmentation(((x[:, None, :] - P[None]) ** 2).sum(-1))
        if new == ends:
            break
        ends = new
    return ends, P


def finish_ends(ends, T: int) -> list[int]:
    """Sorted unique ends clipped to 1..T with the last == T."""
    if T < 1:
        raise ValueError("a video needs at least one frame")
    e = sorted({int(x) for x in ends if 0 < int(x) < T})
    return e + [T]


def guided_change_point_ends(x: np.ndarray, cost: np.ndarray, weight: float) -> list[int]:
    """The K contiguous segments of x (T, D) (K = cost.shape[1], events in order, each >= 1 frame)
    that minimise the within-segment squared error of x plus `weight` times each frame's cost
    C[t, k] under the event k it falls in (exact dynamic programme, O(K T^2)). weight 0: the
    least-squares change point; large: the monotone assignment under C."""
    x, C = np.asarray(x, np.float64), np.asarray(cost, np.float64)
    T, K = len(x), min(C.shape[1], len(x))
    c1 = np.concatenate([np.zeros((1, x.shape[1])), np.cumsum(x, 0)])  # (T + 1, D)
    c2 = np.concatenate([[0.0], np.cumsum((x**2).sum(1))])  # (T + 1,)
    cc = np.concatenate([np.zeros((1, C.shape[1])), np.cumsum(C, 0)])  # (T + 1, K)
    i, j = np.arange(T + 1)[:, None], np.arange(T + 1)[None, :]  # segment [i, j)
    n = np.maximum(j - i, 1)
    sse = c2[None, :] - c2[:, None] - ((c1[None, :, :] - c1[:, None, :]) ** 2).sum(-1) / n  # (T+1, T+1)
    sse = np.where(j > i, sse, np.inf)
    best = np.full(T + 1, np.inf)
    best[0] = 0.0
    back = np.zeros((K + 1, T + 1), dtype=int)
    for m in range(1, K + 1):
        total = best[:, None] + sse + weight * (cc[None, :, m - 1] - cc[:, None, m - 1])  # (starts, ends)
        back[m] = np.argmin(total, 0)
        best = total[back[m], np.arange(T + 1)]
    ends, t = [], T
    for m in range(K, 0, -1):
        ends.append(t)
        t = back[m, t]
    return finish_ends(ends[::-1], T)


def change_point_ends(x: np.ndarray, k: int, min_len: int = 1) -> list[int]:
    """Optimal partition of x (T, D) into k contiguous segments minimising the total within-segment
    squared error (exact dynamic programme, O(k T^2)); returns the exclusive ends, the last == T.
    Fewer segments when T < k * min_len."""
    return change_point_ends_all(x, [k], min_len)[k]


def change_point_ends_all(x: np.ndarray, ks, min_len: int = 1) -> dict[int, list[int]]:
    """{k: change_point_ends(x, k, min_len)} for every k in ks, from one dynamic programme."""
    T = len(x)
    want = {int(k): max(1, min(int(k), T // max(min_len, 1))) for k in ks}
    k = max(want.values())
    x = x.astype(np.float64)
    c1 = np.concatenate([np.zeros((1, x.shape[1])), np.cumsum(x, 0)])  # (T + 1, D)
    c2 = np.concatenate([[0.0], np.cumsum((x**2).sum(1))])  # (T + 1,)
    i, j = np.arange(T + 1)[:, None], np.arange(T + 1)[None, :]  # segment [i, j)
    n = np.maximum(j - i, 1)
    sse = c2[None, :] - c2[:, None] - ((c1[None, :, :] - c1[:, None, :]) ** 2).sum(-1) / n  # (T+1, T+1)
    sse = np.where(j - i >= min_len, sse, np.inf)
    cost = np.full((k + 1, T + 1), np.inf)  # cost[m, t]: the first t frames in m segments
    back = np.zeros((k + 1, T + 1), dtype=int)
    cost[0, 0] = 0.0
    for m in range(1, k + 1):
        total = cost[m - 1][:, None] + sse  # (T+1 starts, T+1 ends)
        back[m] = np.argmin(total, 0)
        cost[m] = total[back[m], np.arange(T + 1)]
    out = {}
    for asked, m_top in want.items():
        ends, t = [], T
        for m in range(m_top, 0, -1):
            ends.append(t)
            t = back[m, t]
        out[asked] = finish_ends(ends[::-1], T)
    return out
