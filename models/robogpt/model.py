"""RoboGPT (chapter 7): a language-conditioned future predictor over an image backbone.

    {h(x_{t+j})}_{j=1..H} = Phi({h(x_{t-k})}_{k=0..K-1}, i)

`FrameEncoder` is the backbone h (the representation behaviour cloning reuses); `RoboGPT` is Phi
with a pixel decoder, trained with a pixel-space loss (the experiments) or an embedding-space loss
(eq. 7.1), or a latent loss that cannot collapse (`loss: latent`: eq. 7.1's embedding targets taken
from a slowly moving EMA copy of h, with a variance/covariance floor on the h the policy reads, as
SPR/BYOL/VICReg/V-JEPA); `InverseDynamics` is Omega: (h(x_t), h(x_{t+1})) -> a_t.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn


@dataclass
class RoboGPTConfig:
    image_size: int = 64  # square frames in, square frames out
    emb_dim: int = 256  # size of h(x)
    width: int = 32  # channels of the first conv (doubled at each of the 4 stages)
    text_dim: int = 384  # instruction embedding size (MiniLM)
    n_past: int = 2  # K: input frames
    n_future: int = 1  # H: predicted frames (1: "2 in 1 out", 18: "2 in 18 out")
    d_model: int = 256  # transformer width of Phi
    n_heads: int = 4
    n_layers: int = 2
    dropout: float = 0.0
    # pixel (the experiments) | embedding (eq. 7.1, stop-gradient targets from h itself) | latent (eq.
    # 7.1 with targets from an EMA copy of h, cosine loss, and a variance/covariance floor on h)
    loss: str = "pixel"
    ema: float = 0.99  # latent: target encoder <- ema * target + (1 - ema) * h after every step
    var_weight: float = 1.0  # latent: weight of mean(relu(1 - std(h_d))) over the batch (VICReg's floor)
    cov_weight: float = 0.04  # latent: weight of the squared off-diagonal covariance of h / emb_dim
    # frame: decode the future frame | residual: decode its change from the last input frame (zero at
    # initialisation, so the model starts as copy-last-frame and the static scene costs nothing)
    target: str = "frame"


class FrameEncoder(nn.Module):
    """h: (B, 3, S, S) float in [0, 1] -> (B, emb_dim). Four stride-2 conv stages, GroupNorm."""

    def __init__(self, cfg: RoboGPTConfig):
        super().__init__()
        w, layers, c_in = cfg.width, [], 3
        for i in range(4):
            c_out = w * 2**i
            layers += [
                nn.Conv2d(c_in, c_out, 3, 2, 1),
                nn.GroupNorm(8, c_out),
                nn.GELU(),
                nn.Conv2d(c_out, c_out, 3, 1, 1),
                nn.GroupNorm(8, c_out),
                nn.GELU(),
            ]
            c_in = c_out
        self.convs = nn.Sequential(*layers)
        side = cfg.image_size // 16
        self.proj = nn.Linear(c_in * side * side, cfg.emb_dim)
        self.register_buffer("mean", torch.tensor([0.5, 0.5, 0.5]).view(1, 3, 1, 1), persistent=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.proj(self.convs((x - self.mean) * 2.0).flatten(1))  # (B, C, s, s) -> (B, emb)


class FrameDecoder(nn.Module):
    """(B, emb_dim) -> (B, 3, S, S): the mirror image of FrameEncoder. A frame in [0, 1], or (target
    "residual") a change in [-1, 1] that is exactly zero at initialisation."""

    def __init__(self, cfg: RoboGPTConfig):
        super().__init__()
        w = cfg.width
        self.side, self.c0 = cfg.image_size // 16, w * 8
        self.proj = nn.Linear(cfg.emb_dim, self.c0 * self.side * self.side)
        layers, c_in = [], self.c0
        for i in (2, 1, 0):
            c_out = w * 2**i
            layers += [nn.ConvTranspose2d(c_in, c_out, 4, 2, 1), nn.GroupNorm(8, c_out), nn.GELU()]
            c_in = c_out
        layers += [nn.ConvTranspose2d(c_in, 3, 4, 2, 1)]
        self.deconvs = nn.Sequential(*layers)
        self.residual = cfg.target == "residual"
        if cfg.target not in ("frame", "residual"):
            raise ValueError(f"unknown RoboGPT target {cfg.target!r} (frame | residual)")
        if self.residual:
            nn.init.zeros_(layers[-1].weight)
            nn.init.zeros_(layers[-1].bias)

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        x = self.deconvs(self.proj(z).view(-1, self.c0, self.side, self.side))  # (B, C, s, s) -> (B, 3, S, S)
        return torch.tanh(x) if self.residual else torch.sigmoid(x)


class RoboGPT(nn.Module):
    """Phi over h: past frames + instruction -> H future embeddings (and their decoded frames)."""

    def __init__(self, cfg: RoboGPTConfig):
        super().__init__()
        self.cfg = cfg
        self.encoder = FrameEncoder(cfg)
        self.decoder = FrameDecoder(cfg)
        self.frame_in = nn.Linear(cfg.emb_dim, cfg.d_model)
        self.text_in = nn.Linear(cfg.text_dim, cfg.d_model)
        n_tokens = cfg.n_past + 1 + cfg.n_future
        self.pos = nn.Parameter(torch.randn(n_tokens, cfg.d_model) * 0.02)  # past, text, queries
        layer = nn.TransformerEncoderLayer(
            cfg.d_model,
            cfg.n_heads,
            4 * cfg.d_model,
            cfg.dropout,
            batch_first=True,
            norm_first=True,
            activation="gelu",
        )
        self.transformer = nn.TransformerEncoder(layer, cfg.n_layers, enable_nested_tensor=False)
        self.out = nn.Sequential(nn.LayerNorm(cfg.d_model), nn.Linear(cfg.d_model, cfg.emb_dim))
        if cfg.loss not in ("pixel", "embedding", "latent"):
            raise ValueError(f"unknown RoboGPT loss {cfg.loss!r} (pixel | embedding | latent)")
        if cfg.loss == "latent":  # the stop-gradient target: a slowly moving copy of h, never trained
            self.target_encoder = copy.deepcopy(self.encoder).requires_grad_(False)

    def predict(self, past: torch.Tensor, text: torch.Tensor) -> torch.Tensor:
        """past (B, K, 3, S, S), text (B, text_dim) -> predicted future embeddings (B, H, emb_dim)."""
        b, k = past.shape[:2]
        return self.predict_from(self.encoder(past.flatten(0, 1)).view(b, k, -1), text)

    def predict_from(self, z: torch.Tensor, text: torch.Tensor) -> torch.Tensor:
        """z (B, K, emb) past embeddings, text (B, text_dim) -> future embeddings (B, H, emb)."""
        b, k = z.shape[:2]
        queries = torch.zeros(b, self.cfg.n_future, self.cfg.d_model, device=z.device)
        tokens = (
            torch.cat([self.frame_in(z), self.text_in(text)[:, None], queries], 1) + self.pos
        )  # (B, K+1+H, d)
        return self.out(self.transformer(tokens)[:, k + 1 :])  # (B, H, emb)

    def frames(self, z: torch.Tensor, last: torch.Tensor) -> torch.Tensor:
        """Decoded future frames: z (B, H', emb) predicted embeddings, last (B, 3, S, S) the last input
        frame -> (B, H', 3, S, S) in [0, 1]."""
        out = self.decoder(z.flatten(0, 1)).view(*z.shape[:2], *last.shape[1:])  # (B, H', 3, S, S)
        return (last[:, None] + out).clamp(0.0, 1.0) if self.decoder.residual else out

    def forward(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict[str, float]]:
        """batch: past (B, K, 3, S, S), future (B, H', 3, S, S), future_index (B, H') long in 0..H-1
        (which of the H predicted frames each target is), text (B, text_dim), and optionally weight
        (B, H'): each target frame's weight in the pixel loss (the reported "mse" is unweighted)."""
        if self.cfg.loss == "latent":
            return self._latent_loss(batch)
        pred = self.predict(batch["past"], batch["text"])  # (B, H, emb)
        idx = batch["future_index"]  # (B, H')
        z_hat = torch.gather(pred, 1, idx[..., None].expand(-1, -1, pred.shape[-1]))  # (B, H', emb)
        future = batch["future"]
        last = batch["past"][:, -1]  # (B, 3, S, S)
        if self.cfg.loss == "pixel":
            frames = self.frames(z_hat, last)  # (B, H', 3, S, S)
            per_frame = ((frames - future) ** 2).mean((2, 3, 4))  # (B, H')
            mse = per_frame.mean()
            loss = (per_frame * batch["weight"]).mean() if "weight" in batch else mse
            return loss, {"mse": float(mse.detach())}
        if self.cfg.loss == "embedding":
            with torch.no_grad():
                target = self.encoder(future.flatten(0, 1)).view_as(z_hat)  # (B, H', emb)
            loss = F.mse_loss(z_hat, target)
            frames = self.frames(z_hat.detach(), last)
            rec = F.mse_loss(frames, future)  # trains the decoder only (for monitoring/inference)
            return loss + rec, {"mse": float(rec.detach()), "embedding_mse": float(loss.detach())}
        raise ValueError(f"unknown RoboGPT loss {self.cfg.loss!r} (pixel | embedding | latent)")

    def _latent_loss(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict[str, float]]:
        """Predicted h of the future frames against the EMA encoder's (cosine), plus the floor on the
        spread of the online h of the past frames; the pixel decoder learns from the detached
        predictions only (it is the monitor, never a gradient into h or Phi)."""
        past, future, idx = batch["past"], batch["future"], batch["future_index"]
        b, k = past.shape[:2]
        h = self.encoder(past.flatten(0, 1))  # (B*K, emb): the representation the policy reads
        pred = self.predict_from(h.view(b, k, -1), batch["text"])  # (B, H, emb)
        z_hat = torch.gather(pred, 1, idx[..., None].expand(-1, -1, pred.shape[-1]))  # (B, H', emb)
        with torch.no_grad():
            target = self.target_encoder(future.flatten(0, 1)).view_as(z_hat)  # (B, H', emb)
        align = (2.0 - 2.0 * F.cosine_similarity(z_hat, target, dim=-1)).mean()
        var, cov = spread_penalties(h)
        rec = F.mse_loss(self.frames(z_hat.detach(), past[:, -1]), future)
        loss = align + self.cfg.var_weight * var + self.cfg.cov_weight * cov + rec
        return loss, {
            "mse": float(rec.detach()),
            "align": float(align.detach()),
            "var": float(var.detach()),
            "cov": float(cov.detach()),
        }

    @torch.no_grad()
    def update_target(self) -> None:
        """The EMA step of the latent loss's target encoder (after every optimiser step)."""
        if self.cfg.loss != "latent":
            return
        m = self.cfg.ema
        for t, o in zip(self.target_encoder.parameters(), self.encoder.parameters(), strict=True):
            t.mul_(m).add_(o.detach(), alpha=1.0 - m)

    @torch.no_grad()
    def next_embedding(self, past: torch.Tensor, text: torch.Tensor) -> torch.Tensor:
        """The predicted h(x_{t+1}) (B, emb): the encoding of the decoded frame under the pixel loss,
        the predicted embedding itself under the embedding loss."""
        z = self.predict(past, text)[:, :1]  # (B, 1, emb)
        return self.encoder(self.frames(z, past[:, -1])[:, 0]) if self.cfg.loss == "pixel" else z[:, 0]


def spread_penalties(h: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """VICReg's floor on a batch of embeddings h (N, D): mean(relu(1 - std_d)) and the sum of squared
    off-diagonal covariances / D. Both are zero for unit-variance, decorrelated dimensions."""
    h = h - h.mean(0)
    std = torch.sqrt(h.var(0) + 1e-4)  # (D,)
    c = (h.T @ h) / max(len(h) - 1, 1)  # (D, D)
    off = c - torch.diag(torch.diagonal(c))
    return F.relu(1.0 - std).mean(), off.pow(2).sum() / h.shape[1]


class InverseDynamics(nn.Module):
    """Omega: (h(x_t), h(x_{t+1})) (B, emb) x 2 [+ proprio (B, P)] -> normalised action (B, A)."""

    def __init__(self, emb_dim: int, action_dim: int = 4, proprio_dim: int = 0, hidden: int = 512):
        super().__init__()
        self.norm = nn.LayerNorm(2 * emb_dim)
        self.mlp = nn.Sequential(
            nn.Linear(2 * emb_dim + proprio_dim, hidden),
            nn.GELU(),
            nn.Linear(hidden, hidden),
            nn.GELU(),
            nn.Linear(hidden, action_dim),
        )

    def forward(
        self, z_t: torch.Tensor, z_next: torch.Tensor, proprio: torch.Tensor | None = None
    ) -> torch.Tensor:
        x = self.norm(torch.cat([z_t, z_next], -1))  # (B, 2 emb)
        if proprio is not None:
            x = torch.cat([x, proprio], -1)
        return self.mlp(x)
