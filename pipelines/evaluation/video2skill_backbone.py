"""Video2Skill's backbone: pretrained once on the human corpus, frozen, and gated by the probe.

    human = pretrain_backbones(cfg, human_root, embeddings_root, curves_root, ckpt_root)
    human.backbone, human.random_backbone, human.gate (the probe), human.gamma, human.history

ONE backbone is pretrained (pretrain.seed; soft-DTW gamma = pretrain.gamma_relative x the frame
cost scale, early-stopped on the validation videos) and frozen; a randomly initialised one
(seed pretrain.seed + 1) is the ablation. Both are saved as <ckpt_root>/{backbone,
random_backbone}.safetensors, which every seed's process loads. The probe gate
(pipelines/evaluation/video2skill_probe.py) scores their events on the held-out human videos.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from models.core.train_curves import CurveLog
from models.sherlock.training import FrameSpace
from models.video2skill.model import Backbone, BackboneConfig
from models.video2skill.training import pretrain_backbone, save_backbone
from pipelines.evaluation.video2skill_config import ProbeSettings, Video2SkillConfig

log = logging.getLogger(__name__)


@dataclass
class HumanSide:
    """The frozen backbones, the human videos they read and the pretraining's record."""

    backbone: Backbone
    random_backbone: Backbone
    space: FrameSpace
    videos: list  # every human EventVideo
    test: list  # the held-out test videos (zero-shot events are drawn from them)
    segments: object  # the corpus's segment table (pandas DataFrame)
    gate: dict  # the probe gate (backbone_gate)
    gamma: float  # the soft-DTW gamma of L_pretrain
    cost_scale: float  # the frame cost scale it is relative to
    history: dict  # pretrain_backbone's history


def frame_cost_scale(videos, space) -> float:
    """The soft-DTW cost scale of the backbone's frame term: the mean cell cost (squared distance / dim)
    between two frames of one training video, i.e. twice the mean within-video variance per dimension."""
    from models.sherlock.training import make_batch

    v = [make_batch([x], space)["frames"][0].numpy() for x in videos]
    return float(np.mean([2.0 * x.var(0).mean() for x in v]))


def backbone_gate(backbone, random_backbone, space, videos, seg, train, val, test, pc: ProbeSettings) -> dict:
    """The probe gate (pipelines/evaluation/video2skill_probe.py): step / primitive accuracy of a linear
    probe on the pretrained backbone's events against the random backbone's and reference features."""
    from pipelines.evaluation import video2skill_probe as vp

    labels = vp.frame_labels(videos, seg)
    feats = {
        "pretrained": vp.event_features(backbone, space, videos),
        "random": vp.event_features(random_backbone, space, videos),
        "frames": vp.frame_space_features(space, videos),
        "position": vp.position_features(videos),
    }
    ids = [[v.episode_index for v in part] for part in (train, val, test)]
    out = vp.probe(
        feats,
        labels,
        *ids,
        n_boot=pc.n_boot,
        seed=pc.seed,
        pairs=(("pretrained", "random"), ("pretrained", "position")),
    )
    log.info("backbone probe: %s", json.dumps(out["diff"]))
    return out


def pretrain_backbones(
    cfg: Video2SkillConfig, human_root: Path, embeddings_root: Path, curves_root: Path, ckpt_root: Path
) -> HumanSide:
    """Pretrain the backbone on the human corpus at `human_root` (its embeddings at
    `embeddings_root`), initialise the random one, save both, and run the probe gate."""
    from pipelines.data.event_data import load_event_videos, split_videos
    from pipelines.data.lerobot_writer import read_segments

    hc, pc = cfg.human, cfg.pretrain
    videos = load_event_videos(human_root, embeddings_root)
    h_train, h_val, h_test = split_videos(videos, hc.split_seed)
    space = FrameSpace(h_train, hc.pca_dim, hc.split_seed)
    cost_scale = frame_cost_scale(h_train, space)
    gamma = pc.gamma_relative * cost_scale
    bcfg = BackboneConfig(
        frame_dim=space.components.shape[0],
        word_dim=videos[0].words.shape[1],
        gamma=gamma,
        **cfg.backbone.model_dump(),
    )
    log.info(
        "backbone: soft-DTW gamma %.4f = %.3g x the frame cost scale %.4f",
        gamma,
        pc.gamma_relative,
        cost_scale,
    )
    backbone, phist = pretrain_backbone(
        bcfg,
        h_train,
        h_val,
        space,
        pc.epochs,
        pc.batch_size,
        pc.lr,
        pc.seed,
        curves=CurveLog(curves_root, "backbone"),
        patience=pc.patience,
    )
    save_backbone(
        backbone, space, ckpt_root / "backbone.safetensors", {"history": phist, "human": hc.model_dump()}
    )
    torch.manual_seed(pc.seed + 1)
    random_backbone = Backbone(bcfg).freeze()
    save_backbone(
        random_backbone, space, ckpt_root / "random_backbone.safetensors", {"initialisation": "random"}
    )
    seg = read_segments(human_root)
    gate = backbone_gate(backbone, random_backbone, space, videos, seg, h_train, h_val, h_test, cfg.probe)
    return HumanSide(backbone, random_backbone, space, videos, h_test, seg, gate, gamma, cost_scale, phist)
