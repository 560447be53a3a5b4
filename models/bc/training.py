"""Fitting a BC policy (or the inverse-dynamics model Omega) to a few demonstrations.

Demonstrations enter as arrays: frames (N, S, S, 3) uint8, proprio (N, P), actions (N, A); the
episode boundaries matter only for Omega's (t, t+1) pairs. Normalisation statistics come from the
demos and are stored with the checkpoint.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F

from models.bc.policy import BCPolicy
from models.core.image_augment import random_shift
from models.core.train_curves import CurveLog
from models.core.train_engine import TrainConfig, TrainEngine, fit
from models.robogpt.model import InverseDynamics, RoboGPT


class _BCObjective(torch.nn.Module):
    """The BC loss as one module, so that a data-parallel wrapper sees every trainable parameter."""

    def __init__(self, policy: BCPolicy):
        super().__init__()
        self.policy = policy

    def forward(self, x: torch.Tensor, proprio: torch.Tensor | None, target: torch.Tensor) -> torch.Tensor:
        # x: (B, 3, S, S) images, or (B, ...) outputs of the frozen prefix; target (B, A) normalised
        return F.mse_loss(self.policy.head_forward(self.policy.body(x), proprio), target)


def norm_stats(x: np.ndarray, floor: float) -> dict[str, list[float]]:
    return {"mean": x.mean(0).tolist(), "std": np.maximum(x.std(0), floor).tolist()}


def normalise(x: np.ndarray, stats: dict) -> torch.Tensor:
    return torch.from_numpy(((x - np.asarray(stats["mean"])) / np.asarray(stats["std"])).astype(np.float32))


def to_float(frames: np.ndarray) -> torch.Tensor:
    """(N, S, S, 3) uint8 -> (N, 3, S, S) float in [0, 1]."""
    return torch.from_numpy(np.ascontiguousarray(frames)).permute(0, 3, 1, 2).float().div_(255.0)


@torch.no_grad()
def precompute(
    fn, images: torch.Tensor, copies: int, pad: int, gen: torch.Generator, batch: int = 64
) -> torch.Tensor:
    """fn over `copies` augmented versions of every image (copy 0 unshifted): (copies, N, ...)."""
    out = []
    for c in range(copies):
        xs = images if c == 0 else random_shift(images, pad, gen)
        out.append(torch.cat([fn(xs[i : i + batch]) for i in range(0, len(xs), batch)]))
    return torch.stack(out)


@dataclass
class BCTraining:
    """One behaviour-cloning (or inverse-dynamics) fit: `steps` AdamW steps on seeded batches."""

    steps: int
    batch_size: int  # the global batch
    lr: float  # the head's (and Omega's) learning rate
    weight_decay: float
    shift: int  # random-shift augmentation, pixels
    aug_copies: int  # precomputed augmented copies of a frozen prefix's outputs
    seed: int
    backbone_lr: float | None = None  # the trained part of the backbone (BC only; None: lr)
    schedule: str = "constant"  # constant | cosine: every learning rate decays to 0 over the steps
    desc: str = "bc"
    curves: CurveLog | None = None  # the loss of every step (or every CurveLog.every-th) as a DVC plot file
    block: int | None = None  # plateau stopping: steps per block (None: exactly `steps` steps)
    patience: int = 3  # stop after this many blocks whose mean loss is not min_delta below the best
    min_delta: float = 0.0  # a block improves when its loss < best - min_delta x the first block's loss


@dataclass
class FitInfo:
    """How a fit ended: the steps it ran, and why it stopped ("plateau" or "max_steps")."""

    steps: int
    stopped: str
    block_losses: list[float]


def lr_factor(run: BCTraining, step: int) -> float:
    """The learning-rate multiplier at 0-based `step` of `run.steps`."""
    if run.schedule == "constant":
        return 1.0
    if run.schedule == "cosine":
        return 0.5 * (1.0 + math.cos(math.pi * step / max(run.steps, 1)))
    raise ValueError(f"unknown BC learning-rate schedule {run.schedule!r} (constant | cosine)")


def plateau_monitor(run: BCTraining):
    """validate() for `fit` over blocks of steps: reports a reference loss that falls only when a
    block's mean loss is below the best so far by at least `min_delta` x the first block's loss (the
    curve's own scale: the fit has plateaued when a block gains less than that share of where it
    started), so `fit`'s patience counts blocks without a meaningful improvement."""
    state = {"ref": float("inf"), "scale": None}

    def feed(block_loss: float) -> dict[str, float]:
        if state["scale"] is None:
            state["scale"] = block_loss
        if block_loss < state["ref"] - run.min_delta * state["scale"]:
            state["ref"] = block_loss
        return {"plateau_ref": state["ref"]}

    return feed


