"""How `conf/video2skill.yaml: pretrain.gamma_relative` was chosen: the backbone probe on VALIDATION videos.

    python scripts/video2skill_gamma_sweep.py 0.1 0.5 1.5 5 10 20

For each factor, a backbone is pretrained with the stage's settings (gamma = factor x the frame cost
scale) and early-stopped on the validation videos. Its frame-aligned events are then probed
(pipelines/evaluation/video2skill_probe.py). The probe is fitted on 80% of the training videos, its
penalty is chosen on the other 20%, and it is scored on the validation human videos. The test videos
are never read. A random backbone (seed 1, as the stage's) is the reference.

Session 7 printed mean(step, primitive) accuracy .289 / .305 / .307 / .333 / .293 / .296 for the
factors above, against .245 for the random backbone, so the conf uses 5. Needs datasets/human_corpus
and its embeddings. Each factor takes about 2 minutes on one core.
"""

from __future__ import annotations

import sys
import time

import numba
import numpy as np
import torch

from models.sherlock.training import FrameSpace
from models.video2skill.model import Backbone, BackboneConfig
from models.video2skill.training import pretrain_backbone
from pipelines.config import load_config, stage_output
from pipelines.data.event_data import load_event_videos, split_videos
from pipelines.data.lerobot_writer import read_segments
from pipelines.evaluation import video2skill_probe as vp
from pipelines.evaluation.video2skill_config import Video2SkillConfig


def frame_cost_scale(videos, space) -> float:
    """As pipelines/evaluation/video2skill_backbone.py's: twice the
    mean within-video variance per dimension of the standardised PCA frames."""
    from models.sherlock.training import make_batch

    return float(np.mean([2.0 * make_batch([v], space)["frames"][0].numpy().var(0).mean() for v in videos]))


def main(factors: list[float]) -> None:
    torch.set_num_threads(1)
    numba.set_num_threads(1)
    cfg = load_config(Video2SkillConfig, "video2skill")
    hc, pc = cfg.human, cfg.pretrain
    root = stage_output("human_corpus")
    videos = load_event_videos(root, stage_output("embeddings") / root.name)
    train, val, _test = split_videos(videos, hc.split_seed)  # the test videos are not used
    space = FrameSpace(train, hc.pca_dim, hc.split_seed)
    labels = vp.frame_labels(videos, read_segments(root))
    scale = frame_cost_scale(train, space)
    ids = [v.episode_index for v in train]
    cut = int(0.8 * len(ids))
    print(f"frame cost scale {scale:.4f}; {len(train)} training / {len(val)} validation videos", flush=True)
    for factor in [None, *factors]:  # None: the random backbone
        t0 = time.time()
        bcfg = BackboneConfig(
            frame_dim=space.components.shape[0],
            word_dim=videos[0].words.shape[1],
            gamma=(factor or 1.0) * scale,
            **cfg.backbone.model_dump(),
        )
        if factor is None:
            torch.manual_seed(pc.seed + 1)
            bb = Backbone(bcfg).freeze()
        else:
            bb, _ = pretrain_backbone(
                bcfg,
                train,
                val,
                space,
                pc.epochs,
                pc.batch_size,
                pc.lr,
                pc.seed,
                patience=pc.patience,
            )
        feats = vp.event_features(bb, space, train + val)
        out = vp.probe(
            {"x": feats},
            labels,
            ids[:cut],
            ids[cut:],
            [v.episode_index for v in val],
            n_boot=200,
            seed=0,
            pairs=(),
        )
        step, prim = out["x"]["step"]["mean"], out["x"]["primitive"]["mean"]
        name = "random backbone" if factor is None else f"gamma_relative {factor}"
        print(
            f"{name}: step {step:.3f} primitive {prim:.3f} mean {(step + prim) / 2:.3f} "
            f"({time.time() - t0:.0f} s)",
            flush=True,
        )


if __name__ == "__main__":
    main([float(x) for x in sys.argv[1:]] or [0.1, 0.5, 1.5, 5.0, 10.0, 20.0])
