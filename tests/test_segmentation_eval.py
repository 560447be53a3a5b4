"""The SHERLock evaluation: per-video metrics, boundary spread, the gate and paired differences."""

import itertools

import numpy as np
import pytest

from models.segmentation.baselines import ChangePointSegmentation
from models.sherlock.event_alignment import change_point_ends
from models.sherlock.event_video import EventVideo
from pipelines.evaluation import segmentation_eval as se


def test_change_point_is_the_exact_least_squares_partition():
    rng = np.random.default_rng(0)
    for _ in range(25):
        T, k = int(rng.integers(3, 10)), int(rng.integers(1, 4))
        x = rng.normal(size=(T, 2))
        best = None
        for cuts in itertools.combinations(range(1, T), k - 1):
            b = [0, *cuts, T]
            c = sum(((x[b[i] : b[i + 1]] - x[b[i] : b[i + 1]].mean(0)) ** 2).sum() for i in range(k))
            if best is None or c < best[0] - 1e-12:
                best = (c, [*cuts, T])
        assert change_point_ends(x, k) == best[1]


def test_change_point_oracle_recovers_clear_segments():
    rng = np.random.default_rng(1)
    videos = []
    for i in range(6):
        ends = [20, 45, 70]
        means = rng.normal(0, 3, (3, 8))
        labels = np.searchsorted(ends, np.arange(70), side="right")
        frames = (means[labels] + rng.normal(0, 0.3, (70, 8))).astype(np.float32)
        videos.append(EventVideo(i, frames, np.zeros((1, 4), np.float32), {0: ends}, None))
    oracle = ChangePointSegmentation(k_of=lambda v: len(v.gt_ends[0]), pca_dim=4, name="oracle")
    oracle.fit(videos[:4], [], 0, 0)
    assert all(oracle.predict_ends(v) == [20, 45, 70] for v in videos)
    chosen = ChangePointSegmentation(None, ks=(2, 3, 4), pca_dim=4)
    assert chosen.fit(videos[:4], videos[4:], 0, 0)["k"] == 3  # K chosen on the validation videos


def test_score_video_perfect_and_wrong():
    perfect = se.score_video([20, 45, 70], [20, 45, 70], 70)
    assert set(perfect) == set(se.METRICS) and all(v == pytest.approx(1.0) for v in perfect.values())
    wrong = se.score_video([70], [20, 45, 70], 70)
    assert wrong["f1_boundary"] == 0.0 and wrong["edit"] == pytest.approx(1 / 3) and wrong["tw_iou"] < 0.5


def test_boundary_spread_is_zero_for_time_locked_boundaries():
    lengths = [100, 200, 150]
    locked = [[t // 4, t // 2, t] for t in lengths]  # the same relative times in every video
    assert se.boundary_spread(locked, lengths) == pytest.approx(0.0, abs=0.01)
    moving = [[10, 100], [150, 200], [40, 150]]
    assert se.boundary_spread(moving, lengths) > 0.2


def test_gate_and_paired_differences():
    g = se.gate(np.full((2, 3), 0.7), np.full((2, 3), 0.6), np.full((2, 3), 0.8), np.full((2, 3), 0.55))
    assert g["oracle_minus_uniform"] == pytest.approx(10.0) and g[
        "supervised_minus_uniform"
    ] == pytest.approx(25.0)
    rng = np.random.default_rng(0)
    base = rng.uniform(0.3, 0.7, (3, 40))  # (seeds, videos)
    better = np.clip(base + 0.05 + rng.normal(0, 0.01, base.shape), 0, 1)
    scores = {"a": better, "b": base, "noise": rng.uniform(0.3, 0.7, (3, 40))}
    table, boots, names = se.panel(scores, 500, 0)
    assert table["a"]["ci95_low"] < table["a"]["mean"] < table["a"]["ci95_high"]
    d = se.paired_difference(boots, names, scores, "a", "b")
    assert d["ci95_low"] > 3.0 and d["mean"] == pytest.approx(100 * (better - base).mean(), abs=1e-4)
    # paired: far narrower than the spread of either method's own interval
    assert d["ci95_high"] - d["ci95_low"] < 0.5 * (table["b"]["ci95_high"] - table["b"]["ci95_low"])
    assert se.paired_difference(boots, names, scores, "noise", "b")["ci95_low"] < 0


def test_runs_rows_hold_no_wall_clock_times():
    """runs.json is a DVC output: the training seconds (top level and the transcript model's) are
    dropped, so a rerun writes the same bytes."""
    from pipelines.evaluation.segmentation_jobs import run_rows

    results = [
        {
            "name": "a",
            "seed": 0,
            "extra": 1,
            "info": {
                "epochs_run": 3,
                "train_seconds": 1.5,
                "transcript": {"epochs_run": 2, "train_seconds": 0.7},
            },
        },
        {"name": "b", "seed": 1, "info": {"epochs_run": 4}},
    ]
    assert run_rows(results, ("name", "seed", "info")) == [
        {"name": "a", "seed": 0, "info": {"epochs_run": 3, "transcript": {"epochs_run": 2}}},
        {"name": "b", "seed": 1, "info": {"epochs_run": 4}},
    ]
