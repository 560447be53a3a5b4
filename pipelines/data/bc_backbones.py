"""The policy settings as models.bc.build needs them (stages bc_features and bc build the same
backbones from them): conf/shared.yaml `bc_grid`, and `robogpt_model` for RoboGPT-CNN's shape."""

from __future__ import annotations

from models.bc.build import BuildConfig
from pipelines.shared_config import BcGrid, RobogptModel


def build_config(grid: BcGrid, robogpt_model: RobogptModel, proprio_dim: int) -> BuildConfig:
    """How every BC policy is built (bc_grid; a randomly initialised RoboGPT-CNN has the shape of
    robogpt_model), for policies appending `proprio_dim` proprioceptive inputs."""
    return BuildConfig(
        image_size=grid.image_size,
        efficientnet_input=grid.efficientnet_input,
        frozen_stages=grid.cnn_frozen_stages,
        proprio_dim=proprio_dim,
        head_hidden=grid.head_hidden,
        head_layers=grid.head_layers,
        robogpt_model=robogpt_model.model_dump(),
    )
