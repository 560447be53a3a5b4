"""DVC stage `video2skill`: backbone, cyclic homomorphisms, Table 6.1, analogies, zero-shot skills.

Needs: datasets/human_corpus + datasets/embeddings/human_corpus (pretraining), a robot LeRobot
dataset (default datasets/metaworld_demos), conf/video2skill.yaml (+ profile).
    efm stage video2skill
    efm stage video2skill --profile smoke --output /tmp/v2s
Writes reports/video2skill/: metrics.json (dynamics_rmse.<horizon>.<method>.epochs_<k> =
{mean, se, n_seeds}; analogy_score; zero_shot_dtw; seconds), dynamics_rmse.png, tsne.png,
analogies.csv, videos/*.mp4, curves/ (DVC plots: plots/metrics/backbone/{train_loss,val_loss}.tsv
and plots/metrics/<method>/seed_<k>/train_loss.tsv per epoch, plots/metrics/dynamics_rmse/<horizon>/
<method>.tsv the mean RMSE after each of eval_epochs; curves/metrics.json the last epochs);
checkpoints/video2skill/{backbone,random_backbone}.safetensors and <method>/seed_<k>/model.safetensors
(+ .json: configs, normalisation, window).
Protocol: ONE backbone is pretrained (pretrain.seed) and frozen; per training seed the robot
episodes are split 90/10 (seeded), states/actions standardised with training-window statistics,
and every method trains on the training windows' data for `epochs`, evaluated on the unseen
windows after each of `eval_epochs`. Caveat: some adapter settings in conf/video2skill.yaml (window
stride, batch, lr) were chosen while looking at seed 0's unseen windows; a validation split of the
training episodes should replace that (see README).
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
from models.dynamics_baselines import BASELINES, DynamicsConfig, DynamicsEnsemble, train_epochs
from models.sherlock_training import FrameSpace
from models.train_curves import CurveLog, write_summary
from models.video2skill import AdapterConfig, Backbone, BackboneConfig, CyclicHomomorphism
from models.video2skill_training import pretrain_backbone, save_backbone, save_cyclic, train_adapters
from pipelines.config import Outputs, as_outputs
from pipelines.data.robot_windows import Normaliser, load_robot_episodes, make_windows, split_episodes
from pipelines.evaluation import video2skill_eval as ev

log = logging.getLogger(__name__)
METHODS = ("video2skill", "video2skill_random_backbone")


def _path(name: str) -> Path:
    from pipelines.config import stage_output

    return Path(name) if "/" in name else stage_output(name)


def transitions(windows, norm_s: Normaliser, norm_a: Normaliser):
    """The (s_t, a_t, s_{t+1}) inside the windows, each frame once (windows overlap)."""
    seen, s, a, s1 = set(), [], [], []
    for w in range(len(windows)):
        for t in range(windows.actions.shape[1]):
            key = (int(windows.episode[w]), int(windows.start[w]) + t)
            if key not in seen:
                seen.add(key)
                (
                    s.append(windows.states[w, t]),
                    a.append(windows.actions[w, t]),
                    s1.append(windows.states[w, t + 1]),
                )
    return norm_s(np.stack(s)), norm_a(np.stack(a)), norm_s(np.stack(s1))


def run_seed(
    cfg: dict,
    seed: int,
    episodes,
    backbones: dict[str, Backbone],
    ckpt_root: Path,
    curves_root: Path | None = None,
) -> dict:
    """Every method for one training seed -> {method: {epochs_k: {horizon: rmse}}}, and the models;
    each method's training loss per epoch goes to `curves_root` (models.train_curves)."""

    def curves(name: str) -> CurveLog | None:
        return None if curves_root is None else CurveLog(curves_root, f"{name}/seed_{seed}")

    rc = cfg["robot"]
    train_ids, test_ids = split_episodes([e.episode for e in episodes], seed, rc["test_fraction"])
    train_w = make_windows([e for e in episodes if e.episode in set(train_ids)], rc["window"], rc["stride"])
    test_w = make_windows([e for e in episodes if e.episode in set(test_ids)], rc["window"], rc["stride"])
    ns, na = Normaliser.fit(train_w.states), Normaliser.fit(train_w.actions)
    S_te, A_te = ns(test_w.states), na(test_w.actions)
    eval_at, horizons = set(cfg["eval_epochs"]), cfg["horizons"]
    log.info(
        "seed %d: %d train windows (%d episodes), %d test windows (%d episodes)",
        seed,
        len(train_w),
        len(train_ids),
        len(test_w),
        len(test_ids),
    )
    results: dict[str, dict] = {}

    def recorder(name, predict):
        def on_epoch(epoch, model):
            if epoch in eval_at:
                results.setdefault(name, {})[f"epochs_{epoch}"] = ev.horizon_rmse(
                    predict(model, S_te, A_te), S_te, horizons
                )

        return on_epoch

    bc = cfg["baselines"]
    s, a, s1 = transitions(train_w, ns, na)
    for name in bc["methods"]:
        members, prob = BASELINES[name]
        torch.manual_seed(seed)
        model = DynamicsEnsemble(
            DynamicsConfig(s.shape[1], a.shape[1], bc["hidden"], bc["n_layers"], members, prob)
        )
        train_epochs(
            model,
            s,
            a,
            s1,
            cfg["epochs"],
            seed,
            bc["batch_size"],
            bc["lr"],
            on_epoch=recorder(name, ev.predict_baseline),
            curves=curves(name),
        )
    ac = cfg["adapters"]
    models = {}
    for name, backbone in zip(METHODS, (backbones["pretrained"], backbones["random"]), strict=True):
        torch.manual_seed(seed)
        acfg = AdapterConfig(
            state_dim=s.shape[1],
            action_dim=a.shape[1],
            hidden=ac["hidden"],
            gamma=ac["gamma"],
            band=ac["band"],
        )
        model = CyclicHomomorphism(backbone, acfg)
        hist = train_adapters(
            model,
            ns(train_w.states),
            na(train_w.actions),
            cfg["epochs"],
            seed,
            ac["batch_size"],
            ac["lr"],
            on_epoch=recorder(name, ev.predict_video2skill),
            desc=f"{name}/{seed}",
            curves=curves(name),
        )
        save_cyclic(
            model,
            ckpt_root / name / f"seed_{seed}" / "model.safetensors",
            {
                "state_norm": ns.to_dict(),
                "action_norm": na.to_dict(),
                "window": rc["window"],
                "dataset": rc["dataset"],
                "state_key": rc["state_key"],
                "action_key": rc["action_key"],
                "seed": seed,
                "train_episodes": train_ids,
                "test_episodes": test_ids,
                "loss_history": hist,
            },
        )
        models[name] = model
    return {"rmse": results, "models": models, "norm": (ns, na)}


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
    bcfg = BackboneConfig(
        frame_dim=space.components.shape[0], word_dim=videos[0].words.shape[1], **cfg["backbone"]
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
    )
    save_backbone(backbone, space, ckpt_root / "backbone.safetensors", {"history": phist, "human": hc})
    torch.manual_seed(pc["seed"] + 1)
    random_backbone = Backbone(bcfg).freeze()
    save_backbone(
        random_backbone, space, ckpt_root / "random_backbone.safetensors", {"initialisation": "random"}
    )
    t_pre = time.time() - t_start
    # 2. adapters and baselines per seed; Table 6.1
    rc = cfg["robot"]
    episodes = load_robot_episodes(_path(rc["dataset"]), rc["state_key"], rc["action_key"])
    per_seed = [
        run_seed(
            cfg, seed, episodes, {"pretrained": backbone, "random": random_backbone}, ckpt_root, curves_root
        )
        for seed in range(cfg["seeds"])
    ]
    methods = list(cfg["baselines"]["methods"]) + list(METHODS)
    rmse: dict[str, dict] = {}
    for h in cfg["horizons"]:
        for m in methods:
            for k in cfg["eval_epochs"]:
                rmse.setdefault(h, {}).setdefault(m, {})[f"epochs_{k}"] = ev.aggregate(
                    [r["rmse"][m][f"epochs_{k}"][h] for r in per_seed]
                )
    metrics: dict[str, Any] = {
        "dynamics_rmse": rmse,
        "rmse_space": "normalised state (training-window mean/std)",
        "pretrain_history": phist,
    }
    ev.rmse_figure(rmse, list(cfg["horizons"]), methods, max(cfg["eval_epochs"]), out / "dynamics_rmse.png")
    for h in cfg["horizons"]:  # the evaluation curves: mean RMSE over seeds after each of eval_epochs
        curve = CurveLog(curves_root, f"dynamics_rmse/{h}")
        curve.start([])
        for k in sorted(cfg["eval_epochs"]):
            curve.log({"epoch": k, **{m: rmse[h][m][f"epochs_{k}"]["mean"] for m in methods}})
    write_summary(curves_root)
    # 3. analogies in the shared latent space (seed 0's adapters; all windows: no labels are used)
    seg = read_segments(human_root)
    first = per_seed[0]
    ns, na = first["norm"]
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
    timings = {"pretrain_seconds": round(t_pre, 1), "seconds": round(time.time() - t_start, 1)}
    write_atomic(out / "metrics.json", json.dumps(metrics, indent=2))
    log.info(
        "video2skill: full-horizon RMSE %s",
        json.dumps({m: rmse["full"][m] for m in methods} if "full" in rmse else {}),
    )
    return {**metrics, "timings": timings}
