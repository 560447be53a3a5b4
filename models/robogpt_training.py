"""Training RoboGPT's future predictor on video episodes: random windows, validation MSE per
epoch, the best checkpoint kept, resumable from the last epoch."""

from __future__ import annotations

import hashlib
import json
import logging
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from models.checkpoint_io import load_checkpoint, save_checkpoint
from models.robogpt import RoboGPT, RoboGPTConfig
from models.train_engine import TrainEngine

log = logging.getLogger(__name__)


def to_float(frames: np.ndarray) -> torch.Tensor:
    """(..., S, S, 3) uint8 -> (..., 3, S, S) float in [0, 1]."""
    x = torch.from_numpy(np.ascontiguousarray(frames)).float().div_(255.0)
    return x.movedim(-1, -3)


class WindowSampler:
    """Windows (K past frames, H future frames) of episodes, starts uniform over all valid starts."""

    def __init__(self, episodes: list[np.ndarray], texts: list[np.ndarray], n_past: int, n_future: int):
        self.episodes, self.texts, self.k, self.h = episodes, texts, n_past, n_future
        # valid t (the last past frame): k-1 <= t <= T-1-h
        self.starts = [(e, t) for e, f in enumerate(episodes) for t in range(n_past - 1, len(f) - n_future)]
        if not self.starts:
            raise ValueError(f"no episode is long enough for {n_past} past + {n_future} future frames")

    def batch(self, rng: np.random.Generator, size: int, n_targets: int | None = None,
              picks: np.ndarray | None = None) -> dict[str, torch.Tensor]:
        """A batch of windows; `n_targets` of the H future frames per window (all when None)."""
        picks = rng.integers(len(self.starts), size=size) if picks is None else picks
        n_t = self.h if n_targets is None else min(n_targets, self.h)
        past, future, index, text = [], [], [], []
        for p in picks:
            e, t = self.starts[int(p)]
            f = self.episodes[e]
            j = np.arange(self.h) if n_t == self.h else np.sort(rng.choice(self.h, n_t, replace=False))
            past.append(f[t - self.k + 1: t + 1])          # (K, S, S, 3)
            future.append(f[t + 1 + j])                   # (H', S, S, 3)
            index.append(j)
            text.append(self.texts[e])
        return {"past": to_float(np.stack(past)), "future": to_float(np.stack(future)),
                "future_index": torch.from_numpy(np.stack(index)).long(),
                "text": torch.from_numpy(np.stack(text)).float()}


