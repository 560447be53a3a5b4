"""Scoring event segmentations: per-video metrics, K protocols, the data gate and the paired panel.

A prediction is a list of exclusive end frames (the last == T). Every method is scored per test video
with the same metrics (`METRICS`, all in [0, 1], tables print x100):
  tw_iou         TW-IoU of eq. 5.12 (models/segmentation/metrics.py tw_iou)
  tw_iou_public  the public code's TW-IoU variant
  mof            mean over frames after a one-to-one Hungarian matching, PER VIDEO
  f1_boundary    inner-boundary F1 at a tolerance of 5% of the video's length (10 frames of 200)
  f1_at_10/25/50 segmental F1 at IoU 0.10 / 0.25 / 0.50 (class-agnostic)
  edit           segmental edit score
K protocols, for every method alike: (a) "k4" K = 4 (the paper's), (b) "val" K chosen on the
validation videos (by mean TW-IoU) from the `ks` candidates, (c) "sentences" K = the video's number of
commentary sentences (the headline: what the commented model is given, handed to every method;
TW-IoU rewards over-segmentation, so (b) drifts to the largest K). Intervals: a paired bootstrap
over training seeds, then test videos (pipelines/evaluation/bootstrap.py).
"""

from __future__ import annotations

from itertools import combinations

import numpy as np

from models.core.intervals import percentile_interval
from models.segmentation.metrics import (
    boundary_f1,
    edit_score,
    labels_from_ends,
    mean_over_frames,
    segmental_f1,
    tw_iou,
    tw_iou_public_code,
)
from pipelines.evaluation.bootstrap import hierarchical_bootstrap

METRICS = ("tw_iou", "tw_iou_public", "mof", "f1_boundary", "f1_at_10", "f1_at_25", "f1_at_50", "edit")
PROTOCOLS = ("k4", "val", "sentences")
BOUNDARY_TOLERANCE = 0.05  # of the video's length
# the data gate holds (claims are made on the corpus) when both differences reach these (TW-IoU x100)
GATE_MIN = {"oracle_minus_uniform": 5.0, "supervised_minus_uniform": 15.0}


def score_video(pred: list[int], gt: list[int], length: int) -> dict[str, float]:
    """Every metric of one prediction against the truth on a video of `length` frames."""
    return {
        "tw_iou": tw_iou(pred, gt),
        "tw_iou_public": tw_iou_public_code(pred, gt),
        "mof": mean_over_frames(labels_from_ends(pred, length), labels_from_ends(gt, length)),
        "f1_boundary": boundary_f1(pred, gt, max(1.0, BOUNDARY_TOLERANCE * length))["f1"],
        "f1_at_10": segmental_f1(pred, gt, 0.10),
        "f1_at_25": segmental_f1(pred, gt, 0.25),
        "f1_at_50": segmental_f1(pred, gt, 0.50),
        "edit": edit_score(pred, gt),
    }


def score_all(preds: list[list[int]], videos, level: int) -> dict[str, np.ndarray]:
    """{metric: (V,) per-video scores} of predictions for `videos` (in order)."""
    rows = [score_video(p, v.gt_ends[level], v.length) for p, v in zip(preds, videos, strict=True)]
    return {m: np.array([r[m] for r in rows]) for m in METRICS}


def boundary_spread(ends: list[list[int]], lengths: list[int]) -> float:
    """How much predicted boundaries move from video to video: the mean over pairs of videos of the
    symmetric mean nearest distance between their inner boundaries, in fractions of the video's
    length. A segmentation that puts its boundaries at the same relative times in every video scores
    0; compare with the same figure of the true boundaries."""
    sets = [np.asarray(e[:-1], float) / t for e, t in zip(ends, lengths, strict=True)]
    sets = [s for s in sets if len(s)]
    if len(sets) < 2:
        return 0.0
    d = []
    for a, b in combinations(sets, 2):
        m = np.abs(a[:, None] - b[None, :])
        d.append(0.5 * (m.min(1).mean() + m.min(0).mean()))
    return float(np.mean(d))


def gate(
    oracle: np.ndarray, uniform_true_k: np.ndarray, supervised: np.ndarray, uniform_val: np.ndarray
) -> dict:
    """The corpus's data gate (TW-IoU x100, means over test videos and seeds): a change-point
    segmentation given the true K against uniform at the true K, and a supervised GRU (the stage
    takes the one with the better validation TW-IoU) against uniform, both with K chosen on
    validation (protocol b)."""
    o, u, s, uv = (100 * float(np.mean(x)) for x in (oracle, uniform_true_k, supervised, uniform_val))
    diffs = {"oracle_minus_uniform": round(o - u, 2), "supervised_minus_uniform": round(s - uv, 2)}
    return {
        "oracle_change_point": round(o, 2),
        "uniform_true_k": round(u, 2),
        "oracle_minus_uniform": round(o - u, 2),
        "supervised": round(s, 2),
        "uniform": round(uv, 2),
        "supervised_minus_uniform": round(s - uv, 2),
        "holds": all(diffs[k] >= v for k, v in GATE_MIN.items()),  # else the corpus is reported only
    }


def panel(
    scores: dict[str, np.ndarray], n_boot: int, seed: int, level: float = 0.95
) -> tuple[dict[str, dict], np.ndarray, list[str]]:
    """scores {method: (S, V) per-seed, per-test-video values of one metric} (every method the same S
    seeds, repeated where a method has no seed, and the same V videos) -> ({method: {mean, std (over
    seeds of the per-seed means), ci95_low, ci95_high, n_seeds}} x100, the (n_boot, M) shared
    bootstrap draws x100, the method order)."""
    names = list(scores)
    x = np.stack([scores[m] for m in names])[:, None]  # (M, 1, S, V)
    boots = hierarchical_bootstrap(x, n_boot, seed) * 100  # (n_boot, M)
    out = {}
    for j, m in enumerate(names):
        per_seed = scores[m].mean(1) * 100
        out[m] = {
            **percentile_interval(boots[:, j], float(per_seed.mean()), level, digits=4),
            "std": round(float(per_seed.std()), 4),
        }
    return out, boots, names


def paired_difference(
    boots: np.ndarray, names: list[str], scores: dict, a: str, b: str, level: float = 0.95
) -> dict:
    """a - b (x100) with the interval of the shared bootstrap draws, and the share of test videos
    (over seeds) where a scores higher."""
    i, j = names.index(a), names.index(b)
    point = 100 * float(scores[a].mean() - scores[b].mean())
    return {
        **percentile_interval(boots[:, i] - boots[:, j], point, level, digits=4),
        "a_better": round(float((scores[a] > scores[b]).mean()), 4),
    }