def train_bc(
    policy: BCPolicy,
    frames: np.ndarray | None,
    proprio: np.ndarray | None,
    actions: np.ndarray,
    run: BCTraining,
    features: torch.Tensor | None = None,
) -> tuple[list[float], FitInfo]:
    """Fit normalised actions with MSE through `fit`; returns the loss of every step and how the fit
    ended. The backbone is trained jointly except its frozen prefix, whose outputs are precomputed
    over `aug_copies` shifts, or given as `features` (copies, N, D) (the frozen protocol's cache; copy
    0 unshifted). With `run.block`, training stops at the loss plateau (at most `run.steps`)."""
    torch.manual_seed(run.seed)
    gen = torch.Generator().manual_seed(run.seed)
    y = torch.from_numpy(actions.astype(np.float32))
    p = None if proprio is None else torch.from_numpy(proprio.astype(np.float32))
    engine = TrainEngine()
    policy.to(engine.device).train()
    if features is not None:
        if features.shape[1] != len(y):
            raise ValueError(f"features for {features.shape[1]} frames, actions for {len(y)}")
        cached, images = features, None
        copies = features.shape[0]
    else:
        images = to_float(frames)
        prefix = lambda x: policy.prefix(engine.to_device(x))  # noqa: E731
        cached = (
            precompute(prefix, images, run.aug_copies, run.shift, gen) if policy.has_frozen_prefix else None
        )
        copies = run.aug_copies
    head = list(policy.norm.parameters()) + list(policy.head.parameters())
    head_ids = {id(q) for q in head}
    body = [q for q in policy.parameters() if q.requires_grad and id(q) not in head_ids]
    backbone_lr = run.lr if run.backbone_lr is None else run.backbone_lr
    groups = [{"params": head, "lr": run.lr}] + ([{"params": body, "lr": backbone_lr}] if body else [])
    part = engine.part(run.batch_size)
    base_lrs = [g["lr"] for g in groups]

    losses: list[float] = []

    def step(i, objective, opt, engine):
        for g, lr in zip(opt.param_groups, base_lrs, strict=True):
            g["lr"] = lr * lr_factor(run, i)
        # the global batch is drawn identically on every process; each trains on its slice
        idx = torch.randint(0, len(y), (run.batch_size,), generator=gen)
        if cached is not None:
            copy = torch.randint(0, copies, (run.batch_size,), generator=gen)
            x = cached[copy, idx]
        else:
            x = random_shift(images[idx], run.shift, gen)
        q = None if p is None else engine.to_device(p[idx][part.slice])
        loss = objective(engine.to_device(x[part.slice]), q, engine.to_device(y[idx][part.slice]))
        losses.append(engine.step(loss, opt, part))
        return {"loss": losses[-1]}

    block = run.block or 1
    blocks = -(-run.steps // block)  # ceil

    def block_of(b, objective, opt, engine):
        start = b * block
        for i in range(start, min(start + block, run.steps)):
            step(i, objective, opt, engine)
        return {"loss": float(np.mean(losses[start:]))}

    feed = plateau_monitor(run)
    plateau = run.block is not None
    result = fit(
        _BCObjective(policy),
        torch.optim.AdamW(groups, weight_decay=run.weight_decay),
        TrainConfig(
            blocks,
            monitor="plateau_ref" if plateau else None,
            patience=run.patience if plateau else None,
            keep_best=False,  # the weights at the stop, not those of an earlier block
            desc=run.desc,
            curves=run.curves,
            progress=True,
        ),
        block_of,
        validate=(lambda model, engine: feed(losses_block(losses, block))) if plateau else None,
        engine=engine,
    )
    policy.cpu().eval()
    stopped = "plateau" if result.stopped_early else "max_steps"
    return losses, FitInfo(len(losses), stopped, [h["loss"] for h in result.history])


def losses_block(losses: list[float], block: int) -> float:
    """The mean loss of the last (possibly short) block."""
    tail = len(losses) % block or block
    return float(np.mean(losses[-tail:]))


def train_inverse_dynamics(
    omega: InverseDynamics,
    predictor: RoboGPT,
    frames: list[np.ndarray],
    proprio: list[np.ndarray] | None,
    actions: list[np.ndarray],
    run: BCTraining,
) -> list[float]:
    """Fit Omega(h(x_t), h(x_{t+1})) -> a_t on the demos' consecutive frame pairs through `fit`; h (the
    predictor's encoder) stays frozen, its embeddings precomputed over `aug_copies` shifts."""
    torch.manual_seed(run.seed)
    gen = torch.Generator().manual_seed(run.seed)
    engine = TrainEngine()
    encoder = predictor.encoder.to(engine.device).eval()
    z = [
        precompute(lambda x: encoder(engine.to_device(x)), to_float(f), run.aug_copies, run.shift, gen)
        for f in frames
    ]  # each (C, T, emb)
    z_t = torch.cat([e[:, :-1] for e in z], 1)  # (C, N, emb): the last frame has no successor
    z_next = torch.cat([e[:, 1:] for e in z], 1)
    y = torch.from_numpy(np.concatenate([a[:-1] for a in actions]).astype(np.float32))
    p = (
        None
        if proprio is None
        else torch.from_numpy(np.concatenate([q[:-1] for q in proprio]).astype(np.float32))
    )
    part = engine.part(run.batch_size)

    def step(_, model, opt, engine):
        idx = torch.randint(0, len(y), (run.batch_size,), generator=gen)
        c = torch.randint(0, run.aug_copies, (run.batch_size,), generator=gen)
        i, c = idx[part.slice], c[part.slice]  # this process's slice of the global batch
        pred = model(*engine.to_device((z_t[c, i], z_next[c, i], None if p is None else p[i])))
        return {"loss": engine.step(F.mse_loss(pred, engine.to_device(y[i])), opt, part)}

    result = fit(
        omega,
        torch.optim.AdamW(omega.parameters(), lr=run.lr, weight_decay=run.weight_decay),
        TrainConfig(run.steps, desc=run.desc, curves=run.curves),
        step,
        engine=engine,
    )
    omega.cpu().eval()
    predictor.cpu()
    return [h["loss"] for h in result.history]
