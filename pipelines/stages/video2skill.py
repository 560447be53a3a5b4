"""DVC stage `video2skill`: backbone, cyclic homomorphisms, Table 6.1, analogies, zero-shot skills.

Needs: datasets/human_corpus + datasets/embeddings/human_corpus (pretraining), a robot LeRobot
dataset (default datasets/metaworld_demos), conf/video2skill.yaml (+ profile).
    efm stage video2skill
    efm stage video2skill --profile smoke --output /tmp/v2s
Writes reports/video2skill/: metrics.json (backbone_probe + backbone_gate_holds: the probe gate;
headline: the acceptance rows at the smallest robot-data size; dynamics_rmse.<horizon>.<method>.<budget>
= {mean, se, n_seeds} at the largest size, budget converged | equal_updates | epochs_<k>;
dynamics_rmse_diff[_equal_updates|_perturbed].<horizon>.video2skill_vs_<control> = paired {mean,
ci95_low, ci95_high, n_seeds}; data_sweep.<size>: the same rows at each smaller size; validation;
analogy_score; zero_shot_dtw), dynamics_rmse.png, data_sweep.png, tsne.png, analogies.csv,
videos/*.mp4, curves/ (DVC plots of the largest size); checkpoints/video2skill/{backbone,
random_backbone}.safetensors and <method>/fit_<size>/seed_<k>/model.safetensors.
Protocol: ONE backbone is pretrained (pretrain.seed; soft-DTW gamma relative to the frame cost scale,
early-stopped on the validation videos) and frozen; the probe gate scores its events against a random
backbone's on the held-out human videos (pipelines/evaluation/video2skill_backbone.py). The per-seed
protocol (splits, the robot-data sweep, causal scoring of every model) is
pipelines/evaluation/video2skill_protocol.py, its summary over seeds video2skill_metrics.py, the
analogies video2skill_analogies.py, the zero-shot skills video2skill_zero_shot.py. No setting in
conf/video2skill.yaml was chosen on test windows.
"""

from __future__ import annotations

import json
import logging
import shutil
import time
from pathlib import Path
from typing import Any

import torch

from models.core.atomic_io import write_atomic
from models.core.train_curves import write_summary
from pipelines.config import Outputs, as_outputs, stage_output
from pipelines.data.robot_windows import load_robot_episodes, make_windows
from pipelines.evaluation import video2skill_metrics as summary
from pipelines.evaluation import video2skill_protocol as protocol
from pipelines.evaluation.video2skill_analogies import METHODS, analogies
from pipelines.evaluation.video2skill_backbone import pretrain_backbones
from pipelines.evaluation.video2skill_config import Video2SkillConfig

log = logging.getLogger(__name__)


class Config(Video2SkillConfig):
    """conf/video2skill.yaml."""


def _path(name: str) -> Path:
    return Path(name) if "/" in name else stage_output(name)


def _perturbed(cfg: Config, episodes):
    """The perturbed-action test windows and their replay error, or (None, None) when disabled."""
    pt = cfg.perturbed
    if not pt.enabled:
        return None, None
    from pipelines.evaluation.perturbed_windows import perturbed_windows

    perturbed, replay_error = perturbed_windows(episodes, cfg.robot.window, pt.noise, pt.seed, pt.per_episode)
    log.info("perturbed windows: %d (replay error %.2e)", len(perturbed), replay_error)
    return perturbed, replay_error


def run(cfg: Config, outputs: Outputs | str | Path) -> dict[str, Any]:
    """Backbone, every seed's dynamics models, analogies and zero-shot skills -> metrics.json."""
    import numba

    outputs = as_outputs(outputs)
    torch.set_num_threads(1)
    numba.set_num_threads(1)  # idle numba (OpenMP) workers spin and slow every torch op ~15x on shared cores
    t_start = time.time()
    out = Path(outputs.main)
    out.mkdir(parents=True, exist_ok=True)
    curves_root = out / "curves"
    shutil.rmtree(curves_root, ignore_errors=True)  # no curve of a run this configuration no longer has
    ckpt_root = outputs.checkpoints
    # 1. the backbone on the human corpus (and a randomly initialised one for the ablation), frozen
    human_root = _path(cfg.human.dataset)
    human = pretrain_backbones(
        cfg, human_root, stage_output("embeddings") / human_root.name, curves_root, ckpt_root
    )
    t_pre = time.time() - t_start
    # 2. adapters and baselines per seed; Table 6.1
    rc = cfg.robot
    episodes = load_robot_episodes(_path(rc.dataset), rc.state_key, rc.action_key)
    perturbed, replay_error = _perturbed(cfg, episodes)
    per_seed = protocol.run_seeds(cfg, episodes, ckpt_root, curves_root, perturbed)
    sweep, labels = summary.summarise_sweep(cfg, per_seed)
    metrics = summary.dynamics_metrics(cfg, sweep, labels, human, perturbed, replay_error)
    summary.write_figures(cfg, sweep, labels, out, curves_root)
    write_summary(curves_root)  # curves/metrics.json over every curve written above
    # 3. analogies in the shared latent space (seed 0's adapters; all windows: no labels are used)
    models, ns, na = protocol.load_seed_models(ckpt_root, METHODS)
    windows = make_windows(episodes, rc.window, rc.stride)
    metrics["analogy_score"] = analogies(cfg.analogies, human, models, ns, windows, out)
    # 4. zero-shot skills from human events, run open loop in Metaworld
    if cfg.zero_shot.enabled:
        from pipelines.evaluation.video2skill_zero_shot import zero_shot_skills

        metrics["zero_shot_dtw"] = zero_shot_skills(
            cfg.zero_shot, human, models, ns, na, episodes, rc.window, out / "videos"
        )
    timings = {
        "pretrain_seconds": round(t_pre, 1),
        "seconds": round(time.time() - t_start, 1),
        "seconds_by_method": {
            m: round(sum(r["seconds"][m] for r in per_seed), 1) for m in per_seed[0]["seconds"]
        },
    }
    write_atomic(out / "metrics.json", json.dumps(metrics, indent=2))
    log.info("video2skill: full-horizon RMSE %s", json.dumps(metrics["dynamics_rmse"].get("full", {})))
    return {**metrics, "timings": timings}
