"""Training RoboGPT's future predictor on video episodes: random windows, validation MSE per
epoch, the best checkpoint kept, resumable from the last epoch."""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from models.core.checkpoint_io import load_checkpoint, save_checkpoint
from models.core.image_augment import random_shift
from models.core.train_curves import CurveLog
from models.core.train_engine import TrainConfig, TrainEngine, fit, is_main_process
from models.robogpt.model import RoboGPT, RoboGPTConfig

log = logging.getLogger(__name__)


def to_float(frames: np.ndarray) -> torch.Tensor:
    """(..., S, S, 3) uint8 -> (..., 3, S, S) float in [0, 1]."""
    x = torch.from_numpy(np.ascontiguousarray(frames)).float().div_(255.0)
    return x.movedim(-1, -3)


class WindowSampler:
    """Windows (K past frames, H future frames, `stride` frames apart) of episodes, starts uniform
    over all valid starts. With `horizon_weights` (H,), each target frame's loss weight comes along."""

    def __init__(
        self,
        episodes: list[np.ndarray],
        texts: list[np.ndarray],
        n_past: int,
        n_future: int,
        stride: int = 1,
        horizon_weights: np.ndarray | None = None,
    ):
        if stride < 1:
            raise ValueError(f"frame stride {stride}: must be >= 1")
        self.episodes, self.texts, self.k, self.h, self.stride = episodes, texts, n_past, n_future, stride
        self.horizon_weights = horizon_weights
        # valid t (the last past frame): (k-1) s <= t <= T-1-h s
        lo, hi = (n_past - 1) * stride, n_future * stride
        self.starts = [(e, t) for e, f in enumerate(episodes) for t in range(lo, len(f) - hi)]
        if not self.starts:
            raise ValueError(
                f"no episode is long enough for {n_past} past + {n_future} future frames at stride {stride}"
            )

    def with_weights(self, weights: np.ndarray | None) -> WindowSampler:
        """The same windows, with per-horizon loss weights (H,)."""
        return WindowSampler(self.episodes, self.texts, self.k, self.h, self.stride, weights)

    def batch(
        self,
        rng: np.random.Generator,
        size: int,
        n_targets: int | None = None,
        picks: np.ndarray | None = None,
    ) -> dict[str, torch.Tensor]:
        """A batch of windows; `n_targets` of the H future frames per window (all when None)."""
        picks = rng.integers(len(self.starts), size=size) if picks is None else picks
        n_t = self.h if n_targets is None else min(n_targets, self.h)
        s = self.stride
        past, future, index, text = [], [], [], []
        for p in picks:
            e, t = self.starts[int(p)]
            f = self.episodes[e]
            j = np.arange(self.h) if n_t == self.h else np.sort(rng.choice(self.h, n_t, replace=False))
            past.append(f[t - (self.k - 1) * s : t + 1 : s])  # (K, S, S, 3)
            future.append(f[t + s * (1 + j)])  # (H', S, S, 3)
            index.append(j)
            text.append(self.texts[e])
        out = {
            "past": to_float(np.stack(past)),
            "future": to_float(np.stack(future)),
            "future_index": torch.from_numpy(np.stack(index)).long(),
            "text": torch.from_numpy(np.stack(text)).float(),
        }
        if self.horizon_weights is not None:
            out["weight"] = torch.from_numpy(np.asarray(self.horizon_weights, np.float32))[
                out["future_index"]
            ]
        return out


def shifted(batch: dict[str, torch.Tensor], pad: int, gen: torch.Generator) -> dict[str, torch.Tensor]:
    """The batch with every past and future frame random-shifted by up to `pad` pixels, each its own."""
    out = dict(batch)
    for key in ("past", "future"):
        x = batch[key]  # (B, N, 3, S, S)
        out[key] = random_shift(x.flatten(0, 1), pad, gen).view_as(x)
    return out


def copy_last_weights(sampler: WindowSampler, seed: int, n: int = 512) -> np.ndarray:
    """Per-horizon loss weights (H,), mean 1: the inverse of copy-last-frame's pixel MSE at each
    horizon on `n` seeded windows, so that every horizon counts by its error relative to copying
    (the gate's ratio) rather than by its raw error, which grows with the horizon."""
    b = sampler.batch(np.random.default_rng([seed, 7]), n)
    copy = ((b["past"][:, -1:] - b["future"]) ** 2).mean((0, 2, 3, 4)).double().numpy()  # (H,)
    w = 1.0 / np.maximum(copy, 1e-12)
    return w / w.mean()


