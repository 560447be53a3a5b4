"""Training and inference for SHERLock on EventVideos: batching, PCA input space, checkpoints.

`train_sherlock(cfg, train, val, space, ckpt_dir, SherlockTraining(...))` trains with Adam through
`models.train_engine.fit`: validation loss per epoch, the best state in `ckpt_dir/best`, resume (or
extension to more epochs) from `ckpt_dir/last` (checkpoint_io folders: safetensors weights, JSON
meta, optimiser and RNG state loaded with `weights_only=True`).
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass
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
    """PCA (fitted on training frames) then per-dimension standardisation: (T, D) -> (T, k)."""

    def __init__(self, videos: list[EventVideo], dim: int, seed: int = 0):
        X = np.concatenate([v.frames for v in videos]).astype(np.float64)
        self.mean = X.mean(0)
        k = min(dim, X.shape[1], len(X))
        self.components = pca_basis(X, k, seed)  # (k, D)
        Z = (X - self.mean) @ self.components.T
        self.std = Z.std(0) + 1e-6
        self.word_mean = np.concatenate([v.words for v in videos]).mean(0)
        self.word_std = np.concatenate([v.words for v in videos]).std(0) + 1e-6

    def frames(self, v: EventVideo, n_frames: int | None = None) -> np.ndarray:
        x = ((v.frames - self.mean) @ self.components.T / self.std).astype(np.float32)
        if n_frames is not None and n_frames < len(x):  # the frame-count ablation: even subsampling
            x = x[np.linspace(0, len(x) - 1, n_frames).round().astype(int)]
        return x

    def words(self, v: EventVideo) -> np.ndarray:
        return ((v.words - self.word_mean) / self.word_std).astype(np.float32)


def make_batch(
    videos: list[EventVideo], space: FrameSpace, n_frames: int | None = None
) -> dict[str, torch.Tensor]:
    fr = [space.frames(v, n_frames) for v in videos]
    wd = [space.words(v) for v in videos]
    T, L = max(len(f) for f in fr), max(len(w) for w in wd)
    frames = np.zeros((len(videos), T, fr[0].shape[1]), np.float32)
    words = np.zeros((len(videos), L, wd[0].shape[1]), np.float32)
    for i, (f, w) in enumerate(zip(fr, wd, strict=True)):
        frames[i, : len(f)], words[i, : len(w)] = f, w
    return {
        "frames": torch.from_numpy(frames),
        "frame_len": torch.tensor([len(f) for f in fr]),
        "words": torch.from_numpy(words),
        "word_len": torch.tensor([len(w) for w in wd]),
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
    ckpt_dir: str | Path,
    run: SherlockTraining,
) -> tuple[Sherlock, dict]:
    """Train (or resume, or extend) one model through `fit`; returns the best-by-validation model
    (`<ckpt_dir>/best`) and its history {"train_loss": [...], "val_loss": [...]}."""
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
            loss, _ = net(engine.to_device(make_batch(videos[part.slice], space, run.n_frames)))
            losses.append(engine.step(loss, opt, part, model.parameters(), clip=1.0))
        return {"train_loss": float(np.mean(losses))}

    def validate(model, engine):
        if not val_batch:
            val_batch.update(engine.to_device(make_batch(val, space, run.n_frames)))
        with torch.no_grad(), engine.autocast():
            return {"val_loss": float(model(val_batch)[0])}

    result = fit(
        model,
        opt,
        TrainConfig(
            run.epochs,
            monitor="val_loss",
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
    history = {k: [h[k] for h in result.history] for k in ("train_loss", "val_loss")}
    return load_sherlock(Path(ckpt_dir) / "best"), history


def predict_ends(model: Sherlock, video: EventVideo, space: FrameSpace, n_frames: int | None = None) -> dict:
    """Predicted event end frames per level, on the video's own frame indices."""
    b = make_batch([video], space, n_frames)
    L = int(b["frame_len"][0])
    seg = model.segment(b["frames"][0], L, b["words"][0], int(b["word_len"][0]))
    scale = video.length / L  # back to full-length frame indices when frames were subsampled
    return {
        k: sorted({min(video.length, max(1, int(round(e * scale)))) for e in v} | {video.length})
        for k, v in seg.items()
    }
