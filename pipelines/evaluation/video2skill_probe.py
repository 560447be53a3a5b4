"""Backbone probe gate: do a backbone's events carry what happens in the frames they explain?

For every frame of a human video, its event feature is the video encoder's event whose decoded frames
hard DTW matches to that frame (the decoded sequence of K * F frames aligned to the T input frames,
as SHERLock's segmentation does). A multinomial logistic regression from these features to the
frame's true step (named by the step's motion primitives, e.g. "chop+scoop"; frames between steps are
"none") and to its motion primitive is fitted on the training videos, its penalty chosen on the
validation videos, and scored once on the test videos as accuracy per test video. Backbones are
compared on the same test videos: a paired bootstrap over videos gives each difference's 95% interval.
References scored the same way: the frame embeddings themselves (what is linearly in a frame), the
frame's relative position t/T in 8 bins (what a time-locked "event k = time bin k" code would give),
and the majority class.

    labels = frame_labels(videos, read_segments(root))
    feats = {"pretrained": event_features(backbone, space, videos), ...}
    out = probe(feats, labels, train_ids, val_ids, test_ids, n_boot=2000, seed=0)
"""

from __future__ import annotations

import numpy as np
import torch

from models.core.intervals import percentile_interval
from models.core.soft_dtw import dtw_path, squared_l2

TARGETS = ("step", "primitive")


def frame_labels(videos, segments) -> dict[int, dict[str, np.ndarray]]:
    """episode -> {"step": (T,) str, "primitive": (T,) str} from the segment table (level 0: steps,
    the deepest level: primitives, each with a `motion`). Raises if a video has no segments."""
    out = {}
    deepest = int(segments["level"].max())
    for v in videos:
        T = len(v.frames)
        seg = segments[segments["episode_index"] == v.episode_index]
        if not len(seg):
            raise ValueError(f"episode {v.episode_index}: no segments, so no step labels for the probe")
        prim = np.full(T, "none", dtype=object)
        for r in seg[seg["level"] == deepest].itertuples():
            prim[int(r.start_frame) : min(int(r.end_frame), T)] = str(r.motion)
        step = np.full(T, "none", dtype=object)
        for r in seg[seg["level"] == 0].itertuples():
            lo, hi = int(r.start_frame), min(int(r.end_frame), T)
            inner = seg[(seg["level"] == deepest) & (seg["start_frame"] >= lo) & (seg["end_frame"] <= hi)]
            step[lo:hi] = "+".join(str(m) for m in inner.sort_values("start_frame")["motion"]) or "step"
        out[v.episode_index] = {"step": step.astype(str), "primitive": prim.astype(str)}
    return out


@torch.no_grad()
def event_features(backbone, space, videos) -> dict[int, np.ndarray]:
    """episode -> (T, d): per input frame, the event (of the video encoder's K) whose decoded frames
    hard DTW aligns to it (the first such event where several do)."""
    from models.sherlock.training import make_batch

    F = backbone.cfg.frames_per_event
    out = {}
    for v in videos:
        b = make_batch([v], space)
        z = backbone.encode_video(b["frames"])  # (1, K, d)
        dec = backbone.decode_video(z)  # (1, K*F, Df)
        scale = 1.0 / dec.shape[-1]
        _, path = dtw_path(squared_l2(dec * scale**0.5, b["frames"] * scale**0.5)[0])  # (decoded, input)
        T = b["frames"].shape[1]
        event = np.full(T, -1)
        for i, j in path[::-1]:  # the first matching decoded index wins
            event[j] = i // F
        out[v.episode_index] = z[0].numpy()[event]
    return out


def frame_space_features(space, videos) -> dict[int, np.ndarray]:
    """episode -> (T, pca_dim): the standardised PCA frame embeddings the backbone reads."""
    from models.sherlock.training import make_batch

    return {v.episode_index: make_batch([v], space)["frames"][0].numpy() for v in videos}


