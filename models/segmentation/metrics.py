"""Temporal segmentation metrics: TW-IoU (SHERLock's eq. 5.12), MoF, boundary F1, segmental F1@tau
and the edit score.

A segmentation of one video is given by its event END times (seconds or frames), increasing;
every segment starts where the previous one ends and the first starts at 0 (x_0 = t_0 = 0).

TW-IoU (eq. 5.12). Predicted ends X = (x_1..x_M) and ground-truth ends T = (t_1..t_N) are
aligned by DTW with cost |x_j - t_i|; the path defines the warping W(x_j) = t_i (a predicted
segment may be warped onto several ground-truth segments and vice versa). For ground-truth segment
i with J_i = {j : W(x_j) = t_i}:
    IoU_i = sum_{j in J_i} max(0, min(t_i, x_j) - max(t_{i-1}, x_{j-1}))
            / (max_{j in J_i} max(t_i, x_j) - min_{j in J_i} min(t_{i-1}, x_{j-1}))
Choices the equation leaves open, made here: intersections are clipped at 0 (the public code's
`max(0, .)`); the per-segment ratios are AVERAGED over ground-truth segments (a sum would grow
with N), so TW-IoU lies in [0, 1] (tables print x100); boundaries are deduplicated (np.unique,
as the public code does) before the alignment; ties in the DTW path go diagonal first.
`tw_iou_public_code` is the variant of the public code (sumedh7/video2Skill `siam-cook-16.py`):
sum of intersections over sum of unions along the path, a union counted only for the first
predicted segment matched to each ground-truth segment. Tables report eq. 5.12 (`tw_iou`).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment


def _ends(ends) -> np.ndarray:
    e = np.unique(np.asarray(ends, dtype=np.float64))
    e = e[e > 0]
    if len(e) == 0:
        raise ValueError("a segmentation needs at least one end time > 0")
    return e


def dtw_alignment(x: np.ndarray, t: np.ndarray) -> list[tuple[int, int]]:
    """Hard-DTW path (0-based (j, i) pairs) between sequences x and t under |x_j - t_i|."""
    M, N = len(x), len(t)
    cost = np.abs(x[:, None] - t[None, :])
    R = np.full((M + 1, N + 1), np.inf)
    R[0, 0] = 0.0
    for j in range(1, M + 1):
        for i in range(1, N + 1):
            R[j, i] = cost[j - 1, i - 1] + min(R[j - 1, i - 1], R[j - 1, i], R[j, i - 1])
    path, j, i = [], M, N
    while j > 0 and i > 0:
        path.append((j - 1, i - 1))
        moves = [(R[j - 1, i - 1], -1, -1), (R[j - 1, i], -1, 0), (R[j, i - 1], 0, -1)]
        _, dj, di = min(moves, key=lambda m: m[0])  # stable: diagonal wins ties
        j, i = j + dj, i + di
    return path[::-1]


def tw_iou(pred_ends, gt_ends) -> float:
    """TW-IoU of eq. 5.12 (mean over ground-truth segments), in [0, 1]."""
    x, t = _ends(pred_ends), _ends(gt_ends)
    xs, ts = np.concatenate([[0.0], x]), np.concatenate([[0.0], t])
    matched: dict[int, list[int]] = {}
    for j, i in dtw_alignment(x, t):
        matched.setdefault(i, []).append(j)
    scores = []
    for i in range(len(t)):
        js = matched.get(i, [])
        t0, t1 = ts[i], ts[i + 1]
        inter = sum(max(0.0, min(t1, xs[j + 1]) - max(t0, xs[j])) for j in js)
        span = max(max(t1, xs[j + 1]) for j in js) - min(min(t0, xs[j]) for j in js)
        scores.append(inter / span if span > 0 else 0.0)
    return float(np.mean(scores))


def tw_iou_public_code(pred_ends, gt_ends) -> float:
    """The public code's TW-IoU: sum of intersections / sum of first-match unions along the path."""
    x, t = _ends(pred_ends), _ends(gt_ends)
    xs, ts = np.concatenate([[0.0], x]), np.concatenate([[0.0], t])
    inter = union = 0.0
    seen: set[int] = set()
    for j, i in dtw_alignment(x, t):
        x1, x2, y1, y2 = ts[i], ts[i + 1], xs[j], xs[j + 1]
        inter += max(0.0, min(x2, y2) - max(x1, y1))
        if i not in seen:
            union += max(x2, y2) - min(x1, y1)
            seen.add(i)
    return inter / union if union > 0 else 0.0


def labels_from_ends(ends, n_frames: int, duration: float | None = None) -> np.ndarray:
    """Per-frame segment index (n_frames,) for end times on a timeline of `duration` (default n_frames)."""
    e = _ends(ends)
    duration = duration if duration is not None else float(n_frames)
    t = (np.arange(n_frames) + 0.5) * duration / n_frames
    return np.minimum(np.searchsorted(e, t, side="right"), len(e) - 1)


