"""The typed settings of Video2Skill (conf/video2skill.yaml): what the stage and its protocol read.

    from pipelines.config import load_config
    cfg = load_config(Video2SkillConfig, "video2skill")      # the stage's Config subclasses it
    cfg.robot.window, cfg.adapters.hidden, cfg.horizons["full"]

Fields follow the yaml's order (model_dump keeps it: `human` is written into the backbone's
checkpoint). Where the yaml gives an int that an output records as given (`adapters.band` in the
adapters' checkpoint), the type is `int | float`, so an int stays an int.
"""

from __future__ import annotations

from typing import Literal

from pipelines.config import ConfigSection, StageConfig


class HumanData(ConfigSection):
    """The human corpus the backbone pretrains on (a LeRobot dataset with its embeddings)."""

    dataset: str
    pca_dim: int
    split_seed: int


class RobotData(ConfigSection):
    """The robot dataset, its windows, the episode splits and the robot-data sweep."""

    dataset: str
    state_key: str
    action_key: str
    window: int
    stride: int
    test_fraction: float
    val_fraction: float
    fit_windows: list[int | Literal["all"]]


class BackboneSettings(ConfigSection):
    """models/video2skill/model.py BackboneConfig's architecture fields (the dims come from the data)."""

    d_model: int
    n_heads: int
    n_layers: int
    n_events: int
    frames_per_event: int
    relative_places: bool


class PretrainSettings(ConfigSection):
    """Backbone pretraining on the human videos (one backbone for every seed)."""

    epochs: int
    patience: int
    batch_size: int
    lr: float
    seed: int
    gamma_relative: float


class AdapterSettings(ConfigSection):
    """AdapterConfig's fields (models/video2skill/model.py) and how the adapters train."""

    hidden: int
    gamma: float
    band: int | float
    skip: bool
    pointwise: bool
    decoder_lr_scale: float
    batch_size: int
    lr: float


class ProbeSettings(ConfigSection):
    """The backbone probe gate (pipelines/evaluation/video2skill_probe.py)."""

    n_boot: int
    seed: int


class PerturbedSettings(ConfigSection):
    """Non-expert test windows replayed in Metaworld (pipelines/evaluation/perturbed_windows.py)."""

    enabled: bool
    noise: float
    per_episode: int
    seed: int


class BaselineSettings(ConfigSection):
    """The PETS-style dynamics baselines (models/video2skill/dynamics_baselines.py)."""

    methods: list[str]
    hidden: int
    n_layers: int
    batch_size: int
    lr: float


class AnalogySettings(ConfigSection):
    """Analogies in the shared latent space (pipelines/evaluation/video2skill_analogies.py)."""

    center: bool
    per_task: int
    tsne_points: int


class ZeroShotSettings(ConfigSection):
    """Zero-shot skills from human events in Metaworld (pipelines/evaluation/video2skill_zero_shot.py)."""

    enabled: bool
    n_samples: int
    env_seed: int
    placement: int
    videos: int
    image_size: tuple[int, int]


class Video2SkillConfig(StageConfig):
    """conf/video2skill.yaml."""

    human: HumanData
    robot: RobotData
    backbone: BackboneSettings
    pretrain: PretrainSettings
    adapters: AdapterSettings
    epochs: int
    min_updates_per_epoch: int
    validation_stride: int
    eval_epochs: list[int]
    equal_updates: int
    horizons: dict[str, int]
    seeds: int
    workers: int
    probe: ProbeSettings
    perturbed: PerturbedSettings
    baselines: BaselineSettings
    analogies: AnalogySettings
    zero_shot: ZeroShotSettings
