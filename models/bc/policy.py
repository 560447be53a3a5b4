"""Behaviour-cloning policies: image backbone -> LayerNorm -> 4-layer MLP -> Metaworld's 4-D action.

A backbone is split into a `prefix` that is never trained (its outputs may be precomputed once
per demo frame) and a trainable `body`:
    robogpt_cnn   RoboGPT's h (random init = "scratch", or from a RoboGPT checkpoint): its first
                  `frozen_stages` conv stages (kept at their initialisation) in the prefix, the
                  rest in the body; `frozen_backbone`: all of h in the prefix (the frozen protocol)
    none          no image at all: the head reads proprioception only (the control that says how
                  much the images matter)
    efficientnet  ImageNet EfficientNet-Lite0: frozen = all prefix; fine-tuned from block k =
                  stem and blocks < k in the prefix, blocks >= k and the head conv in the body
Images enter as (B, 3, S, S) floats in [0, 1]; actions leave normalised (the checkpoint holds the
demos' mean and std).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
from torch import nn

from models.robogpt.model import FrameEncoder, RoboGPTConfig

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


@dataclass
class PolicyConfig:
    backbone: str = "robogpt_cnn"  # robogpt_cnn | efficientnet | none
    image_size: int = 64  # input side
    robogpt: dict | None = None  # RoboGPTConfig fields of the robogpt_cnn backbone
    frozen_stages: int = 0  # robogpt_cnn: leading conv stages (of 4) never trained
    frozen_backbone: bool = False  # robogpt_cnn: the whole encoder (convs and projection) never trained
    finetune_from_block: int | None = None  # efficientnet: first trained block (None = frozen)
    proprio_dim: int = 0  # 4 = hand xyz + gripper opening
    action_dim: int = 4
    head_hidden: int = 512
    head_layers: int = 4


class EfficientNetParts(nn.Module):
    """EfficientNet-Lite0 split at block k: prefix(x) -> activations, body(a) -> pooled (B, 1280)."""

    def __init__(self, split: int | None):
        super().__init__()
        from models.encoders import ImageEncoder, ImageEncoderConfig

        net = ImageEncoder(ImageEncoderConfig()).net
        net._fc = nn.Identity()  # the ImageNet classifier is never used
        self.net = net
        n = len(net._blocks)
        self.split = n + 1 if split is None else int(split)  # n + 1: the head conv is frozen too
        if not 0 <= self.split <= n + 1:
            raise ValueError(f"finetune_from_block {split} outside 0..{n}")
        self.register_buffer("mean", torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(IMAGENET_STD).view(1, 3, 1, 1), persistent=False)

    def _run(self, x: torch.Tensor, lo: int, hi: int) -> torch.Tensor:
        net, n = self.net, len(self.net._blocks)
        if lo == 0:
            x = net._swish(net._bn0(net._conv_stem((x - self.mean) / self.std)))  # (B, 32, S/2, S/2)
        for idx in range(max(lo, 0), min(hi, n)):
            rate = net._global_params.drop_connect_rate
            x = net._blocks[idx](x, drop_connect_rate=rate * idx / n if rate else rate)
        if hi > n:
            x = net._swish(net._bn1(net._conv_head(x))).mean((2, 3))  # (B, 1280)
        return x

    def prefix(self, x: torch.Tensor) -> torch.Tensor:
        return self._run(x, 0, self.split)

    def body(self, a: torch.Tensor) -> torch.Tensor:
        return (
            a if self.split > len(self.net._blocks) else self._run(a, self.split, len(self.net._blocks) + 1)
        )

    def trainable_parameters(self) -> list[nn.Parameter]:
        net, n = self.net, len(self.net._blocks)
        if self.split > n:
            return []
        mods = (
            list(net._blocks[self.split :])
            + [net._conv_head, net._bn1]
            + ([net._conv_stem, net._bn0] if self.split == 0 else [])
        )
        return [p for m in mods for p in m.parameters()]


class BCPolicy(nn.Module):
    """(images (B, 3, S, S) in [0, 1], proprio (B, P) normalised) -> normalised actions (B, A)."""

    def __init__(self, cfg: PolicyConfig):
        super().__init__()
        self.cfg = cfg
        if cfg.backbone == "robogpt_cnn":
            self.cnn = FrameEncoder(RoboGPTConfig(**(cfg.robogpt or {})))
            if not 0 <= cfg.frozen_stages <= 4:
                raise ValueError(f"frozen_stages {cfg.frozen_stages} outside 0..4")
            self.cnn.convs[: 6 * cfg.frozen_stages].requires_grad_(False)  # 6 layers per stage
            if cfg.frozen_backbone:
                self.cnn.requires_grad_(False)
            feat = self.cnn.proj.out_features
        elif cfg.backbone == "none":
            if not cfg.proprio_dim:
                raise ValueError("backbone none (proprioception only) needs proprio_dim > 0")
            feat = 0
        elif cfg.backbone == "efficientnet":
            self.effnet = EfficientNetParts(cfg.finetune_from_block)
            self.effnet.requires_grad_(False)
            for p in self.effnet.trainable_parameters():
                p.requires_grad_(True)
            feat = 1280
        else:
            raise ValueError(f"unknown backbone {cfg.backbone!r} (robogpt_cnn | efficientnet | none)")
        self.norm = nn.LayerNorm(feat) if feat else nn.Identity()
        dims = [feat + cfg.proprio_dim] + [cfg.head_hidden] * (cfg.head_layers - 1) + [cfg.action_dim]
        layers: list[nn.Module] = []
        for i in range(len(dims) - 1):
            layers.append(nn.Linear(dims[i], dims[i + 1]))
            if i < len(dims) - 2:
                layers.append(nn.GELU())
        self.head = nn.Sequential(*layers)

    @property
    def has_frozen_prefix(self) -> bool:
        return (
            self.cfg.backbone in ("efficientnet", "none")
            or self.cfg.frozen_stages > 0
            or self.cfg.frozen_backbone
        )

    @property
    def frozen_features(self) -> bool:
        """Whether the prefix is the whole backbone: its outputs are the features the head reads."""
        if self.cfg.backbone == "efficientnet":
            return self.effnet.split > len(self.effnet.net._blocks)
        return self.cfg.backbone == "none" or self.cfg.frozen_backbone

    @property
    def needs_images(self) -> bool:
        return self.cfg.backbone != "none"

    def prefix(self, images: torch.Tensor) -> torch.Tensor:
        """The untrained part: (B, 3, S, S) -> its activations (identity when everything trains)."""
        if self.cfg.backbone == "efficientnet":
            return self.effnet.prefix(images)
        if self.cfg.backbone == "none":
            return images.new_zeros(len(images), 0)  # (B, 0)
        if self.cfg.frozen_backbone:
            return self.cnn(images)  # (B, emb)
        k = self.cfg.frozen_stages
        return self.cnn.convs[: 6 * k]((images - self.cnn.mean) * 2.0) if k else images

    def body(self, a: torch.Tensor) -> torch.Tensor:
        """The trained part of the backbone: prefix activations -> (B, feat)."""
        if self.cfg.backbone == "efficientnet":
            return self.effnet.body(a)
        if self.cfg.backbone == "none" or self.cfg.frozen_backbone:
            return a
        k = self.cfg.frozen_stages
        h = self.cnn.convs[6 * k :](a if k else (a - self.cnn.mean) * 2.0)  # (B, C, s, s)
        return self.cnn.proj(h.flatten(1))  # same as FrameEncoder.forward when k = 0

    def head_forward(self, feats: torch.Tensor, proprio: torch.Tensor | None) -> torch.Tensor:
        x = self.norm(feats)
        if self.cfg.proprio_dim:
            x = torch.cat([x, proprio], -1)  # (B, feat + P)
        return self.head(x)

    def forward(self, images: torch.Tensor | None, proprio: torch.Tensor | None = None) -> torch.Tensor:
        """images (B, 3, S, S) (None for backbone none), proprio (B, P) -> normalised actions (B, A)."""
        if images is None:
            images = proprio.new_zeros(len(proprio), 3, 1, 1)
        return self.head_forward(self.body(self.prefix(images)), proprio)

    def train(self, mode: bool = True):
        super().train(mode)
        # BatchNorm statistics stay ImageNet's (few demos, small batches)
        if self.cfg.backbone == "efficientnet":
            for m in self.effnet.modules():
                if isinstance(m, nn.BatchNorm2d):
                    m.eval()
        return self

    def config_dict(self) -> dict:
        return asdict(self.cfg)