def position_features(videos, bins: int = 8) -> dict[int, np.ndarray]:
    """episode -> (T, bins): one-hot of the frame's relative position t/T."""
    out = {}
    for v in videos:
        T = len(v.frames)
        k = np.minimum((np.arange(T) * bins) // T, bins - 1)
        out[v.episode_index] = np.eye(bins, dtype=np.float32)[k]
    return out


def _stack(feats, labels, ids, target):
    X = np.concatenate([feats[i] for i in ids])
    y = np.concatenate([labels[i][target] for i in ids])
    g = np.concatenate([np.full(len(labels[i][target]), i) for i in ids])
    return X, y, g


def _fit_predict(Xtr, ytr, Xq_list, C, seed):
    from sklearn.linear_model import LogisticRegression
    from sklearn.preprocessing import StandardScaler

    sc = StandardScaler().fit(Xtr)
    clf = LogisticRegression(C=C, max_iter=300, random_state=seed).fit(sc.transform(Xtr), ytr)
    return [clf.predict(sc.transform(X)) for X in Xq_list]


def probe(
    feats: dict[str, dict[int, np.ndarray]],
    labels: dict[int, dict[str, np.ndarray]],
    train: list[int],
    val: list[int],
    test: list[int],
    n_boot: int = 2000,
    seed: int = 0,
    Cs: tuple[float, ...] = (0.01, 0.1, 1.0),
    pairs: tuple[tuple[str, str], ...] = (("pretrained", "random"),),
) -> dict:
    """Per feature set and target: test accuracy {mean (over test videos), ci95_low, ci95_high, C};
    per pair (a, b): the paired difference a - b with its interval (same bootstrap resamples of the
    test videos for every feature set); `majority`: the training split's majority class's accuracy."""
    rng = np.random.default_rng(seed)
    boots = [rng.choice(len(test), len(test), replace=True) for _ in range(n_boot)]
    out: dict = {"n_test_videos": len(test), "n_train_videos": len(train), "n_val_videos": len(val)}
    per_video: dict[str, dict[str, np.ndarray]] = {}
    for target in TARGETS:
        ytr_any = np.concatenate([labels[i][target] for i in train])
        classes, counts = np.unique(ytr_any, return_counts=True)
        major = classes[counts.argmax()]
        acc_major = np.array([np.mean(labels[i][target] == major) for i in test])
        per_video.setdefault("majority", {})[target] = acc_major
        for name, f in feats.items():
            Xtr, ytr, _ = _stack(f, labels, train, target)
            Xva, yva, _ = _stack(f, labels, val, target)
            Xte = [f[i] for i in test]
            scores = []
            for C in Cs:  # the penalty is chosen on the validation videos only
                pv = _fit_predict(Xtr, ytr, [Xva], C, seed)[0]
                scores.append(float(np.mean(pv == yva)))
            C = Cs[int(np.argmax(scores))]
            preds = _fit_predict(Xtr, ytr, Xte, C, seed)
            acc = np.array([np.mean(p == labels[i][target]) for p, i in zip(preds, test, strict=True)])
            per_video.setdefault(name, {})[target] = acc
            out.setdefault(name, {})[target] = {**_interval(acc, boots), "C": C, "val_accuracy": max(scores)}
        out.setdefault("majority", {})[target] = _interval(acc_major, boots)
    diffs = {}
    for a, b in pairs:
        for target in TARGETS:
            diffs.setdefault(f"{a}_vs_{b}", {})[target] = _interval(
                per_video[a][target] - per_video[b][target], boots
            )
    out["diff"] = diffs
    out["measures"] = (
        "accuracy per test video of a logistic-regression probe from each frame's aligned event "
        "(or the reference features) to the frame's true step / motion primitive; 95% bootstrap "
        "interval over test videos, paired across feature sets"
    )
    return out


def _interval(per_video: np.ndarray, boots: list[np.ndarray]) -> dict[str, float]:
    means = np.array([per_video[b].mean() for b in boots])
    return percentile_interval(means, per_video.mean(), digits=4)
