"""Table 5.1 baselines on synthetic videos: piecewise-constant frame means plus noise."""

import numpy as np
import pytest
import torch

from models.core.train_curves import CurveLog, read_curve
from models.segmentation.baselines import (
    GRUChangePoint,
    GRUSupervisedSegments,
    KMeansSegmentation,
    UniformSegmentation,
    best_k_kmeans,
)
from models.segmentation.metrics import tw_iou
from models.sherlock.event_video import EventVideo

torch.set_num_threads(1)
PROTOTYPES = np.random.default_rng(123).normal(0, 2.0, (6, 16))  # 6 event types, D = 16


def synth(n: int, seed: int) -> list[EventVideo]:
    """T in 60..100, 3-5 segments of >= 8 frames; segment k's mean: an event type (types in a
    fixed script order, some skipped, as in procedural videos) + per-video jitter; noise N(0, 1)."""
    rng, out = np.random.default_rng(seed), []
    for i in range(n):
        T, K = int(rng.integers(60, 101)), int(rng.integers(3, 6))
        while True:
            cuts = np.sort(rng.choice(np.arange(8, T - 7), K - 1, replace=False))
            if np.diff(cuts).min(initial=99) >= 8:
                break
        ends = [int(c) for c in cuts] + [T]
        means = PROTOTYPES[np.sort(rng.choice(6, K, replace=False))] + rng.normal(0, 0.5, (K, 16))
        labels = np.searchsorted(ends, np.arange(T), side="right")
        frames = (means[labels] + rng.normal(0, 1, (T, 16))).astype(np.float32)
        out.append(EventVideo(i, frames, np.zeros((1, 384), np.float32), {0: ends}, None))
    return out


@pytest.fixture(scope="module")
def splits():
    v = synth(40, 0)
    return v[:24], v[24:32], v[32:]


def mean_tw(b, videos):
    return float(np.mean([tw_iou(b.predict_ends(v), v.gt_ends[0]) for v in videos]))


def valid(ends, T):
    return (
        ends[-1] == T
        and all(1 <= e <= T for e in ends)
        and all(a < b for a, b in zip(ends, ends[1:], strict=False))
    )


def test_uniform_equal_parts():
    v = EventVideo(0, np.zeros((80, 16), np.float32), np.zeros((1, 384), np.float32), {0: [80]}, None)
    assert UniformSegmentation(4).predict_ends(v) == [20, 40, 60, 80]
    assert UniformSegmentation(3).predict_ends(v) == [26, 53, 80]
    v.frames = v.frames[:2]
    assert UniformSegmentation(4).predict_ends(v) == [1, 2]  # fewer parts than K on a tiny video
    with pytest.raises(ValueError):
        UniformSegmentation(0)


def test_kmeans_recovers_separated_segments(splits):
    train, val, test = splits
    km = KMeansSegmentation(4)
    km.fit(train, val, 0, 0)
    assert km.name == "kmeans_k4"
    for v in test:
        assert valid(e := km.predict_ends(v), v.length) and len(e) == 4
    assert mean_tw(km, test) > 0.8
    assert mean_tw(km, test) > mean_tw(UniformSegmentation(4), test)
    tiny = EventVideo(
        0,
        np.random.default_rng(0).normal(size=(3, 16)).astype(np.float32),
        np.zeros((1, 384), np.float32),
        {0: [3]},
        None,
    )
    assert valid(km.predict_ends(tiny), 3)


def test_best_k_selects_on_validation(splits):
    _, val, test = splits
    b, k = best_k_kmeans(val, ks=(2, 4, 8), level=0)
    assert b.name == "kmeans_best" and b.k == k and k == 4  # 3-5 true segments
    scores = {kk: mean_tw(KMeansSegmentation(kk), val) for kk in (2, 4, 8)}
    assert scores[k] == max(scores.values())
    assert mean_tw(b, test) > 0.8
    with pytest.raises(ValueError):
        best_k_kmeans([], level=0)


@pytest.mark.parametrize("cls", [GRUChangePoint, GRUSupervisedSegments])
def test_gru_baselines_learn_and_are_deterministic(cls, splits, tmp_path):
    train, val, test = splits
    fits = [cls(epochs=15, hidden=32, lr=3e-3) for _ in range(2)]
    for k, m in enumerate(fits):  # the curves as DVC plot files (models.core.train_curves), byte-identical
        m.curves = CurveLog(tmp_path / str(k), "run")
    infos = [m.fit(train, val, 0, seed=0) for m in fits]
    assert infos[0]["best_val_loss"] == infos[1]["best_val_loss"]
    steps, val_loss = read_curve(tmp_path / "0" / "plots/metrics/run/val_loss.tsv")
    assert steps == list(range(1, 16)) and min(val_loss) == infos[0]["best_val_loss"]
    for name in ("train_loss.tsv", "val_loss.tsv"):
        assert (tmp_path / "0/plots/metrics/run" / name).read_bytes() == (
            tmp_path / "1/plots/metrics/run" / name
        ).read_bytes()
    preds = [[m.predict_ends(v) for v in test] for m in fits]
    assert preds[0] == preds[1]
    assert all(valid(e, v.length) for e, v in zip(preds[0], test, strict=True))
    assert mean_tw(fits[0], test) > mean_tw(UniformSegmentation(4), test) + 0.05
    if cls is GRUChangePoint:
        assert infos[0]["k"] == int(np.median([len(v.gt_ends[0]) for v in train]))
    else:
        assert infos[0]["k_max"] == 5


def test_gru_rejects_missing_labels(splits):
    train, val, _ = splits
    with pytest.raises(ValueError):
        GRUChangePoint(epochs=1).fit(train, val, level=1, seed=0)
    with pytest.raises(ValueError):
        GRUSupervisedSegments().predict_ends(train[0])
