"""Temporal segmentation baselines of SHERLock's Table 5.1 (section 5.3.2).

Every baseline has `name`, `fit(train, val, level, seed) -> dict` (small training info) and
`predict_ends(video) -> list[int]`: exclusive end frames, strictly increasing, all in 1..T, the last
== T (= video.length). Ground truth at `level` is `video.gt_ends[level]`; videos without it are skipped.
  uniform                  K equal parts (no learning).
  kmeans_k{K} / kmeans_best  per-video k-means over [embedding, time]; runs merged to K segments.
  gru_change_point         supervised BiGRU per-frame "an event ends here" probability + peak picking.
  gru_supervised_segments  supervised BiGRU per-frame ordinal segment index, monotone Viterbi decode
                           (the paper's upper reference: it sees the true segment structure).
"""

from __future__ import annotations

import copy
import time
from typing import Protocol

import numpy as np
import torch
import torch.nn as nn
from sklearn.cluster import KMeans

from models.core.pca import pca_basis
from models.segmentation.metrics import tw_iou
from models.sherlock.event_alignment import change_point_ends
from models.sherlock.event_alignment import finish_ends as _finish
from models.sherlock.event_video import EventVideo


class SegmentationBaseline(Protocol):
    name: str

    def fit(self, train: list[EventVideo], val: list[EventVideo], level: int, seed: int) -> dict: ...

    def predict_ends(self, video: EventVideo) -> list[int]: ...


def _labelled(videos: list[EventVideo], level: int) -> list[EventVideo]:
    return [v for v in videos if v.gt_ends.get(level) and v.length > 0]


def _ends_from_labels(labels: np.ndarray) -> list[int]:
    """Per-frame labels (T,) -> exclusive ends where the label changes, plus T."""
    change = np.flatnonzero(labels[1:] != labels[:-1]) + 1
    return _finish(change.tolist(), len(labels))


def select_k(model, val: list[EventVideo], level: int) -> dict:
    """Set model.k to the K in model.ks with the best mean TW-IoU on the VALIDATION videos (ties: the
    smaller K); returns {"k", "val_tw_iou": {K: score}}."""
    val = _labelled(val, level)
    if not val:
        raise ValueError(f"K selection needs validation videos with level-{level} ground truth")
    scores = {}
    for k in model.ks:
        model.k = k
        scores[k] = float(np.mean([tw_iou(model.predict_ends(v), v.gt_ends[level]) for v in val]))
    model.k = max(scores, key=lambda k: (scores[k], -k))
    return {"k": model.k, "val_tw_iou": scores}


