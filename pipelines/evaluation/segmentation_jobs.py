"""The training and prediction jobs of the SHERLock stages (sherlock, sherlock_ablations).

A job trains (or fits) one method for one seed on one corpus and returns its PREDICTIONS (end frames)
on the validation and test videos under each K it can be asked for; scoring and every choice of K
happen afterwards (pipelines/evaluation/segmentation_eval.py), on the validation videos only.
Splits: pipelines.data.event_data.split_videos (the YouCook2 "validation" subset is the test split,
the same for every seed; a seeded share of the training subset is the validation split).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from models.event_alignment import change_point_ends_all
from models.event_video import EventVideo
from models.sherlock_training import SherlockSegmentation
from models.train_curves import CurveLog
from pipelines.data.event_data import load_event_videos, split_videos

# Method name (as in the paper's tables, snake_case) -> SherlockConfig overrides (with_comment included).
SHERLOCK_METHODS: dict[str, dict[str, Any]] = {
    "sherlock_with_comment": {},
    "sherlock_without_comment": {"with_comment": False},
    "sherlock_gru_without_comment": {"with_comment": False, "backbone": "gru"},
    "non_hierarchical": {"with_comment": False, "n_levels": 1},
    "non_hierarchical_with_comment": {"n_levels": 1},
}
# Table 5.2's ablations of the with-comment model, as they apply to the transcript readout (the
# frame-count ablation is `n_frames`; docs/sherlock.md says which of the paper's have no counterpart).
ABLATIONS: dict[str, dict[str, Any]] = {
    "sherlock_without_cross_decoding": {"cross_decoding": False},  # the public code's readout
    "sherlock_hierarchical_transcript": {"sentence_children": 4, "transcript_only": True},  # 4 per sentence
    "sherlock_three_levels": {"n_levels": 3},
    "sherlock_with_discriminative": {"disc_weight": 1.0, "transcript_only": True},  # + D3TW's term
    "sherlock_viterbi_training": {"viterbi_weight": 1.0, "transcript_only": True},  # + NN-Viterbi's term
    "sherlock_transcript_only": {"transcript_only": True},  # the transcript's templates alone
}

_VIDEOS: dict[tuple, list] = {}  # (dataset, frame_key, centre) -> loaded videos, per process


def init_worker(threads: int) -> None:
    """A job process of the SHERLock stages: `threads` threads for torch, numba and numpy's BLAS alike
    (no oversubscribed cores)."""
    import numba
    import threadpoolctl
    import torch

    torch.set_num_threads(threads)
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    threadpoolctl.threadpool_limits(threads)


def corpus_videos(ccfg: dict, corpus: str, centre: bool) -> tuple[list[EventVideo], list[EventVideo]]:
    """(all loaded videos, those with the scored level and >= 8 frames) of a corpus, loaded once per
    process; `centre` removes each video's mean frame embedding (for every method alike)."""
    from pipelines.config import stage_output

    key = (corpus, ccfg.get("frame_key"), centre)
    if key not in _VIDEOS:
        videos = load_event_videos(
            stage_output(corpus), stage_output("embeddings") / corpus, frame_key=ccfg.get("frame_key")
        )
        if centre:
            for v in videos:
                v.frames = v.frames - v.frames.mean(0, keepdims=True)
        _VIDEOS[key] = videos
    level = ccfg["level"]
    return _VIDEOS[key], [v for v in _VIDEOS[key] if level in v.gt_ends and v.length >= 8]


def k_options(video: EventVideo, level: int, ks) -> dict[str, int]:
    """The K a baseline is run with on a video: each fixed K in ks ("k3" ...), the number of commentary
    sentences ("sentences") and the true K ("true", for the data gate's oracle)."""
    return {
        **{f"k{k}": int(k) for k in ks},
        "sentences": max(1, int(video.meta.get("n_sentences", 1))),
        "true": len(video.gt_ends[level]),
    }


def baseline_job(cfg: dict, corpus: str, seed: int) -> dict[str, Any]:
    """uniform, kmeans and change_point on the validation and test videos under every K option:
    {"preds": {method: {option: {"val": [...], "test": [...]}}}}."""
    from models import segmentation_baselines as sb

    ccfg = cfg["corpora"][corpus]
    level = ccfg["level"]
    _, videos = corpus_videos(ccfg, corpus, cfg["centre_frames"])
    train, val, test = split_videos(videos, seed)
    cp = sb.ChangePointSegmentation(4, pca_dim=cfg["pca_dim"], min_len=cfg["change_point_min_len"])
    cp.fit(train, val, level, seed)
    km = sb.KMeansSegmentation(4, cfg["kmeans_time_weight"])
    km.seed = seed
    preds: dict[str, dict] = {"uniform": {}, "kmeans": {}, "change_point": {}}
    for split, vids in (("val", val), ("test", test)):
        for v in vids:
            opts = {
                o: k
                for o, k in k_options(v, level, cfg["ks"]).items()
                if not (o == "true" and split == "val")
            }
            cps = change_point_ends_all(cp.features(v), opts.values(), cp.min_len)  # one programme, every K
            x = km._features(v.frames)  # once per video
            for opt, k in opts.items():
                for name, ends in (
                    ("uniform", sb.UniformSegmentation(k).predict_ends(v)),
                    ("kmeans", km.segment(x, k)),
                    ("change_point", cps[k]),
                ):
                    preds[name].setdefault(opt, {"val": [], "test": []})[split].append(ends)
    if ccfg.get("family_median"):
        fm = family_median(train, level)
        preds["family_median"] = {
            o: {"val": [fm(v) for v in val], "test": [fm(v) for v in test]} for o in preds["uniform"]
        }
    return {"preds": preds}


