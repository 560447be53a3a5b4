"""The typed sections of conf/shared.yaml: settings that several stages read. A stage names the
sections it reads in its config's `SHARED` (pipelines/config.py) and in dvc.yaml as params, so a
change to a section reruns exactly the stages that read it."""

from __future__ import annotations

from typing import Literal

from pipelines.config import ConfigSection


class BcTasks(ConfigSection):
    """conf/shared.yaml `bc_tasks`: the robot dataset and the tasks cloned from 1 and from 3 demos."""

    dataset: str
    camera: str
    tasks_1_demo: list[str]
    tasks_3_demos: list[str]

    def of(self, demos: int) -> list[str]:
        """The tasks cloned from `demos` demonstrations."""
        return self.tasks_1_demo if demos == 1 else self.tasks_3_demos

    def all(self) -> list[str]:
        """Every BC task, sorted."""
        return sorted(set(self.tasks_1_demo) | set(self.tasks_3_demos))


class MethodSpec(ConfigSection):
    """One method of a protocol: its backbone and where its weights start."""

    backbone: Literal["robogpt_cnn", "efficientnet", "none"]
    init: str | None = None  # a RoboGPT variant (stage robogpt's checkpoint), None = random init
    finetune_from_block: int | None = None  # fine-tuned EfficientNet: the first trained block
    proprio: bool | None = None  # None = bc_grid.proprioception


class IdmSpec(ConfigSection):
    """bc_grid `idm`: the inverse-dynamics policy (a frozen RoboGPT variant predicts h(x_{t+1}))."""

    enabled: bool
    demos: list[int]
    predictor: str


class BcGrid(ConfigSection):
    """conf/shared.yaml `bc_grid`: the seeds, methods and how every policy is built."""

    seeds: list[int]
    protocols: dict[str, dict[str, MethodSpec]]
    demos_methods: dict[str, dict[str, list[str] | None]]
    idm: IdmSpec
    image_size: int
    efficientnet_input: int
    cnn_frozen_stages: int
    proprioception: bool
    proprio_std_floor: float
    head_hidden: int
    head_layers: int
    random_shift: int
    aug_copies: int
    seed_offset: int


class RobogptModel(ConfigSection):
    """conf/shared.yaml `robogpt_model`: RoboGPTConfig's architecture fields (models/robogpt/model.py);
    stage robogpt sets n_future per variant and text_dim from the text encoder."""

    image_size: int
    emb_dim: int
    width: int
    n_past: int
    d_model: int
    n_heads: int
    n_layers: int
    dropout: float
    loss: Literal["pixel", "embedding", "latent"]
    ema: float
    var_weight: float
    cov_weight: float
    target: Literal["frame", "residual"]


class SherlockCorpus(ConfigSection):
    """One corpus of conf/shared.yaml `sherlock_setup.corpora`: the true level scored, and options."""

    level: int
    frame_key: str | None = None  # a numeric dataset feature as the frame embedding (None: the encoder's)
    batch_size: int | None = None  # SHERLock's videos per step on this corpus (None: sherlock_setup's)
    family_median: bool = False  # the reported-only family-median reference


class SherlockModel(ConfigSection):
    """conf/shared.yaml `sherlock_setup.model`: the SherlockConfig fields (models/sherlock/model.py) every
    SHERLock method starts from; a method or ablation changes some (segmentation_methods.py), and the
    sizes (frame_dim, word_dim, n_low, n_high, n_mid) come from the data."""

    d_model: int
    n_heads: int
    disc_weight: float
    sentence_context: int
    sentence_children: int
    viterbi_weight: float
    viterbi_prior: float
    n_layers: int
    beta: float
    gamma: float
    dropout: float
    position_scale: float


class SherlockSetup(ConfigSection):
    """conf/shared.yaml `sherlock_setup`: the corpora, seeds, K candidates, SHERLock's training and
    model, and the bootstrap; stages sherlock and sherlock_ablations."""

    corpora: dict[str, SherlockCorpus]
    seeds: int
    ks: list[int]
    lows_per_high: int
    epochs: int
    patience: int
    batch_size: int
    lr: float
    pca_dim: int
    centre_frames: bool
    bootstrap: int
    bootstrap_seed: int
    model: SherlockModel