class UniformSegmentation:
    """K equal parts: ends floor(i * T / K) for i = 1..K (fewer parts when T < K)."""

    def __init__(self, k: int = 4):
        if k < 1:
            raise ValueError("k must be >= 1")
        self.k, self.name = k, "uniform"

    def fit(self, train, val, level, seed) -> dict:
        return {"k": self.k}

    def predict_ends(self, video: EventVideo) -> list[int]:
        T = video.length
        return _finish([(i * T) // self.k for i in range(1, self.k + 1)], T)


class KMeansSegmentation:
    """Per-video k-means over frames: embedding standardised per dimension (PCA to `pca_dim` when
    larger), plus the time feature time_weight * rms_norm * (t + 0.5) / T, where rms_norm is the
    root-mean-square norm of the standardised frames (time_weight = 1: time spans one typical norm).
    KMeans(k, n_init, random_state=seed); contiguous runs of equal labels are the candidate segments
    and the shortest run is merged into the neighbour with the closer mean embedding until k remain.
    k = None: fit picks K in `ks` by mean TW-IoU on the VALIDATION videos (name `kmeans_best`)."""

    def __init__(
        self,
        k: int | None = 4,
        time_weight: float = 1.0,
        ks=(2, 3, 4, 5, 6, 8),
        pca_dim: int = 32,
        n_init: int = 4,
    ):
        if k is not None and k < 1:
            raise ValueError("k must be >= 1")
        self.k, self.time_weight, self.ks, self.pca_dim, self.n_init = (
            k,
            time_weight,
            tuple(ks),
            pca_dim,
            n_init,
        )
        self.seed, self.select = 0, k is None
        self.name = "kmeans_best" if k is None else f"kmeans_k{k}"

    def fit(self, train, val, level, seed) -> dict:
        self.seed = seed
        if not self.select:
            return {"k": self.k}
        return select_k(self, val, level)

    def _features(self, frames: np.ndarray) -> np.ndarray:
        x = frames.astype(np.float64)
        x = (x - x.mean(0)) / np.where(x.std(0) > 1e-8, x.std(0), 1.0)  # (T, D)
        if x.shape[1] > self.pca_dim:
            x = x @ pca_basis(x, self.pca_dim, max_rows=len(x)).T  # (T, pca_dim)
        return x

    def predict_ends(self, video: EventVideo) -> list[int]:
        if self.k is None:
            raise ValueError("kmeans_best must be fitted first")
        return self.segment(self._features(video.frames), self.k)

    def segment(self, x: np.ndarray, k: int) -> list[int]:
        """The ends of k segments of a video whose `_features` are x (T, d)."""
        T, k = len(x), min(k, len(x))
        if k <= 1:
            return _finish([], T)
        rms = np.sqrt((x**2).sum(1).mean()) or 1.0
        tfeat = self.time_weight * rms * (np.arange(T) + 0.5)[:, None] / T  # (T, 1)
        km = KMeans(n_clusters=k, n_init=self.n_init, random_state=self.seed)
        labels = km.fit_predict(np.concatenate([x, tfeat], 1))
        bounds = [0] + _ends_from_labels(labels)  # run i = frames bounds[i]:bounds[i+1]
        while len(bounds) - 1 > k:
            lens = np.diff(bounds)
            i = int(np.argmin(lens))
            if i == 0 or i == len(lens) - 1:
                drop = 1 if i == 0 else i  # the boundary shared with the only neighbour
            else:
                mean = x[bounds[i] : bounds[i + 1]].mean(0)
                left = np.linalg.norm(mean - x[bounds[i - 1] : bounds[i]].mean(0))
                right = np.linalg.norm(mean - x[bounds[i + 1] : bounds[i + 2]].mean(0))
                drop = i if left <= right else i + 1
            del bounds[drop]
        return _finish(bounds[1:], T)


def best_k_kmeans(
    val_videos: list[EventVideo],
    ks=(2, 3, 4, 5, 6, 8),
    level: int = 0,
    seed: int = 0,
    time_weight: float = 1.0,
) -> tuple[KMeansSegmentation, int]:
    """(fitted `kmeans_best` baseline, chosen K): K maximising mean TW-IoU on the given VALIDATION videos."""
    b = KMeansSegmentation(None, time_weight, ks)
    info = b.fit([], val_videos, level, seed)
    return b, info["k"]


class _BiGRU(nn.Module):
    """(B, T, D) frames + lengths (B,) -> (B, T, out) logits: Linear(D, 64), GELU, BiGRU, Linear."""

    def __init__(self, in_dim: int, hidden: int, out: int, proj: int = 64):
        super().__init__()
        self.proj = nn.Sequential(nn.Linear(in_dim, proj), nn.GELU())
        self.rnn = nn.GRU(proj, hidden, batch_first=True, bidirectional=True)
        self.head = nn.Linear(2 * hidden, out)

    def forward(self, x: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
        h = self.proj(x)  # (B, T, proj)
        packed = nn.utils.rnn.pack_padded_sequence(h, lengths.cpu(), batch_first=True, enforce_sorted=False)
        h = nn.utils.rnn.pad_packed_sequence(self.rnn(packed)[0], batch_first=True, total_length=x.shape[1])[
            0
        ]
        return self.head(h)  # (B, T, out)


class _GRUBaseline:
    """Shared training: frames standardised with the training set's per-dimension mean / std,
    Adam(lr), `epochs` passes over seeded shuffled batches of `batch_size` padded videos, the
    weights of the epoch with the lowest validation loss kept (training loss without validation);
    with `patience`, training stops once `patience` epochs pass without a better validation loss.
    Deterministic on the CPU for a seed (torch.manual_seed + a seeded shuffling generator).
    Set `curves` (a models.core.train_curves.CurveLog) before `fit` to log train_loss / val_loss per epoch.
    `pca_dim` projects the standardised frames on the training frames' top principal directions, and
    `diff_features` adds each frame's change from the previous one to the input."""

    name = ""
    out_dim = 1
    curves = None

    def __init__(
        self,
        epochs: int = 30,
        hidden: int = 64,
        lr: float = 1e-3,
        device: str = "cpu",
        batch_size: int = 8,
        patience: int | None = None,
        pca_dim: int | None = None,
        diff_features: bool = False,
    ):
        if epochs < 1 or hidden < 1 or lr <= 0 or batch_size < 1 or (patience is not None and patience < 1):
            raise ValueError("epochs, hidden, batch_size (and patience) must be >= 1 and lr > 0")
        self.epochs, self.hidden, self.lr, self.device, self.batch_size, self.patience = (
            epochs,
            hidden,
            lr,
            device,
            batch_size,
            patience,
        )
        self.pca_dim, self.diff_features, self.pca = pca_dim, diff_features, None
        self.model: _BiGRU | None = None

    def _inputs(self, frames: np.ndarray) -> np.ndarray:
        """A video's network input (T, D'): standardised frames, PCA-projected when pca_dim is set,
        with the frame-to-frame change beside them when diff_features (cuts stand out)."""
        x = (frames - self.mu) / self.sd
        if self.pca is not None:
            x = x @ self.pca.T
        if self.diff_features:
            x = np.concatenate([x, np.diff(x, axis=0, prepend=x[:1])], 1)
        return x.astype(np.float32)

    def _setup(self, train: list[EventVideo], level: int) -> dict: ...

    def _targets(self, video: EventVideo, level: int) -> np.ndarray: ...

    def _loss(self, logits: torch.Tensor, y: torch.Tensor, mask: torch.Tensor) -> torch.Tensor: ...

    def _decode(self, logits: np.ndarray) -> list[int]: ...

    def _batch(self, videos: list[EventVideo], level: int | None):
        T = max(v.length for v in videos)
        feats = [self._inputs(v.frames) for v in videos]
        x = np.zeros((len(videos), T, feats[0].shape[1]), np.float32)  # (B, T, D')
        y = np.zeros((len(videos), T), np.float32)  # (B, T)
        for b, v in enumerate(videos):
            x[b, : v.length] = feats[b]
            if level is not None:
                y[b, : v.length] = self._targets(v, level)
        lengths = torch.tensor([v.length for v in videos])
        mask = (torch.arange(T)[None] < lengths[:, None]).to(self.device)  # (B, T)
        return torch.from_numpy(x).to(self.device), torch.from_numpy(y).to(self.device), lengths, mask

    def _epoch_loss(self, videos, level, opt=None, gen=None) -> float:
        order = torch.randperm(len(videos), generator=gen).tolist() if gen is not None else range(len(videos))
        order, total = list(order), 0.0
        for s in range(0, len(order), self.batch_size):
            batch = [videos[i] for i in order[s : s + self.batch_size]]
            x, y, lengths, mask = self._batch(batch, level)
            with torch.set_grad_enabled(opt is not None):
                loss = self._loss(self.model(x, lengths), y, mask)
            if opt is not None:
                opt.zero_grad()
                loss.backward()
                opt.step()
            total += float(loss.detach()) * len(batch)
        return total / len(videos)

    def fit(self, train, val, level, seed) -> dict:
        start = time.perf_counter()
        train, val = _labelled(train, level), _labelled(val, level)
        if not train:
            raise ValueError(f"no training video has level-{level} ground truth")
        info = self._setup(train, level)
        allf = np.concatenate([v.frames for v in train]).astype(np.float64)  # (sum T, D)
        self.mu, self.sd = allf.mean(0).astype(np.float32), (allf.std(0) + 1e-6).astype(np.float32)
        if self.pca_dim is not None and self.pca_dim < allf.shape[1]:
            self.pca = pca_basis((allf - self.mu) / self.sd, self.pca_dim, seed)  # (pca_dim, D)
        torch.manual_seed(seed)
        gen = torch.Generator().manual_seed(seed)
        self.model = _BiGRU(self._inputs(train[0].frames).shape[1], self.hidden, self.out_dim).to(self.device)
        opt = torch.optim.Adam(self.model.parameters(), lr=self.lr)
        best, best_state, best_epoch, train_loss = float("inf"), None, 0, float("nan")
        if self.curves is not None:
            self.curves.start([])
        for epoch in range(self.epochs):
            self.model.train()
            train_loss = self._epoch_loss(train, level, opt, gen)
            self.model.eval()
            score = self._epoch_loss(val, level) if val else train_loss
            if self.curves is not None:
                self.curves.log(
                    {"epoch": epoch + 1, "train_loss": train_loss, **({"val_loss": score} if val else {})}
                )
            if score < best:
                best, best_state, best_epoch = score, copy.deepcopy(self.model.state_dict()), epoch
            elif self.patience is not None and val and epoch - best_epoch >= self.patience:
                break  # early stopping: no better validation loss for `patience` epochs
        self.model.load_state_dict(best_state)
        self.model.eval()
        return {
            **info,
            "epochs_run": epoch + 1,
            "best_epoch": best_epoch,
            "best_val_loss": best,
            "final_train_loss": train_loss,
            "fit_seconds": time.perf_counter() - start,
        }

    @torch.no_grad()
    def predict_ends(self, video: EventVideo) -> list[int]:
        if self.model is None:
            raise ValueError(f"{self.name} must be fitted first")
        x, _, lengths, _ = self._batch([video], None)
        logits = self.model(x, lengths)[0].float().cpu().numpy()  # (T, out)
        return _finish(self._decode(logits), video.length)


class GRUChangePoint(_GRUBaseline):
    """The paper's "GRU Time Stamp Prediction": per-frame logit that a true event ends at this frame.
    Targets: 1 at frame e - 1 for every true end e except the last, `smooth` (default 0.5) at the
    +-1 neighbours; BCE with pos_weight = negatives / positives over the training targets.
    Inference: greedy non-maximum suppression (radius `nms` frames) over the per-frame logits keeps
    the K - 1 highest, K = the median number of true segments at the level in the TRAINING set
    (one K for all videos, as at test time the true count is unknown); end = peak frame + 1."""

    name = "gru_change_point"

    def __init__(
        self,
        epochs: int = 30,
        hidden: int = 64,
        lr: float = 1e-3,
        device: str = "cpu",
        batch_size: int = 8,
        nms: int = 3,
        smooth: float = 0.5,
        patience: int | None = None,
        pca_dim: int | None = None,
        diff_features: bool = False,
    ):
        super().__init__(epochs, hidden, lr, device, batch_size, patience, pca_dim, diff_features)
        self.nms, self.smooth = nms, smooth

    def _setup(self, train, level) -> dict:
        self.k = max(1, int(round(np.median([len(v.gt_ends[level]) for v in train]))))
        y = np.concatenate([self._targets(v, level) for v in train])
        self.pos_weight = torch.tensor(float((1 - y).sum() / max(y.sum(), 1.0)), device=self.device)
        return {"k": self.k, "pos_weight": float(self.pos_weight)}

    def _targets(self, video, level) -> np.ndarray:
        y = np.zeros(video.length, np.float32)  # (T,)
        for e in video.gt_ends[level][:-1]:
            if 0 < e < video.length:
                y[max(e - 2, 0) : e + 1] = np.maximum(y[max(e - 2, 0) : e + 1], self.smooth)
                y[e - 1] = 1.0
        return y

    def _loss(self, logits, y, mask):
        bce = nn.functional.binary_cross_entropy_with_logits(
            logits[..., 0], y, pos_weight=self.pos_weight, reduction="none"
        )  # (B, T)
        return (bce * mask).sum() / mask.sum()

    def _decode(self, logits) -> list[int]:
        score = logits[:-1, 0].copy()  # (T - 1,) a boundary after frame t, t < T - 1
        peaks = []
        while len(peaks) < self.k - 1 and np.isfinite(score).any():
            t = int(np.argmax(score))
            peaks.append(t + 1)
            score[max(t - self.nms, 0) : t + self.nms + 1] = -np.inf
        return peaks


class GRUSupervisedSegments(_GRUBaseline):
    """The paper's upper reference "GRU Supervised Segment Prediction": per-frame ordinal index of
    the true segment (0..K_max-1, K_max = the most true segments of a training video; frames after
    the last true end get the last index), cross-entropy. Decoding: Viterbi over label paths that
    step by 0 or +1 per frame (max sum of log-probabilities); ends where it steps."""

    name = "gru_supervised_segments"

    def _setup(self, train, level) -> dict:
        self.out_dim = max(len(v.gt_ends[level]) for v in train)
        return {"k_max": self.out_dim}

    def _targets(self, video, level) -> np.ndarray:
        ends = np.asarray(video.gt_ends[level])
        idx = np.searchsorted(ends, np.arange(video.length), side="right")  # (T,)
        return np.minimum(idx, min(len(ends), self.out_dim) - 1).astype(np.float32)

    def _loss(self, logits, y, mask):
        ce = nn.functional.cross_entropy(logits.transpose(1, 2), y.long(), reduction="none")  # (B, T)
        return (ce * mask).sum() / mask.sum()

    def _decode(self, logits) -> list[int]:
        lp = torch.from_numpy(logits).log_softmax(-1).numpy()  # (T, K)
        T, K = lp.shape
        dp = lp[0].copy()  # (K,) any start label: only the steps become boundaries
        step = np.zeros((T, K), bool)  # step[t, k]: frame t entered label k from k - 1
        for t in range(1, T):
            up = np.concatenate([[-np.inf], dp[:-1]])
            step[t] = up > dp
            dp = np.maximum(dp, up) + lp[t]
        k, ends = int(np.argmax(dp)), []
        for t in range(T - 1, 0, -1):
            if step[t, k]:
                ends.append(t)
                k -= 1
        return ends[::-1]


def video_features(frames: np.ndarray, centre: bool, pca: np.ndarray | None = None) -> np.ndarray:
    """A video's frames (T, D) in a baseline's feature space: projected by `pca` ((D, k), fitted on
    the training frames) when given, and with the video's own mean frame removed when `centre`."""
    x = frames.astype(np.float64)
    if pca is not None:
        x = x @ pca
    return x - x.mean(0) if centre else x


class ChangePointSegmentation:
    """Unsupervised change points: the exact least-squares partition (change_point_ends) of the
    frames, standardised with the training frames' statistics and PCA-reduced to `pca_dim` (fitted on
    the training frames); `centre` removes each video's mean frame first. K per video comes from
    `k_of` (a callable: video -> K), e.g. the true K (the oracle of the data gate) or the number of
    commentary sentences; else the fixed `k`, or (k = None) the K in `ks` with the best mean TW-IoU
    on the VALIDATION videos (name `change_point_best`)."""

    def __init__(
        self,
        k: int | None = 4,
        ks=(2, 3, 4, 5, 6, 8),
        pca_dim: int = 32,
        centre: bool = False,
        k_of=None,
        min_len: int = 2,
        name: str | None = None,
    ):
        self.k, self.ks, self.pca_dim, self.centre, self.k_of, self.min_len = (
            k,
            tuple(ks),
            pca_dim,
            centre,
            k_of,
            min_len,
        )
        self.select = k is None and k_of is None
        self.name = name or ("change_point_best" if self.select else f"change_point_k{k}")
        self.mu = self.sd = self.pca = None

    def fit(self, train, val, level, seed) -> dict:
        X = np.concatenate([v.frames for v in train]).astype(np.float64)  # (sum T, D)
        self.mu, self.sd = X.mean(0), X.std(0) + 1e-6
        self.pca = pca_basis((X - self.mu) / self.sd, self.pca_dim, seed).T  # (D, k)
        if not self.select:
            return {"k": self.k}
        return select_k(self, val, level)

    def features(self, video: EventVideo) -> np.ndarray:
        """The video's frames (T, pca_dim) in the space the change points are found in."""
        if self.pca is None:
            raise ValueError(f"{self.name} must be fitted first")
        return video_features((video.frames - self.mu) / self.sd, self.centre, self.pca)

    def predict_ends(self, video: EventVideo) -> list[int]:
        k = self.k_of(video) if self.k_of is not None else self.k
        return change_point_ends(self.features(video), int(k), self.min_len)