@dataclass
class RoboGPTTraining:
    """One RoboGPT pretraining run (the model config is a RoboGPTConfig)."""

    epochs: int
    steps_per_epoch: int
    batch_size: int  # the global batch
    lr: float  # AdamW
    weight_decay: float
    max_decoded_frames: int | None  # decode at most this many target frames per window (None: all)
    val_windows: int  # fixed validation windows (seeded by seed + 1)
    seed: int
    patience: int | None = None  # early stopping on the validation MSE
    horizon_weighting: str | None = None  # None: plain MSE | "copy_last": weights from copy_last_weights
    desc: str = "robogpt"
    curves: CurveLog | None = None  # per-epoch train_mse / val_mse as DVC plot files
    shift: int = 0  # random-shift augmentation of every training frame (pixels, each frame its own)


def train_robogpt(
    cfg: RoboGPTConfig,
    train: WindowSampler,
    val: WindowSampler,
    ckpt_dir: str | Path,
    run: RoboGPTTraining,
    extra_meta: dict | None = None,
) -> dict:
    """Train (or resume from `<ckpt_dir>/last`, or extend to more epochs) through `fit`, keeping the
    best-by-validation model in `<ckpt_dir>/best`. Returns {"history": [{epoch, train_mse, val_mse,
    seconds}], "best_val_mse"}."""
    run_key = {
        "model": asdict(cfg),
        "steps_per_epoch": run.steps_per_epoch,
        "batch_size": run.batch_size,
        "lr": run.lr,
        "weight_decay": run.weight_decay,
        "max_decoded_frames": run.max_decoded_frames,
        "seed": run.seed,
        "n_train_windows": len(train.starts),
        "n_val_windows": len(val.starts),
        "frame_stride": train.stride,
        "horizon_weighting": run.horizon_weighting,
        "shift": run.shift,
    }
    if run.horizon_weighting not in (None, "copy_last"):
        raise ValueError(f"unknown horizon_weighting {run.horizon_weighting!r} (null | copy_last)")
    weights = copy_last_weights(train, run.seed) if run.horizon_weighting == "copy_last" else None
    train = train.with_weights(weights)
    torch.manual_seed(run.seed)
    model = RoboGPT(cfg)
    opt = torch.optim.AdamW(model.parameters(), lr=run.lr, weight_decay=run.weight_decay)
    val_picks = validation_picks(val, run.seed, run.val_windows)

    def train_epoch(epoch, net, opt, engine):
        rng = np.random.default_rng([run.seed, epoch])  # resuming gives the same windows as an unbroken run
        gen = torch.Generator().manual_seed(int(rng.integers(2**31)))  # the shifts of this epoch
        part = engine.part(run.batch_size)
        losses = []
        bar = tqdm(
            range(run.steps_per_epoch),
            desc=f"{run.desc} epoch {epoch + 1}/{run.epochs}",
            unit="step",
            leave=False,
            disable=not engine.is_main,
        )
        for _ in bar:
            batch = train.batch(
                rng, run.batch_size, run.max_decoded_frames
            )  # the same global batch on every process
            if run.shift:
                batch = shifted(batch, run.shift, gen)
            loss, metrics = net(engine.to_device({k: v[part.slice] for k, v in batch.items()}))
            engine.step(loss, opt, part, model.parameters(), clip=1.0)
            model.update_target()  # the latent loss's EMA target (a no-op for the other losses)
            losses.append(engine.mean(metrics["mse"], part))
            bar.set_postfix(mse=f"{np.mean(losses[-20:]):.4f}")
        return {"train_mse": float(np.mean(losses))}

    latent = cfg.loss == "latent"

    def validate(model, engine):
        out = {"val_mse": evaluate_mse(model, val, val_picks, run.batch_size, engine)}
        if latent:  # the objective itself on the validation windows: the decoder is only a monitor
            out["val_align"] = evaluate_align(model, val, val_picks, run.batch_size, engine)
        log.info("%s: %s", run.desc, " ".join(f"{k} {v:.5f}" for k, v in out.items()))
        return out

    result = fit(
        model,
        opt,
        TrainConfig(
            run.epochs,
            monitor=monitor_of(cfg),
            patience=run.patience,
            ckpt_dir=ckpt_dir,
            desc=run.desc,
            progress=False,
            curves=run.curves,
        ),
        train_epoch,
        validate,
        run_key=run_key,
        meta={
            "kind": "robogpt",
            "config": asdict(cfg),
            "frame_stride": train.stride,
            "horizon_weights": None if weights is None else [round(float(w), 6) for w in weights],
            **(extra_meta or {}),
        },
    )
    if result.start_epoch:
        log.info("%s: resumed after epoch %d", run.desc, result.start_epoch)
    if monitor_of(cfg) is None and is_main_process():  # no validation choice: the final weights are used
        tensors, meta, _ = load_checkpoint(Path(ckpt_dir) / "last")
        save_checkpoint(Path(ckpt_dir) / "best", tensors, {**meta, "best_epoch": meta["epoch"]})
    best = result.best if monitor_of(cfg) else None
    return {"history": result.history, "best_val_mse": best, "monitor": monitor_of(cfg)}