def family_median(train: list[EventVideo], level: int):
    """A video -> ends predictor that knows only the video's label (a chess opening's family): the
    median of each inner boundary (in frames) over the training videos of that label with the most
    common number of events (all training videos for an unseen label)."""

    def medians(vids: list[EventVideo]) -> list[int]:
        counts = [len(v.gt_ends[level]) for v in vids]
        m = max(sorted(set(counts)), key=counts.count)
        inner = np.array([v.gt_ends[level][:-1] for v, c in zip(vids, counts, strict=True) if c == m])
        return [int(x) for x in np.median(inner, 0).round()] if m > 1 else []

    by_label: dict[str, list[EventVideo]] = {}
    for v in train:
        by_label.setdefault(v.label, []).append(v)
    table = {label: medians(vids) for label, vids in sorted(by_label.items())}
    overall = medians(train)

    def predict(video: EventVideo) -> list[int]:
        from models.event_alignment import finish_ends

        return finish_ends(table.get(video.label, overall), video.length)

    return predict


def gru_job(cfg: dict, corpus: str, name: str, seed: int, curves: CurveLog | None) -> dict[str, Any]:
    """A supervised GRU baseline trained to convergence (early stopping on the validation loss), on
    PCA-reduced frames with their frame-to-frame change: {"preds": {name: {"own": {"val": [...],
    "test": [...]}, "k4": ...}}, "info": ...} ("own": its own K; gru_change_point also at every K)."""
    from models import segmentation_baselines as sb

    ccfg = cfg["corpora"][corpus]
    level = ccfg["level"]
    _, videos = corpus_videos(ccfg, corpus, cfg["centre_frames"])
    train, val, test = split_videos(videos, seed)
    cls = {"gru_change_point": sb.GRUChangePoint, "gru_supervised_segments": sb.GRUSupervisedSegments}[name]
    model = cls(
        epochs=cfg["gru_epochs"],
        lr=cfg["gru_lr"],
        patience=cfg["gru_patience"],
        pca_dim=cfg["pca_dim"],
        diff_features=True,
    )
    model.curves = curves
    info = model.fit(train, val, level, seed)
    out = {
        "own": {
            split: [model.predict_ends(v) for v in vids] for split, vids in (("val", val), ("test", test))
        }
    }
    if name == "gru_change_point":  # its peaks can be cut at any K: every K of the protocols
        for k in sorted({4, *cfg["ks"]}):
            model.k = k
            out[f"k{k}"] = {
                split: [model.predict_ends(v) for v in vids] for split, vids in (("val", val), ("test", test))
            }
        out["sentences"] = {}
        for split, vids in (("val", val), ("test", test)):
            out["sentences"][split] = []
            for v in vids:
                model.k = v.n_sentences
                out["sentences"][split].append(model.predict_ends(v))
    return {"preds": {name: out}, "info": {k: info[k] for k in ("epochs_run", "best_epoch")}}


def sherlock_method(
    cfg: dict,
    corpus: str,
    name: str,
    overrides: dict,
    ckpt_dir: Path | None,
    curves: CurveLog | None,
    n_frames: int | None = None,
) -> SherlockSegmentation:
    """The SherlockSegmentation of one job: conf/sherlock.yaml's training settings and model, the
    method's (or ablation's) overrides."""
    ccfg = cfg["corpora"][corpus]
    model = {**cfg["model"], **overrides}
    return SherlockSegmentation(
        with_comment=model.pop("with_comment", True),
        transcript_only=model.pop("transcript_only", False),
        lows_per_high=cfg["lows_per_high"],
        epochs=cfg["epochs"],
        patience=cfg["patience"],
        batch_size=ccfg.get("batch_size", cfg["batch_size"]),
        lr=cfg["lr"],
        pca_dim=cfg["pca_dim"],
        centre=cfg["centre_frames"],
        model=model,
        n_frames=n_frames,
        ckpt_dir=ckpt_dir,
        curves=curves,
        name=name,
    )


def sherlock_job(
    cfg: dict,
    corpus: str,
    name: str,
    seed: int,
    overrides: dict,
    ckpt_dir: Path,
    curves: CurveLog | None,
    n_frames: int | None = None,
) -> dict[str, Any]:
    """Train one SHERLock model (SherlockSegmentation, early stopping on the validation frame loss)
    and predict its high-level events under every K option: {"preds": {name: {"sentences" | "k4" |
    ...: {"val": [...], "test": [...]}}}, "info": {..., "alpha_test": mean readout alpha on the test
    videos}}. One model serves every K: "sentences" is its own readout, "k<K>" the least-squares
    grouping of its low-level events into K."""
    ccfg = cfg["corpora"][corpus]
    _, videos = corpus_videos(ccfg, corpus, cfg["centre_frames"])
    train, val, test = split_videos(videos, seed)
    method = sherlock_method(cfg, corpus, name, overrides, ckpt_dir, curves, n_frames)
    info = method.fit(train, val, ccfg["level"], seed)
    ks = sorted({4, *cfg["ks"]})
    preds: dict[str, dict[str, list]] = {"sentences": {}, **{f"k{k}": {} for k in ks}}
    alphas = []
    for split, vids in (("val", val), ("test", test)):
        out = [method.predict(v, ks) for v in vids]
        preds["sentences"][split] = [o["high"] for o in out]
        for k in ks:
            preds[f"k{k}"][split] = [o[k] for o in out]
        if split == "test":
            alphas = [o["alpha"] for o in out]
    info["alpha_test"] = round(float(np.mean(alphas)), 4)
    return {"preds": {name: preds}, "info": info}
