"""conf/bc.yaml's policy settings as models.bc_build needs them (stages bc_features and bc build
the same backbones from them)."""

from __future__ import annotations

from models.bc_build import BuildConfig
from pipelines.config import load_stage_config


def build_config(bc: dict, proprio_dim: int) -> BuildConfig:
    """The BC stage's policy settings (conf/bc.yaml; RoboGPT-CNN's shape from conf/robogpt.yaml),
    for policies appending `proprio_dim` proprioceptive inputs."""
    return BuildConfig(
        image_size=bc["image_size"],
        efficientnet_input=bc["efficientnet_input"],
        frozen_stages=bc["cnn_frozen_stages"],
        proprio_dim=proprio_dim,
        head_hidden=bc["head_hidden"],
        head_layers=bc["head_layers"],
        robogpt_model=load_stage_config("robogpt", bc.get("profile"))["model"],
    )
