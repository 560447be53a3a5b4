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
backbone's on the held-out human videos. The per-seed protocol (splits, the robot-data sweep, causal
scoring of every model) is pipelines/evaluation/video2skill_protocol.py. No setting in
conf/video2skill.yaml was chosen on test windows.
"""

from __future__ import annotations

import csv
import json
import logging
import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from models.atomic_io import write_atomic
from models.sherlock_training import FrameSpace
from models.train_curves import CurveLog, write_summary
from models.video2skill import Backbone, BackboneConfig
from models.video2skill_training import (
    load_backbone,
    load_cyclic,
    pretrain_backbone,
    save_backbone,
)
from pipelines.config import Outputs, as_outputs
from pipelines.data.robot_windows import Normaliser, load_robot_episodes, make_windows
from pipelines.evaluation import video2skill_eval as ev
from pipelines.evaluation import video2skill_protocol as protocol
from pipelines.job_pool import n_workers, spawn_pool

log = logging.getLogger(__name__)
METHODS = ("video2skill", "video2skill_random_backbone")  # the two backbones of the analogies / zero-shot
BUDGETS_FIXED = ("converged", "equal_updates")


def _path(name: str) -> Path:
    from pipelines.config import stage_output

    return Path(name) if "/" in name else stage_output(name)


def _worker_init() -> None:
    import numba

    torch.set_num_threads(1)
    numba.set_num_threads(1)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")


def seed_job(job: dict) -> dict:
    """One training seed in this process: the frozen backbones from their checkpoints (so a seed's
    result does not depend on which process runs it), then run_seed; the models stay on disk."""
    ckpt_root = Path(job["ckpt_root"])
    backbones = {
        "pretrained": load_backbone(ckpt_root / "backbone.safetensors")[0],
        "random": load_backbone(ckpt_root / "random_backbone.safetensors")[0],
    }
    return protocol.run_seed(
        job["cfg"],
        job["seed"],
        job["episodes"],
        backbones,
        ckpt_root,
        Path(job["curves_root"]),
        job["perturbed"],
    )


def frame_cost_scale(videos, space) -> float:
    """The soft-DTW cost scale of the backbone's frame term: the mean cell cost (squared distance / dim)
    between two frames of one training video, i.e. twice the mean within-video variance per dimension."""
    from models.sherlock_training import make_batch

    v = [make_batch([x], space)["frames"][0].numpy() for x in videos]
    return float(np.mean([2.0 * x.var(0).mean() for x in v]))


def backbone_gate(backbone, random_backbone, space, videos, seg, train, val, test, pc: dict) -> dict:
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
        n_boot=pc["n_boot"],
        seed=pc["seed"],
        pairs=(("pretrained", "random"), ("pretrained", "position")),
    )
    log.info("backbone probe: %s", json.dumps(out["diff"]))
    return out


def run(cfg: dict[str, Any], outputs: Outputs | str | Path) -> dict[str, Any]:
    outputs = as_outputs(outputs)
    output = outputs.main
    import numba

    from pipelines.config import stage_output
    from pipelines.data.event_data import load_event_videos, split_videos
    from pipelines.data.lerobot_writer import read_segments

    torch.set_num_threads(1)
    numba.set_num_threads(1)  # idle numba (OpenMP) workers spin and slow every torch op ~15x on shared cores
    t_start = time.time()
    out = Path(output)
    out.mkdir(parents=True, exist_ok=True)
    curves_root = out / "curves"
    shutil.rmtree(curves_root, ignore_errors=True)  # no curve of a run this configuration no longer has
    ckpt_root = outputs.checkpoints
    # 1. the backbone on the human corpus (and a randomly initialised one for the ablation), frozen
    hc = cfg["human"]
    human_root = _path(hc["dataset"])
    videos = load_event_videos(human_root, stage_output("embeddings") / human_root.name)
    h_train, h_val, h_test = split_videos(videos, hc["split_seed"])
    space = FrameSpace(h_train, hc["pca_dim"], hc["split_seed"])
    pc = cfg["pretrain"]
    cost_scale = frame_cost_scale(h_train, space)
    gamma = pc["gamma_relative"] * cost_scale
    bcfg = BackboneConfig(
        frame_dim=space.components.shape[0], word_dim=videos[0].words.shape[1], gamma=gamma, **cfg["backbone"]
    )
    log.info(
        "backbone: soft-DTW gamma %.4f = %.3g x the frame cost scale %.4f",
        gamma,
        pc["gamma_relative"],
        cost_scale,
    )
    backbone, phist = pretrain_backbone(
        bcfg,
        h_train,
        h_val,
        space,
        pc["epochs"],
        pc["batch_size"],
        pc["lr"],
        pc["seed"],
        curves=CurveLog(curves_root, "backbone"),
        patience=pc["patience"],
    )
    save_backbone(backbone, space, ckpt_root / "backbone.safetensors", {"history": phist, "human": hc})
    torch.manual_seed(pc["seed"] + 1)
    random_backbone = Backbone(bcfg).freeze()
    save_backbone(
        random_backbone, space, ckpt_root / "random_backbone.safetensors", {"initialisation": "random"}
    )
    seg = read_segments(human_root)
    gate = backbone_gate(backbone, random_backbone, space, videos, seg, h_train, h_val, h_test, cfg["probe"])
    t_pre = time.time() - t_start
    # 2. adapters and baselines per seed; Table 6.1
    rc = cfg["robot"]
    episodes = load_robot_episodes(_path(rc["dataset"]), rc["state_key"], rc["action_key"])
    perturbed, replay_error = None, None
    pt = cfg["perturbed"]
    if pt["enabled"]:
        from pipelines.evaluation.perturbed_windows import perturbed_windows

        perturbed, replay_error = perturbed_windows(
            episodes, rc["window"], pt["noise"], pt["seed"], pt["per_episode"]
        )
        log.info("perturbed windows: %d (replay error %.2e)", len(perturbed), replay_error)
    jobs = [
        dict(
            cfg=cfg,
            seed=seed,
            episodes=episodes,
            ckpt_root=str(ckpt_root),
            curves_root=str(curves_root),
            perturbed=perturbed,
        )
        for seed in range(cfg["seeds"])
    ]
    workers = min(n_workers(cfg["workers"]), len(jobs))
    log.info("video2skill: %d seeds over %d process(es)", len(jobs), workers)
    if workers == 1:
        per_seed = [seed_job(j) for j in jobs]
    else:
        with spawn_pool(workers, initializer=_worker_init) as pool:
            per_seed = list(pool.imap(seed_job, jobs))
    labels = protocol.size_labels(cfg)
    sweep = {size: protocol.summarise_size(cfg, per_seed, size, size == labels[-1]) for size in labels}
    top = sweep["all"]
    rmse = {
        h: {m: {k: v for k, v in b.items() if k != "perturbed"} for m, b in top["dynamics_rmse"][h].items()}
        for h in cfg["horizons"]
    }
    methods = list(rmse["full"])
    smallest = sweep[labels[0]]
    metrics: dict[str, Any] = {
        "backbone_probe": gate,
        "backbone_gate_holds": all(
            gate["diff"]["pretrained_vs_random"][t]["ci95_low"] > 0 for t in ("step", "primitive")
        ),
        "backbone_gamma": {
            "gamma": round(gamma, 5),
            "relative": pc["gamma_relative"],
            "frame_cost_scale": round(cost_scale, 5),
        },
        "headline": {
            "fit_windows": labels[0],
            "video2skill_vs_random_backbone": smallest["dynamics_rmse_diff"]["full"][
                "video2skill_vs_random_backbone"
            ],
            "video2skill_vs_no_backbone": smallest["dynamics_rmse_diff"]["full"][
                "video2skill_vs_no_backbone"
            ],
            "best_pets": smallest["best_pets"],
            "best_pets_full_rmse_ratio": smallest["best_pets_full_rmse_ratio"],
            "measures": "causal models, full-horizon test RMSE at the smallest robot-data size (data_sweep.<size>)",
        },
        "dynamics_rmse": rmse,
        "dynamics_rmse_diff": top["dynamics_rmse_diff"],
        "dynamics_rmse_diff_equal_updates": top["dynamics_rmse_diff_equal_updates"],
        "best_pets": top["best_pets"],
        "best_pets_full_rmse_ratio": top["best_pets_full_rmse_ratio"],
        "validation": top["validation"],
        "data_sweep": {
            size: {k: v for k, v in sweep[size].items() if k != "validation"} for size in labels[:-1]
        },
        "budgets": {
            "converged": f"weights of the best validation epoch within {cfg['epochs']} epochs",
            "equal_updates": f"after exactly {cfg['equal_updates']} optimiser updates",
            "epochs_k": "after k epochs (the paper's Table 6.1 budget; updates per epoch differ by method)",
        },
        "causal": "every model but video2skill_noncausal predicts s_t from s_0 and a_0..a_{t-1} only",
        "rmse_space": "normalised state (mean/std of the seed's whole fitting pool, the same at every size)",
        "pretrain_history": phist,
    }
    if perturbed is not None:
        metrics["dynamics_rmse_perturbed"] = {
            h: {m: b["perturbed"] for m, b in top["dynamics_rmse"][h].items()} for h in cfg["horizons"]
        }
        metrics["dynamics_rmse_diff_perturbed"] = top["dynamics_rmse_diff_perturbed"]
        metrics["perturbed"] = {
            "windows": len(perturbed),
            "noise": pt["noise"],
            "replay_max_abs_error": replay_error,
        }
    ev.rmse_figure(rmse, list(cfg["horizons"]), methods, "converged", out / "dynamics_rmse.png")
    ev.sweep_figure(sweep, labels, methods, out / "data_sweep.png")
    for h in cfg["horizons"]:  # the evaluation curves: mean RMSE over seeds after each of eval_epochs
        curve = CurveLog(curves_root, f"dynamics_rmse/{h}")
        curve.start([])
        for k in sorted(cfg["eval_epochs"]):
            curve.log({"epoch": k, **{m: rmse[h][m][f"epochs_{k}"]["mean"] for m in methods}})
    write_summary(curves_root)
    # 3. analogies in the shared latent space (seed 0's adapters; all windows: no labels are used)
    first = {"models": {}}
    for name in METHODS:  # seed 0's models, from their checkpoints
        first["models"][name], meta0 = load_cyclic(
            ckpt_root / name / "fit_all" / "seed_0" / "model.safetensors"
        )
    ns, na = Normaliser.from_dict(meta0["state_norm"]), Normaliser.from_dict(meta0["action_norm"])
    all_w = make_windows(episodes, rc["window"], rc["stride"])
    scores, rows = {}, []
    for name, bb in zip(METHODS, (backbone, random_backbone), strict=True):
        h = ev.human_events(bb, space, videos, seg)
        z = ev.robot_events(first["models"][name], ns(all_w.states))
        if cfg["analogies"]["center"]:
            h, z = ev.center_domains(h, z)
        s = ev.analogy_scores(h, z, all_w, seed=0)
        scores[name] = s["real"]["score"]
        scores[f"{name}_detail"] = s["real"]
        if name == "video2skill":
            scores["shuffled_baseline"] = s["shuffled"]["score"]
            scores["shuffled_baseline_detail"] = s["shuffled"]
            rows = ev.analogy_table(h, z, all_w, cfg["analogies"]["per_task"])
            z_by_task = {
                t: z[all_w.task == t].reshape(-1, z.shape[-1]) for t in sorted(set(all_w.task.tolist()))
            }
            ev.tsne_figure(
                h,
                z_by_task,
                out / "tsne.png",
                0,
                cfg["analogies"]["tsne_points"],
                "Human events (dots) and robot skills (crosses), Video2Skill latent space",
            )
    scores["measures"] = (
        "mean Jaccard overlap of the nearest human events of robot windows of the same task "
        "(different episodes) minus that of different tasks; 0 = no task structure"
    )
    metrics["analogy_score"] = scores
    with open(out / "analogies.csv", "w", newline="") as f:
        if rows:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    # 4. zero-shot skills from human events, run open loop in Metaworld
    zc = cfg["zero_shot"]
    if zc["enabled"]:
        from pipelines.evaluation.video2skill_zero_shot import (
            expert_ee_windows,
            sample_human_events,
            zero_shot,
        )

        events = {
            "video2skill": sample_human_events(backbone, space, h_test, zc["n_samples"], 0),
            "untrained_backbone": sample_human_events(random_backbone, space, h_test, zc["n_samples"], 0),
        }
        models = {
            "video2skill": first["models"]["video2skill"],
            "untrained_backbone": first["models"]["video2skill_random_backbone"],
        }
        tasks = sorted({e.task for e in episodes})
        metrics["zero_shot_dtw"] = zero_shot(
            models,
            events,
            tasks,
            zc,
            ns,
            na,
            expert_ee_windows(episodes, rc["window"]),
            rc["window"],
            out / "videos",
            seed=0,
        )
        metrics["zero_shot_dtw"]["measures"] = (
            "hard-DTW cost / T (metres) of the open-loop end-effector path to "
            "the nearest same-length expert window; lower is closer"
        )
    timings = {
        "pretrain_seconds": round(t_pre, 1),
        "seconds": round(time.time() - t_start, 1),
        "seconds_by_method": {
            m: round(sum(r["seconds"][m] for r in per_seed), 1) for m in per_seed[0]["seconds"]
        },
    }
    write_atomic(out / "metrics.json", json.dumps(metrics, indent=2))
    log.info(
        "video2skill: full-horizon RMSE %s",
        json.dumps({m: rmse["full"][m] for m in methods} if "full" in rmse else {}),
    )
    return {**metrics, "timings": timings}