def monitor_of(cfg: RoboGPTConfig) -> str | None:
    """The validation quantity that picks the best epoch and stops training: the decoded frames' pixel
    MSE, or None under `latent` (all epochs, the last weights kept). The latent loss has no fixed
    validation target: its alignment to the moving EMA target rises as h spreads (0.15 after one
    epoch, 0.42 after five, measured), and the monitoring decoder's MSE stays flat at copy-last-frame's,
    so neither says when h is best; the epoch count was chosen on the gate (stage bc_gate)."""
    return None if cfg.loss == "latent" else "val_mse"


@torch.no_grad()
def evaluate_align(
    model: RoboGPT, val: WindowSampler, picks: np.ndarray, batch_size: int, engine: TrainEngine | None = None
) -> float:
    """The latent loss's alignment (2 - 2 cos between predicted and EMA-target embeddings), over all
    H future frames of fixed validation windows."""
    model.eval()
    rng = np.random.default_rng(0)
    total, n = 0.0, 0
    for i in range(0, len(picks), batch_size):
        b = val.batch(rng, 0, None, picks=picks[i : i + batch_size])
        if engine is not None:
            b = engine.to_device(b)
        pred = model.predict(b["past"], b["text"])  # (B, H, emb)
        target = model.target_encoder(b["future"].flatten(0, 1)).view_as(pred)
        total += float((2.0 - 2.0 * torch.nn.functional.cosine_similarity(pred, target, dim=-1)).sum())
        n += pred.shape[0] * pred.shape[1]
    return total / max(n, 1)


def validation_picks(val: WindowSampler, seed: int, n: int) -> np.ndarray:
    """The fixed validation windows of a run with this seed (indices into `val.starts`)."""
    return np.random.default_rng(seed + 1).integers(len(val.starts), size=n)


@torch.no_grad()
def horizon_mse(
    model: RoboGPT, val: WindowSampler, picks: np.ndarray, batch_size: int, engine: TrainEngine | None = None
) -> dict[str, np.ndarray]:
    """Pixel MSE per horizon (H,) on fixed validation windows, of the model ("model") and of copying the
    last input frame ("copy_last_frame"), on the same windows (every process computes the same)."""
    model.eval()
    rng = np.random.default_rng(0)
    total, copy, n = 0.0, 0.0, 0
    for i in range(0, len(picks), batch_size):
        b = val.batch(rng, 0, None, picks=picks[i : i + batch_size])
        if engine is not None:
            b = engine.to_device(b)
        frames = model.frames(model.predict(b["past"], b["text"]), b["past"][:, -1])  # (B, H, 3, S, S)
        total = total + ((frames - b["future"]) ** 2).mean((2, 3, 4)).sum(0).double().cpu().numpy()  # (H,)
        copy = copy + ((b["past"][:, -1:] - b["future"]) ** 2).mean((2, 3, 4)).sum(0).double().cpu().numpy()
        n += len(b["past"])
    return {"model": total / max(n, 1), "copy_last_frame": copy / max(n, 1)}


def evaluate_mse(
    model: RoboGPT, val: WindowSampler, picks: np.ndarray, batch_size: int, engine: TrainEngine | None = None
) -> float:
    """Pixel MSE over all H predicted frames of fixed validation windows."""
    return float(horizon_mse(model, val, picks, batch_size, engine)["model"].mean())


def load_robogpt(folder: str | Path) -> tuple[RoboGPT, dict]:
    tensors, meta, _ = load_checkpoint(folder)
    model = RoboGPT(RoboGPTConfig(**meta["config"]))
    model.load_state_dict(tensors)
    return model.eval(), meta
