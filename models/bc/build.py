"""Building a BC policy for one method of one protocol (conf/bc.yaml `protocols`).

    policy, init = build_policy(spec, "frozen", BuildConfig(...), robogpt_root)

spec: {backbone: robogpt_cnn | efficientnet | none, init: <RoboGPT variant> | null,
finetune_from_block: k (efficientnet, fine-tuned), proprio: bool}. The frozen protocol freezes the
whole encoder (its outputs are the cached features); the fine-tuned one keeps the first
`frozen_stages` conv stages (RoboGPT-CNN) or the blocks before `finetune_from_block` (EfficientNet)
at their initialisation and trains the rest with the head.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from models.bc.policy import BCPolicy, PolicyConfig


@dataclass
class BuildConfig:
    image_size: int  # RoboGPT-CNN input side (taken from the RoboGPT checkpoint when initialised from one)
    efficientnet_input: int
    frozen_stages: int  # fine-tuned RoboGPT-CNN: leading conv stages kept at initialisation
    proprio_dim: int
    head_hidden: int
    head_layers: int
    robogpt_model: dict  # RoboGPTConfig fields of a randomly initialised RoboGPT-CNN


def build_policy(
    spec: dict, protocol: str, cfg: BuildConfig, robogpt_root: Path
) -> tuple[BCPolicy, dict | None]:
    """The policy at its initialisation and where its backbone came from (None: ImageNet or random)."""
    if protocol not in ("frozen", "finetuned"):
        raise ValueError(f"unknown BC protocol {protocol!r} (frozen | finetuned)")
    frozen = protocol == "frozen"
    common = dict(proprio_dim=cfg.proprio_dim, head_hidden=cfg.head_hidden, head_layers=cfg.head_layers)
    backbone = spec.get("backbone")
    if backbone == "none":
        return BCPolicy(PolicyConfig(backbone="none", image_size=cfg.image_size, **common)), None
    if backbone == "efficientnet":
        block = None if frozen else spec.get("finetune_from_block")
        if not frozen and block is None:
            raise ValueError("a fine-tuned efficientnet method needs finetune_from_block")
        return BCPolicy(
            PolicyConfig(
                backbone="efficientnet",
                image_size=cfg.efficientnet_input,
                finetune_from_block=block,
                **common,
            )
        ), None
    if backbone != "robogpt_cnn":
        raise ValueError(f"unknown backbone {backbone!r} (robogpt_cnn | efficientnet | none)")
    cnn = dict(frozen_stages=0 if frozen else cfg.frozen_stages, frozen_backbone=frozen)
    if not spec.get("init"):
        model = cfg.robogpt_model
        return BCPolicy(
            PolicyConfig(
                backbone="robogpt_cnn", image_size=model["image_size"], robogpt=model, **cnn, **common
            )
        ), None
    from models.robogpt.training import load_robogpt

    folder = Path(robogpt_root) / spec["init"] / "best"
    predictor, rmeta = load_robogpt(folder)
    policy = BCPolicy(
        PolicyConfig(
            backbone="robogpt_cnn",
            image_size=rmeta["config"]["image_size"],
            robogpt=rmeta["config"],
            **cnn,
            **common,
        )
    )
    policy.cnn.load_state_dict(predictor.encoder.state_dict())
    return policy, {"checkpoint": folder, "variant": spec["init"], "best_epoch": rmeta.get("best_epoch")}
