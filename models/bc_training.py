"""Fitting a BC policy (or the inverse-dynamics model Omega) to a few demonstrations.

Demonstrations enter as arrays: frames (N, S, S, 3) uint8, proprio (N, P), actions (N, A); the
episode boundaries matter only for Omega's (t, t+1) pairs. Normalisation statistics come from the
demos and are stored with the checkpoint.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from tqdm import tqdm

from models.bc_policy import BCPolicy
from models.robogpt import InverseDynamics, RoboGPT
from models.train_engine import TrainEngine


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


def random_shift(x: torch.Tensor, pad: int, gen: torch.Generator) -> torch.Tensor:
    """DrQ-style augmentation: replicate-pad by `pad` and crop back at a random offset per image."""
    if pad <= 0:
        return x
    n, _, h, w = x.shape
    padded = F.pad(x, (pad, pad, pad, pad), mode="replicate")  # (N, 3, H+2p, W+2p)
    dx = torch.randint(0, 2 * pad + 1, (n,), generator=gen)
    dy = torch.randint(0, 2 * pad + 1, (n,), generator=gen)
    return torch.stack([padded[i, :, dy[i]: dy[i] + h, dx[i]: dx[i] + w] for i in range(n)])


@torch.no_grad()
def precompute(fn, images: torch.Tensor, copies: int, pad: int, gen: torch.Generator, batch: int = 64) -> torch.Tensor:
    """fn over `copies` augmented versions of every image (copy 0 unshifted): (copies, N, ...)."""
    out = []
    for c in range(copies):
        xs = images if c == 0 else random_shift(images, pad, gen)
        out.append(torch.cat([fn(xs[i: i + batch]) for i in range(0, len(xs), batch)]))
    return torch.stack(out)


def train_bc(policy: BCPolicy, frames: np.ndarray, proprio: np.ndarray | None, actions: np.ndarray,
             steps: int, batch_size: int, lr: float, backbone_lr: float, weight_decay: float, shift: int,
             aug_copies: int, seed: int, desc: str = "bc") -> list[float]:
    """Fit normalised actions with MSE; returns the loss of every step. The backbone is trained
    jointly except its frozen prefix, whose outputs are precomputed over `aug_copies` shifts."""
    torch.manual_seed(seed)
    gen = torch.Generator().manual_seed(seed)
    images = to_float(frames)
    y = torch.from_numpy(actions.astype(np.float32))
    p = None if proprio is None else torch.from_numpy(proprio.astype(np.float32))
    engine = TrainEngine()
    policy.to(engine.device).train()
    prefix = lambda x: policy.prefix(engine.to_device(x))  # noqa: E731
    cached = precompute(prefix, images, aug_copies, shift, gen) if policy.has_frozen_prefix else None
    head = list(policy.norm.parameters()) + list(policy.head.parameters())
    head_ids = {id(q) for q in head}
    body = [q for q in policy.parameters() if q.requires_grad and id(q) not in head_ids]
    groups = [{"params": head, "lr": lr}] + ([{"params": body, "lr": backbone_lr}] if body else [])
    objective, opt = engine.prepare(_BCObjective(policy), torch.optim.AdamW(groups, weight_decay=weight_decay))
    part = engine.part(batch_size)
    losses = []
    bar = tqdm(range(steps), desc=desc, unit="step", leave=False, disable=not engine.is_main)
    for _ in bar:
        # the global batch is drawn identically on every process; each trains on its slice
        idx = torch.randint(0, len(y), (batch_size,), generator=gen)
        if cached is not None:
            copy = torch.randint(0, aug_copies, (batch_size,), generator=gen)
            x = cached[copy, idx]
        else:
            x = random_shift(images[idx], shift, gen)
        q = None if p is None else engine.to_device(p[idx][part.slice])
        loss = objective(engine.to_device(x[part.slice]), q, engine.to_device(y[idx][part.slice]))
        losses.append(engine.step(loss, opt, part))
        if len(losses) % 20 == 0:
            bar.set_postfix(loss=f"{np.mean(losses[-20:]):.4f}")
    engine.release()
    policy.cpu().eval()
    return losses


def train_inverse_dynamics(omega: InverseDynamics, predictor: RoboGPT, frames: list[np.ndarray],
                           proprio: list[np.ndarray] | None, actions: list[np.ndarray], steps: int,
                           batch_size: int, lr: float, weight_decay: float, shift: int, aug_copies: int,
                           seed: int, desc: str = "idm") -> list[float]:
    """Fit Omega(h(x_t), h(x_{t+1})) -> a_t on the demos' consecutive frame pairs; h (the
    predictor's encoder) stays frozen, its embeddings precomputed over `aug_copies` shifts."""
    torch.manual_seed(seed)
    gen = torch.Generator().manual_seed(seed)
    engine = TrainEngine()
    encoder = predictor.encoder.to(engine.device).eval()
    z = [precompute(lambda x: encoder(engine.to_device(x)), to_float(f), aug_copies, shift, gen)
         for f in frames]  # each (C, T, emb)
    z_t = torch.cat([e[:, :-1] for e in z], 1)  # (C, N, emb): the last frame has no successor
    z_next = torch.cat([e[:, 1:] for e in z], 1)
    y = torch.from_numpy(np.concatenate([a[:-1] for a in actions]).astype(np.float32))
    p = None if proprio is None else torch.from_numpy(np.concatenate([q[:-1] for q in proprio]).astype(np.float32))
    model, opt = engine.prepare(omega, torch.optim.AdamW(omega.parameters(), lr=lr, weight_decay=weight_decay))
    part = engine.part(batch_size)
    omega.train()
    losses = []
    for _ in tqdm(range(steps), desc=desc, unit="step", leave=False, disable=not engine.is_main):
        idx = torch.randint(0, len(y), (batch_size,), generator=gen)
        c = torch.randint(0, aug_copies, (batch_size,), generator=gen)
        i, c = idx[part.slice], c[part.slice]  # this process's slice of the global batch
        pred = model(*engine.to_device((z_t[c, i], z_next[c, i], None if p is None else p[i])))
        losses.append(engine.step(F.mse_loss(pred, engine.to_device(y[i])), opt, part))
    engine.release()
    omega.cpu().eval()
    predictor.cpu()
    return losses