def config_fingerprint(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()[:16]


def train_robogpt(cfg: RoboGPTConfig, train: WindowSampler, val: WindowSampler, ckpt_dir: str | Path,
                  epochs: int, steps_per_epoch: int, batch_size: int, lr: float, weight_decay: float,
                  max_decoded_frames: int | None, val_windows: int, seed: int, desc: str,
                  extra_meta: dict | None = None) -> dict:
    """Train (or resume from `<ckpt_dir>/last`) and keep the best-by-validation model in
    `<ckpt_dir>/best`. Returns the history {epoch, train_mse, val_mse, seconds}."""
    ckpt_dir = Path(ckpt_dir)
    run_cfg = {"model": asdict(cfg), "epochs": epochs, "steps_per_epoch": steps_per_epoch, "batch_size": batch_size,
               "lr": lr, "weight_decay": weight_decay, "max_decoded_frames": max_decoded_frames, "seed": seed,
               "n_train_windows": len(train.starts), "n_val_windows": len(val.starts)}
    fingerprint = config_fingerprint(run_cfg)
    torch.manual_seed(seed)
    model = RoboGPT(cfg)
    opt = torch.optim.AdamW(model.parameters(), lr=lr, weight_decay=weight_decay)
    history: list[dict] = []
    start_epoch, best = 0, float("inf")
    if (ckpt_dir / "last" / "meta.json").exists():
        tensors, meta, opt_state = load_checkpoint(ckpt_dir / "last", with_optimizer=True)
        if meta.get("fingerprint") == fingerprint and opt_state is not None:
            model.load_state_dict(tensors)
            opt.load_state_dict(opt_state)
            history, start_epoch, best = meta["history"], meta["epoch"] + 1, meta["best_val_mse"]
            log.info("%s: resuming after epoch %d", desc, meta["epoch"])
        else:
            log.info("%s: checkpoint in %s is for another config; starting clean", desc, ckpt_dir)
    val_rng = np.random.default_rng(seed + 1)
    val_picks = val_rng.integers(len(val.starts), size=val_windows)
    engine = TrainEngine()  # data-parallel under `accelerate launch`; only the main process writes
    start_epoch = engine.agree(start_epoch, "the epoch to resume from")
    net, opt = engine.prepare(model, opt)
    part = engine.part(batch_size)
    for epoch in range(start_epoch, epochs):
        t0 = time.time()
        rng = np.random.default_rng([seed, epoch])  # resuming gives the same windows as an unbroken run
        model.train()
        losses = []
        bar = tqdm(range(steps_per_epoch), desc=f"{desc} epoch {epoch + 1}/{epochs}", unit="step", leave=False,
                   disable=not engine.is_main)
        for _ in bar:
            batch = train.batch(rng, batch_size, max_decoded_frames)  # the same global batch on every process
            loss, metrics = net(engine.to_device({k: v[part.slice] for k, v in batch.items()}))
            engine.step(loss, opt, part, model.parameters(), clip=1.0)
            losses.append(engine.mean(metrics["mse"], part))
            bar.set_postfix(mse=f"{np.mean(losses[-20:]):.4f}")
        val_mse = evaluate_mse(model, val, val_picks, batch_size, engine)
        history.append({"epoch": epoch + 1, "train_mse": float(np.mean(losses)), "val_mse": val_mse,
                        "seconds": round(time.time() - t0, 2)})
        log.info("%s epoch %d: train mse %.5f, val mse %.5f", desc, epoch + 1, history[-1]["train_mse"], val_mse)
        meta = {"kind": "robogpt", "config": asdict(cfg), "fingerprint": fingerprint, "epoch": epoch,
                "history": history, "best_val_mse": min(best, val_mse), **(extra_meta or {})}
        if val_mse < best:
            best = val_mse
            if engine.is_main:
                save_checkpoint(ckpt_dir / "best", model.state_dict(), {**meta, "best_epoch": epoch + 1})
        if engine.is_main:
            save_checkpoint(ckpt_dir / "last", model.state_dict(), meta, optimizer=opt.state_dict())
        engine.wait()
    engine.release()
    return {"history": history, "best_val_mse": best, "fingerprint": fingerprint}


@torch.no_grad()
def evaluate_mse(model: RoboGPT, val: WindowSampler, picks: np.ndarray, batch_size: int,
                 engine: TrainEngine | None = None) -> float:
    """Pixel MSE over all H predicted frames of fixed validation windows (every process computes
    the same value)."""
    model.eval()
    rng = np.random.default_rng(0)
    total, n = 0.0, 0
    for i in range(0, len(picks), batch_size):
        b = val.batch(rng, 0, None, picks=picks[i: i + batch_size])
        if engine is not None:
            b = engine.to_device(b)
        z = model.predict(b["past"], b["text"])  # (B, H, emb)
        frames = model.decoder(z.flatten(0, 1)).view_as(b["future"])
        total += float(((frames - b["future"]) ** 2).mean()) * len(b["past"])
        n += len(b["past"])
    return total / max(n, 1)


def load_robogpt(folder: str | Path) -> tuple[RoboGPT, dict]:
    tensors, meta, _ = load_checkpoint(folder)
    model = RoboGPT(RoboGPTConfig(**meta["config"]))
    model.load_state_dict(tensors)
    return model.eval(), meta
