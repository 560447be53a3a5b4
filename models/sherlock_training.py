"""Training and inference for SHERLock on EventVideos: batching, PCA input space, checkpoints.

`train_sherlock(cfg, train, val, space, ckpt_dir, SherlockTraining(...))` trains with Adam through
`models.train_engine.fit`: validation loss per epoch, the best state in `ckpt_dir/best`, resume (or
extension to more epochs) from `ckpt_dir/last` (checkpoint_io folders: safetensors weights, JSON
meta, optimiser and RNG state loaded with `weights_only=True`).
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
import torch

from models.checkpoint_io import load_checkpoint
from models.event_video import EventVideo
from models.pca import pca_basis
from models.sherlock import Sherlock, SherlockConfig
from models.train_curves import CurveLog
from models.train_engine import TrainConfig, fit

log = logging.getLogger(__name__)


class FrameSpace:
    """PCA (fitted on training frames) then per-dimension standardisation: (T, D) -> (T, k); with
    `centre`, each video's mean frame is removed first (a per-video offset, such as a kitchen's
    light, then moves no boundary)."""

    def __init__(self, videos: list[EventVideo], dim: int, seed: int = 0, centre: bool = False):
        self.centre = centre
        X = np.concatenate([self._own(v.frames) for v in videos]).astype(np.float64)
        self.mean = X.mean(0)
        k = min(dim, X.shape[1], len(X))
        self.components = pca_basis(X, k, seed)  # (k, D)
        Z = (X - self.mean) @ self.components.T
        self.std = Z.std(0) + 1e-6
        self.word_mean = np.concatenate([v.words for v in videos]).mean(0)
        self.word_std = np.concatenate([v.words for v in videos]).std(0) + 1e-6

    def _own(self, frames: np.ndarray) -> np.ndarray:
        return frames - frames.mean(0, keepdims=True) if self.centre else frames

    def frames(self, v: EventVideo, n_frames: int | None = None) -> np.ndarray:
        x = ((self._own(v.frames) - self.mean) @ self.components.T / self.std).astype(np.float32)
        if n_frames is not None and n_frames < len(x):  # the frame-count ablation: even subsampling
            x = x[np.linspace(0, len(x) - 1, n_frames).round().astype(int)]
        return x

    def words(self, v: EventVideo) -> np.ndarray:
        return ((v.words - self.word_mean) / self.word_std).astype(np.float32)


def make_batch(
    videos: list[EventVideo], space: FrameSpace, n_frames: int | None = None
) -> dict[str, torch.Tensor]:
    """Padded frames (B, T, Df), frame_len (B,), words (B, L, Dw), word_len (B,), sent_ids (B, L)
    (each word's sentence, -1 on padding) and n_sent (B,)."""
    fr = [space.frames(v, n_frames) for v in videos]
    wd = [space.words(v) for v in videos]
    T, L = max(len(f) for f in fr), max(len(w) for w in wd)
    frames = np.zeros((len(videos), T, fr[0].shape[1]), np.float32)
    words = np.zeros((len(videos), L, wd[0].shape[1]), np.float32)
    sent_ids = np.full((len(videos), L), -1, np.int64)
    for i, (f, w, v) in enumerate(zip(fr, wd, videos, strict=True)):
        frames[i, : len(f)], words[i, : len(w)] = f, w
        sent_ids[i, : len(w)] = v.sentence_ids()
    return {
        "frames": torch.from_numpy(frames),
        "frame_len": torch.tensor([len(f) for f in fr]),
        "words": torch.from_numpy(words),
        "word_len": torch.tensor([len(w) for w in wd]),
        "sent_ids": torch.from_numpy(sent_ids),
        "n_sent": torch.tensor([v.n_sentences for v in videos]),
    }


def load_sherlock(folder: str | Path) -> Sherlock:
    """A model from a checkpoint folder written by train_sherlock (no code is unpickled)."""
    tensors, meta, _ = load_checkpoint(folder)
    model = Sherlock(SherlockConfig(**meta["config"]))
    model.load_state_dict(tensors)
    return model.eval()


@dataclass
class SherlockTraining:
    """One SHERLock training run (the model config is a SherlockConfig)."""

    epochs: int
    batch_size: int
    lr: float  # Adam
    seed: int  # model initialisation and the per-epoch order
    n_frames: int | None = None  # frames per video (None: all)
    patience: int | None = None  # early stopping on the validation loss
    desc: str = "sherlock"
    curves: CurveLog | None = None  # per-epoch train_loss / val_loss as DVC plot files


def train_sherlock(
    cfg: SherlockConfig,
    train: list[EventVideo],
    val: list[EventVideo],
    space: FrameSpace,
    ckpt_dir: str | Path | None,
    run: SherlockTraining,
) -> tuple[Sherlock, dict]:
    """Train (or resume, or extend) one model through `fit`; returns the best-by-validation model
    (`<ckpt_dir>/best`; without a folder, kept in memory) and its history {"train_loss": [...],
    "val_loss": [...]}."""
    torch.manual_seed(run.seed)
    model = Sherlock(cfg)
    opt = torch.optim.Adam(model.parameters(), lr=run.lr)
    run_key = {
        "config": asdict(cfg),
        "batch_size": run.batch_size,
        "lr": run.lr,
        "seed": run.seed,
        "n_frames": run.n_frames,
        "train": [v.episode_index for v in train],
    }
    val_batch: dict = {}

    def train_epoch(epoch, net, opt, engine):
        order = np.random.default_rng([run.seed, epoch]).permutation(len(train))  # the same after a resume
        losses = []
        for b in range(0, len(order), run.batch_size):
            videos = [train[i] for i in order[b : b + run.batch_size]]  # the global batch, on every process
            part = engine.part(len(videos))
            batch = engine.to_device(make_batch(videos[part.slice], space, run.n_frames))
            loss, _ = net({**batch, "seed": run.seed * 100003 + epoch * 1009 + b})
            losses.append(engine.step(loss, opt, part, model.parameters(), clip=1.0))
        return {"train_loss": float(np.mean(losses))}

    def validate(model, engine):
        if not val_batch:
            val_batch.update(engine.to_device(make_batch(val, space, run.n_frames)))
        with torch.no_grad(), engine.autocast():
            loss, terms = model(val_batch)
        # the frames' reconstruction by their decoded prototypes: what the boundaries are read from
        return {"val_loss": float(loss), "val_frame_loss": terms["sdtw_S"] + terms.get("sdtw_S_low", 0.0)}

    result = fit(
        model,
        opt,
        TrainConfig(
            run.epochs,
            monitor="val_frame_loss",
            patience=run.patience,
            ckpt_dir=ckpt_dir,
            desc=run.desc,
            curves=run.curves,
        ),
        train_epoch,
        validate,
        run_key=run_key,
        meta={"kind": "sherlock", "config": asdict(cfg)},
    )
    if result.start_epoch:
        log.info("%s: resumed after epoch %d", run.desc, result.start_epoch)
    history = {k: [h[k] for h in result.history] for k in ("train_loss", "val_loss", "val_frame_loss")}
    if ckpt_dir is None:
        return model.eval(), history  # fit loaded the best epoch's weights back
    return load_sherlock(Path(ckpt_dir) / "best"), history


def predict_ends(
    model: Sherlock, video: EventVideo, space: FrameSpace, n_frames: int | None = None, ks=(), adapt=None
) -> dict:
    """Predicted event end frames per level ("high", "low") and at each K in ks, on the video's own
    frame indices, and the readout's "alpha" (models.sherlock.Sherlock.segment)."""
    b = make_batch([video], space, n_frames)
    L, nw = int(b["frame_len"][0]), int(b["word_len"][0])
    seg, alpha = model.segment(b["frames"][0], L, b["words"][0, :nw], b["sent_ids"][0, :nw], ks, adapt)
    scale = video.length / L  # back to full-length frame indices when frames were subsampled
    out: dict = {
        k: sorted({min(video.length, max(1, int(round(e * scale)))) for e in v} | {video.length})
        for k, v in seg.items()
    }
    out["alpha"] = alpha
    return out


def model_config(
    videos: list[EventVideo],
    space: FrameSpace,
    n_high: int,
    lows_per_high: int,
    base: SherlockConfig,
    overrides: dict,
) -> SherlockConfig:
    """The config of one run: n_low = n_high * lows_per_high (three levels, `n_levels: 3`: 2 low per
    mid-level event, as 16 / 8 / 4), input sizes from the data, then `overrides`."""
    three = overrides.get("n_levels") == 3
    return replace(
        base,
        frame_dim=space.components.shape[0],
        word_dim=videos[0].words.shape[1],
        n_high=n_high,
        n_low=n_high * lows_per_high,
        n_mid=n_high * 2 if three else 0,
        **{k: v for k, v in overrides.items() if k != "n_levels" or v != 3},
    )


@dataclass
class SherlockSegmentation:
    """SHERLock as a segmentation method (the `SegmentationBaseline` protocol of
    models/segmentation_baselines.py): `fit` trains one model (early stopping on the validation frame
    loss); `predict_ends` gives its events at K = the video's number of commentary sentences (with
    commentary: one event per sentence; without: the least-squares grouping of the low-level events)
    and `predict(video, ks)` at any other K too. The defaults are the shipped ones (conf/sherlock.yaml;
    a test checks they agree)."""

    with_comment: bool = True
    n_high: int | None = (
        None  # video events of a model that reads its own (None: a training video's most sentences)
    )
    lows_per_high: int = 4  # low-level events per high-level event (children per sentence)
    epochs: int = 80  # at most; stops when the validation loss has not improved for `patience` epochs
    patience: int = 6
    batch_size: int = 16
    lr: float = 0.01  # Adam
    pca_dim: int = 64  # frames are PCA-reduced (fitted on the training frames) and standardised
    centre: bool = True  # each video's mean frame removed first (FrameSpace)
    # prior weights (frames) of the readout's adaptation of the templates to each video's own frames,
    # chosen on the validation videos (models/event_alignment.adapted_segmentation); None: as decoded
    adapt_priors: tuple[float | None, ...] = (None, 0.0, 2.0, 8.0, 32.0)
    model: dict = field(default_factory=dict)  # SherlockConfig overrides (Table 5.1 variants, ablations)
    n_frames: int | None = None  # frames per video (the frame-count ablation; None: all)
    ckpt_dir: str | Path | None = None  # the checkpoint folder (None: kept in memory)
    curves: CurveLog | None = None  # per-epoch curves
    name: str = ""

    def __post_init__(self):
        if not self.name:
            self.name = "sherlock_with_comment" if self.with_comment else "sherlock_without_comment"
        self.net: Sherlock | None = None
        self.space: FrameSpace | None = None
        self.adapt: float | None = None

    def fit(self, train: list[EventVideo], val: list[EventVideo], level: int, seed: int) -> dict:
        """Train the model, then choose the readout's adaptation prior on the validation videos' level
        `level` events (K = the sentences, best mean TW-IoU; ties: the first); returns {"n_high",
        "epochs_run", "best_epoch", "best_val_loss", "best_val_frame_loss", "stopped",
        "train_seconds", "adapt", "val_tw_iou": {prior: score}}."""
        import time

        from models.segmentation_metrics import tw_iou

        self.space = FrameSpace(train, self.pca_dim, seed, self.centre)
        n_high = self.n_high or max(v.n_sentences for v in train)
        base = replace(SherlockConfig(), with_comment=self.with_comment)
        cfg = model_config(train, self.space, n_high, self.lows_per_high, base, self.model)
        t0 = time.time()
        self.net, hist = train_sherlock(
            cfg,
            train,
            val,
            self.space,
            self.ckpt_dir,
            SherlockTraining(
                self.epochs,
                self.batch_size,
                self.lr,
                seed,
                self.n_frames,
                patience=self.patience,
                desc=f"{self.name}/seed{seed}",
                curves=self.curves,
            ),
        )
        best = int(np.argmin(hist["val_frame_loss"]))
        epochs_run = len(hist["val_loss"])
        labelled = [v for v in val if v.gt_ends.get(level)]
        scores = {}
        for prior in self.adapt_priors:
            self.adapt = prior
            scores[str(prior)] = float(
                np.mean([tw_iou(self.predict_ends(v), v.gt_ends[level]) for v in labelled])
            )
        self.adapt = self.adapt_priors[int(np.argmax(list(scores.values())))]
        return {
            "adapt": self.adapt,
            "val_tw_iou": {k: round(v, 4) for k, v in scores.items()},
            "n_high": n_high,
            "epochs_run": epochs_run,
            "best_epoch": best + 1,
            "best_val_loss": round(float(hist["val_loss"][best]), 4),
            "best_val_frame_loss": round(float(hist["val_frame_loss"][best]), 4),
            "stopped": "plateau" if epochs_run < self.epochs else "epoch_cap",
            "train_seconds": round(time.time() - t0, 1),
        }

    def predict(self, video: EventVideo, ks=()) -> dict:
        """{"high": ends at K = the video's sentences, "low": ends, k: ends for each k in ks, "alpha"}."""
        if self.net is None:
            raise ValueError(f"{self.name} must be fitted first")
        k_sent = video.n_sentences
        transcript = self.net.transcript_readout
        out = predict_ends(
            self.net,
            video,
            self.space,
            self.n_frames,
            tuple(ks) + (() if transcript else (k_sent,)),
            self.adapt,
        )
        if not transcript:
            out["high"] = out[k_sent] if k_sent in ks else out.pop(k_sent)
        return out

    def predict_ends(self, video: EventVideo) -> list[int]:
        return self.predict(video)["high"]