def mean_over_frames(pred_labels: np.ndarray, gt_labels: np.ndarray) -> float:
    """MoF: frame accuracy after the best one-to-one matching of predicted to true segments (Hungarian)."""
    p, g = np.unique(pred_labels, return_inverse=True)[1], np.unique(gt_labels, return_inverse=True)[1]
    overlap = np.zeros((p.max() + 1, g.max() + 1))
    np.add.at(overlap, (p, g), 1)
    rows, cols = linear_sum_assignment(-overlap)
    return float(overlap[rows, cols].sum() / len(pred_labels))


def boundary_f1(pred_ends, gt_ends, tolerance: float) -> dict[str, float]:
    """Precision/recall/F1 of inner boundaries (the final end excluded), matched one-to-one within `tolerance`."""
    p, g = _ends(pred_ends)[:-1], _ends(gt_ends)[:-1]
    if len(p) == 0 and len(g) == 0:
        return {"precision": 1.0, "recall": 1.0, "f1": 1.0}
    if len(p) == 0 or len(g) == 0:
        return {"precision": 0.0, "recall": 0.0, "f1": 0.0}
    dist = np.abs(p[:, None] - g[None, :])
    rows, cols = linear_sum_assignment(dist)
    hits = int((dist[rows, cols] <= tolerance).sum())
    prec, rec = hits / len(p), hits / len(g)
    return {"precision": prec, "recall": rec, "f1": 0.0 if hits == 0 else 2 * prec * rec / (prec + rec)}


def _segments(ends) -> np.ndarray:
    """(N, 2) [start, end) of the segments tiling [0, last end]."""
    e = _ends(ends)
    return np.stack([np.concatenate([[0.0], e[:-1]]), e], 1)


def segment_iou(pred_ends, gt_ends) -> np.ndarray:
    """(M, N) temporal IoU of every predicted segment with every true segment."""
    p, g = _segments(pred_ends), _segments(gt_ends)
    inter = np.clip(np.minimum(p[:, None, 1], g[None, :, 1]) - np.maximum(p[:, None, 0], g[None, :, 0]), 0, None)
    union = np.maximum(p[:, None, 1], g[None, :, 1]) - np.minimum(p[:, None, 0], g[None, :, 0])
    return inter / np.where(union > 0, union, 1.0)


def segmental_f1(pred_ends, gt_ends, overlap: float) -> float:
    """Segmental F1@overlap (Lea et al.'s F1@k, class-agnostic as the segments here have no labels):
    predicted segments in temporal order each claim the unclaimed true segment of highest IoU; a claim
    with IoU >= overlap is a true positive; F1 of precision TP / M and recall TP / N."""
    iou = segment_iou(pred_ends, gt_ends)  # (M, N)
    used, tp = np.zeros(iou.shape[1], bool), 0
    for row in iou:
        cand = np.where(used, -1.0, row)
        j = int(np.argmax(cand))
        if cand[j] >= overlap:
            used[j], tp = True, tp + 1
    if tp == 0:
        return 0.0
    prec, rec = tp / iou.shape[0], tp / iou.shape[1]
    return 2 * prec * rec / (prec + rec)


def _levenshtein(a: list[int], b: list[int]) -> int:
    d = list(range(len(b) + 1))
    for i, x in enumerate(a, 1):
        prev, d[0] = d[0], i
        for j, y in enumerate(b, 1):
            prev, d[j] = d[j], min(d[j] + 1, d[j - 1] + 1, prev + (x != y))
    return d[-1]


def edit_score(pred_ends, gt_ends) -> float:
    """Segmental edit score in [0, 1]: 1 - Levenshtein(P, G) / max(M, N), where G = (0..N-1) names the
    true segments in order and P names each predicted segment by the true segment it is matched to
    one-to-one by the Hungarian assignment on overlap (the matching of MoF; unmatched predicted
    segments get a name of their own), consecutive repeats merged."""
    p, g = _segments(pred_ends), _segments(gt_ends)
    inter = np.clip(np.minimum(p[:, None, 1], g[None, :, 1]) - np.maximum(p[:, None, 0], g[None, :, 0]), 0, None)
    rows, cols = linear_sum_assignment(-inter)
    names = list(range(len(g), len(g) + len(p)))  # unmatched: a name no true segment has
    for r, c in zip(rows, cols, strict=True):
        if inter[r, c] > 0:
            names[r] = int(c)
    seq = [x for k, x in enumerate(names) if k == 0 or x != names[k - 1]]
    return 1.0 - _levenshtein(seq, list(range(len(g)))) / max(len(seq), len(g))
