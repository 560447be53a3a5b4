"""Training and inference for SHERLock on EventVideos: batching, PCA input space, checkpoints.

`train_sherlock(cfg, train, val, ckpt_dir, ...)` trains with Adam, reports validation loss per
epoch, keeps the best state (by validation loss) and resumes from `ckpt_dir/last.safetensors`
when a run with the same config was interrupted. Checkpoints are safetensors (weights) plus
JSON (config, epoch, history); optimizer state is saved with torch.save and loaded with
`weights_only=True`.
"""

from __future__ import annotations

import json
import logging
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from models.checkpoint_io import save_tensor_file
from models.event_video import EventVideo
from models.sherlock import Sherlock, SherlockConfig
from models.train_engine import TrainEngine

log = logging.getLogger(__name__)


class FrameSpace:
    """PCA (fitted on training frames) then per-dimension standardisation: (T, D) -> (T, k)."""

    def __init__(self, videos: list[EventVideo], dim: int, seed: int = 0):
        X = np.concatenate([v.frames for v in videos]).astype(np.float64)
        self.mean = X.mean(0)
        k = min(dim, X.shape[1], len(X))
        rng = np.random.default_rng(seed)
        sample = X[rng.choice(len(X), size=min(len(X), 20000), replace=False)] - self.mean
        _, _, vt = np.linalg.svd(sample, full_matrices=False)
        self.components = vt[:k]  # (k, D)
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


def make_batch(videos: list[EventVideo], space: FrameSpace, n_frames: int | None = None) -> dict[str, torch.Tensor]:
    fr = [space.frames(v, n_frames) for v in videos]
    wd = [space.words(v) for v in videos]
    T, L = max(len(f) for f in fr), max(len(w) for w in wd)
    frames = np.zeros((len(videos), T, fr[0].shape[1]), np.float32)
    words = np.zeros((len(videos), L, wd[0].shape[1]), np.float32)
    for i, (f, w) in enumerate(zip(fr, wd, strict=True)):
        frames[i, : len(f)], words[i, : len(w)] = f, w
    return {"frames": torch.from_numpy(frames), "frame_len": torch.tensor([len(f) for f in fr]),
            "words": torch.from_numpy(words), "word_len": torch.tensor([len(w) for w in wd])}


def load_sherlock(path: str | Path) -> Sherlock:
    """A model from a checkpoint written by train_sherlock (no code is unpickled)."""
    from safetensors.torch import load_file

    path = Path(path)
    meta = json.loads(path.with_suffix(".json").read_text())
    model = Sherlock(SherlockConfig(**meta["config"]))
    model.load_state_dict(load_file(str(path)))
    return model.eval()


def train_sherlock(cfg: SherlockConfig, train: list[EventVideo], val: list[EventVideo], space: FrameSpace,
                   ckpt_dir: str | Path, epochs: int, batch_size: int, lr: float, seed: int,
                   n_frames: int | None = None, desc: str = "sherlock") -> tuple[Sherlock, dict]:
    """Train (or resume) one model; returns the best-by-validation model and its history."""
    ckpt_dir = Path(ckpt_dir)
    torch.manual_seed(seed)
    model = Sherlock(cfg)
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    run_key = {"config": asdict(cfg), "epochs": epochs, "batch_size": batch_size, "lr": lr, "seed": seed,
               "n_frames": n_frames, "train": [v.episode_index for v in train]}
    history, start = {"train_loss": [], "val_loss": []}, 0
    last = ckpt_dir / "last.safetensors"
    if last.exists():
        meta = json.loads(last.with_suffix(".json").read_text())
        if meta.get("run_key") == run_key:
            from safetensors.torch import load_file

            model.load_state_dict(load_file(str(last)))
            opt.load_state_dict(torch.load(ckpt_dir / "optimizer.pt", map_location="cpu", weights_only=True))
            torch.set_rng_state(torch.load(ckpt_dir / "rng.pt", map_location="cpu", weights_only=True))
            history, start = meta["history"], meta["epoch"]
            log.info("%s: resuming at epoch %d", desc, start)
    engine = TrainEngine()  # data-parallel under `accelerate launch`; only the main process writes
    start = engine.agree(start, "the epoch to resume from")
    net, opt = engine.prepare(model, opt)
    val_batch = engine.to_device(make_batch(val, space, n_frames))
    best = min(history["val_loss"]) if history["val_loss"] else float("inf")
    bar = tqdm(range(start, epochs), desc=desc, unit="epoch", leave=False, disable=not engine.is_main)
    for epoch in bar:
        model.train()
        order = np.random.default_rng([seed, epoch]).permutation(len(train))  # the same after a resume
        losses = []
        for b in range(0, len(order), batch_size):
            videos = [train[i] for i in order[b : b + batch_size]]  # the global batch, on every process
            part = engine.part(len(videos))
            loss, _ = net(engine.to_device(make_batch(videos[part.slice], space, n_frames)))
            losses.append(engine.step(loss, opt, part, model.parameters(), clip=1.0))
        model.eval()
        with torch.no_grad(), engine.autocast():
            val_loss = float(model(val_batch)[0])
        history["train_loss"].append(float(np.mean(losses)))
        history["val_loss"].append(val_loss)
        bar.set_postfix(train=f"{np.mean(losses):.3f}", val=f"{val_loss:.3f}")
        meta = {"config": asdict(cfg), "run_key": run_key, "epoch": epoch + 1, "history": history}
        if engine.is_main:
            if val_loss < best:
                save_tensor_file(ckpt_dir / "best.safetensors", model.state_dict(), meta)
            save_tensor_file(last, model.state_dict(), meta)
            torch.save(opt.state_dict(), ckpt_dir / "optimizer.pt")
            torch.save(torch.get_rng_state(), ckpt_dir / "rng.pt")
        best = min(best, val_loss)
        engine.wait()
    engine.release()
    return load_sherlock(ckpt_dir / "best.safetensors"), history


def predict_ends(model: Sherlock, video: EventVideo, space: FrameSpace, n_frames: int | None = None) -> dict:
    """Predicted event end frames per level, on the video's own frame indices."""
    b = make_batch([video], space, n_frames)
    L = int(b["frame_len"][0])
    seg = model.segment(b["frames"][0], L, b["words"][0], int(b["word_len"][0]))
    scale = video.length / L  # back to full-length frame indices when frames were subsampled
    return {k: sorted({min(video.length, max(1, int(round(e * scale)))) for e in v} | {video.length})
            for k, v in seg.items()}
