"""DVC stage `video2skill`: backbone, cyclic homomorphisms, Table 6.1, analogies, zero-shot skills.

Needs: datasets/human_corpus + datasets/embeddings/human_corpus (pretraining), a robot LeRobot
dataset (default datasets/metaworld_demos), conf/video2skill.yaml (+ profile).
    efm stage video2skill
    efm stage video2skill --profile smoke --output /tmp/v2s
Writes reports/video2skill/: metrics.json (backbone_probe + backbone_gate_holds: the probe gate;
dynamics_rmse.<horizon>.<method>.<budget> = {mean, se, n_seeds} with budget converged | equal_updates |
epochs_<k>; dynamics_rmse_diff[_equal_updates|_perturbed].<horizon>.video2skill_vs_<control> = paired
{mean, ci95_low, ci95_high, n_seeds}; dynamics_rmse_perturbed; validation; analogy_score; zero_shot_dtw),
dynamics_rmse.png, tsne.png, analogies.csv, videos/*.mp4, curves/ (DVC plots: backbone train/val loss,
every model's train_loss and val per epoch, the mean test RMSE after each of eval_epochs);
checkpoints/video2skill/{backbone,random_backbone}.safetensors and <method>/seed_<k>/model.safetensors.
Protocol: ONE backbone is pretrained (pretrain.seed; soft-DTW gamma relative to the frame cost scale,
decoded length K * F = the human videos' length, early-stopped on the validation videos) and frozen;
the probe gate scores its events against a random backbone's on the held-out human videos. Per training
seed the robot episodes are split into test (test_fraction), validation (val_fraction of the rest) and
fitting episodes; states/actions are standardised with fitting-window statistics; every model (PETS
baselines; Video2Skill with the pretrained, a random or no backbone; a causal Video2Skill trained on
action prefixes and scored without future actions) trains for `epochs`, keeps its best validation epoch
(`converged`), and is also scored after exactly `equal_updates` updates and after each of eval_epochs.
The test windows, and the perturbed-action windows replayed in Metaworld, are scored at those budgets
only. No setting in conf/video2skill.yaml was chosen on test windows since the validation split exists.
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
from models.video2skill_training import (
    load_backbone,
    load_cyclic,
    pretrain_backbone,
    save_backbone,
    save_cyclic,
    train_adapters,
)
from pipelines.config import ConfigError, Outputs, as_outputs
from pipelines.data.robot_windows import Normaliser, load_robot_episodes, make_windows, split_episodes
from pipelines.evaluation import video2skill_eval as ev
from pipelines.job_pool import n_workers, spawn_pool

log = logging.getLogger(__name__)
METHODS = ("video2skill", "video2skill_random_backbone")  # the two backbones of the analogies / zero-shot
ADAPTER_METHODS = (*METHODS, "no_backbone", "causal")  # every model trained through the cyclic adapters
BUDGETS_FIXED = ("converged", "equal_updates")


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


def _windows(episodes, ids, rc):
    keep = set(ids)
    return make_windows([e for e in episodes if e.episode in keep], rc["window"], rc["stride"])


def run_seed(
    cfg: dict,
    seed: int,
    episodes,
    backbones: dict[str, Backbone],
    ckpt_root: Path,
    curves_root: Path | None = None,
    perturbed=None,
) -> dict:
    """Every method for one training seed -> {"rmse": {method: {budget: {horizon: rmse}}}, "val":
    {method: best validation full-horizon RMSE}, "models", "norm"}. Splits: test episodes (seeded),
    then validation episodes out of the rest (seeded); statistics, training and every choice (the
    epoch kept) use the fitting and validation episodes only, and the test windows are scored at the
    reported budgets alone: `epochs_<k>` (cfg eval_epochs), `equal_updates` (after exactly that many
    optimiser updates) and `converged` (the weights of the best validation epoch within `epochs`).
    `perturbed` (RobotWindows from the simulator, optional): scored at `converged` as `perturbed`."""

    def curves(name: str) -> CurveLog | None:
        return None if curves_root is None else CurveLog(curves_root, f"{name}/seed_{seed}")

    rc = cfg["robot"]
    train_ids, test_ids = split_episodes([e.episode for e in episodes], seed, rc["test_fraction"])
    fit_ids, val_ids = split_episodes(train_ids, 1_000_003 * (seed + 1), rc["val_fraction"])
    fit_w, val_w, test_w = (_windows(episodes, ids, rc) for ids in (fit_ids, val_ids, test_ids))
    for part, w in (("fitting", fit_w), ("validation", val_w), ("test", test_w)):
        if not len(w):
            raise ConfigError(
                f"video2skill seed {seed}: no {part} window of {rc['window']} states (episodes too short "
                f"or too few for test_fraction {rc['test_fraction']} / val_fraction {rc['val_fraction']})"
            )
    ns, na = Normaliser.fit(fit_w.states), Normaliser.fit(fit_w.actions)
    S_va, A_va, S_te, A_te = ns(val_w.states), na(val_w.actions), ns(test_w.states), na(test_w.actions)
    if perturbed is not None:
        keep = np.isin(perturbed.episode, test_ids)
        S_pe, A_pe = ns(perturbed.states[keep]), na(perturbed.actions[keep])
    eval_at, horizons, U = set(cfg["eval_epochs"]), cfg["horizons"], int(cfg["equal_updates"])
    log.info(
        "seed %d: %d fit windows (%d episodes), %d validation (%d), %d test (%d)",
        seed, len(fit_w), len(fit_ids), len(val_w), len(val_ids), len(test_w), len(test_ids),
    )
    results: dict[str, dict] = {}
    val_best: dict[str, dict] = {}
    seconds: dict[str, float] = {}

    def hooks(name, predict):
        """validate / on_epoch / on_update for one model; the test windows only at the budgets."""
        vals: list[float] = []

        def validate(model):
            vals.append(ev.horizon_rmse(predict(model, S_va, A_va), S_va, {"full": 0})["full"])
            return vals[-1]

        def on_epoch(epoch, model):
            if epoch in eval_at:
                results.setdefault(name, {})[f"epochs_{epoch}"] = ev.horizon_rmse(
                    predict(model, S_te, A_te), S_te, horizons
                )

        def on_update(n, model):
            if n == U:
                model.eval()
                results.setdefault(name, {})["equal_updates"] = ev.horizon_rmse(
                    predict(model, S_te, A_te), S_te, horizons
                )
                model.train()

        def converged(model):
            r = results.setdefault(name, {})
            if "equal_updates" not in r:
                raise ConfigError(
                    f"video2skill: {name} made fewer than equal_updates = {U} optimiser updates in "
                    f"{cfg['epochs']} epochs; lower equal_updates or raise epochs"
                )
            r["converged"] = ev.horizon_rmse(predict(model, S_te, A_te), S_te, horizons)
            if perturbed is not None:
                r["perturbed"] = ev.horizon_rmse(predict(model, S_pe, A_pe), S_pe, horizons)
            best = int(np.argmin(vals))
            val_best[name] = {"val_full_rmse": vals[best], "best_epoch": best + 1}

        return validate, on_epoch, on_update, converged

    bc = cfg["baselines"]
    s, a, s1 = transitions(fit_w, ns, na)
    for name in bc["methods"]:
        t0 = time.time()
        members, prob = BASELINES[name]
        torch.manual_seed(seed)
        model = DynamicsEnsemble(
            DynamicsConfig(s.shape[1], a.shape[1], bc["hidden"], bc["n_layers"], members, prob)
        )
        validate, on_epoch, on_update, converged = hooks(name, ev.predict_baseline)
        train_epochs(
            model, s, a, s1, cfg["epochs"], seed, bc["batch_size"], bc["lr"],
            on_epoch=on_epoch, curves=curves(name), validate=validate, on_update=on_update,
        )
        converged(model)
        seconds[name] = round(time.time() - t0, 1)
    ac = cfg["adapters"]
    frame_dim, word_dim = backbones["pretrained"].cfg.frame_dim, backbones["pretrained"].cfg.word_dim
    acfg = AdapterConfig(
        state_dim=s.shape[1], action_dim=a.shape[1], hidden=ac["hidden"], gamma=ac["gamma"], band=ac["band"],
        skip=ac["skip"],
    )
    models = {}
    for name in ADAPTER_METHODS:
        t0 = time.time()
        backbone = {"video2skill_random_backbone": backbones["random"], "no_backbone": None}.get(
            name, backbones["pretrained"]
        )
        torch.manual_seed(seed)
        model = CyclicHomomorphism(backbone, acfg, frame_dim, word_dim)
        predict = ev.predict_video2skill_causal if name == "causal" else ev.predict_video2skill
        validate, on_epoch, on_update, converged = hooks(name, predict)
        hist = train_adapters(
            model, ns(fit_w.states), na(fit_w.actions), cfg["epochs"], seed, ac["batch_size"], ac["lr"],
            on_epoch=on_epoch, desc=f"{name}/{seed}", curves=curves(name), validate=validate,
            on_update=on_update, prefixes=name == "causal",
        )
        converged(model)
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
                "fit_episodes": fit_ids,
                "validation_episodes": val_ids,
                "test_episodes": test_ids,
                "loss_history": hist,
                **val_best[name],
            },
        )
        models[name] = model
        seconds[name] = round(time.time() - t0, 1)
    log.info("seed %d: seconds per method %s", seed, seconds)
    return {"rmse": results, "val": val_best, "models": models, "norm": (ns, na), "seconds": seconds}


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
    r = run_seed(job["cfg"], job["seed"], job["episodes"], backbones, ckpt_root, Path(job["curves_root"]),
                 job["perturbed"])
    return {k: v for k, v in r.items() if k not in ("models", "norm")}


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
    out = vp.probe(feats, labels, *ids, n_boot=pc["n_boot"], seed=pc["seed"],
                   pairs=(("pretrained", "random"), ("pretrained", "position")))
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
    log.info("backbone: soft-DTW gamma %.4f = %.3g x the frame cost scale %.4f", gamma, pc["gamma_relative"], cost_scale)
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
        dict(cfg=cfg, seed=seed, episodes=episodes, ckpt_root=str(ckpt_root), curves_root=str(curves_root),
             perturbed=perturbed)
        for seed in range(cfg["seeds"])
    ]
    workers = min(n_workers(cfg["workers"]), len(jobs))
    log.info("video2skill: %d seeds over %d process(es)", len(jobs), workers)
    if workers == 1:
        per_seed = [seed_job(j) for j in jobs]
    else:
        with spawn_pool(workers, initializer=_worker_init) as pool:
            per_seed = list(pool.imap(seed_job, jobs))
    methods = list(cfg["baselines"]["methods"]) + list(ADAPTER_METHODS)
    budgets = [f"epochs_{k}" for k in cfg["eval_epochs"]] + list(BUDGETS_FIXED)
    rmse: dict[str, dict] = {}
    rmse_perturbed: dict[str, dict] = {}
    for h in cfg["horizons"]:
        for m in methods:
            for k in budgets:
                rmse.setdefault(h, {}).setdefault(m, {})[k] = ev.aggregate([r["rmse"][m][k][h] for r in per_seed])
            if perturbed is not None:
                rmse_perturbed.setdefault(h, {})[m] = ev.aggregate([r["rmse"][m]["perturbed"][h] for r in per_seed])
    val = {m: [r["val"][m]["val_full_rmse"] for r in per_seed] for m in methods}
    best_pets = min(cfg["baselines"]["methods"], key=lambda m: float(np.mean(val[m])))  # chosen on validation
    others = {"random_backbone": "video2skill_random_backbone", "no_backbone": "no_backbone", "causal": "causal",
              "best_pets": best_pets}

    def diffs(budget: str, key: str = "rmse") -> dict:
        return {
            h: {
                f"video2skill_vs_{o}": ev.paired_interval(
                    [r["rmse"]["video2skill"][budget][h] for r in per_seed], [r["rmse"][m][budget][h] for r in per_seed]
                )
                for o, m in others.items()
            }
            for h in cfg["horizons"]
        }

    full_v2s, full_pets = rmse["full"]["video2skill"]["converged"]["mean"], rmse["full"][best_pets]["converged"]["mean"]
    metrics: dict[str, Any] = {
        "backbone_probe": gate,
        "backbone_gate_holds": all(gate["diff"]["pretrained_vs_random"][t]["ci95_low"] > 0 for t in ("step", "primitive")),
        "backbone_gamma": {"gamma": round(gamma, 5), "relative": pc["gamma_relative"], "frame_cost_scale": round(cost_scale, 5)},
        "dynamics_rmse": rmse,
        "dynamics_rmse_diff": diffs("converged"),
        "dynamics_rmse_diff_equal_updates": diffs("equal_updates"),
        "best_pets": best_pets,
        "best_pets_full_rmse_ratio": round(full_pets / full_v2s, 3),
        "validation": {
            m: {"val_full_rmse": ev.aggregate(val[m]), "best_epoch": [r["val"][m]["best_epoch"] for r in per_seed]}
            for m in methods
        },
        "budgets": {
            "converged": f"weights of the best validation epoch within {cfg['epochs']} epochs",
            "equal_updates": f"after exactly {cfg['equal_updates']} optimiser updates",
            "epochs_k": "after k epochs (the paper's Table 6.1 budget; updates per epoch differ by method)",
        },
        "rmse_space": "normalised state (fitting-window mean/std)",
        "pretrain_history": phist,
    }
    if perturbed is not None:
        metrics["dynamics_rmse_perturbed"] = rmse_perturbed
        metrics["dynamics_rmse_diff_perturbed"] = diffs("perturbed")
        metrics["perturbed"] = {"windows": len(perturbed), "noise": pt["noise"], "replay_max_abs_error": replay_error}
    ev.rmse_figure(rmse, list(cfg["horizons"]), methods, "converged", out / "dynamics_rmse.png")
    for h in cfg["horizons"]:  # the evaluation curves: mean RMSE over seeds after each of eval_epochs
        curve = CurveLog(curves_root, f"dynamics_rmse/{h}")
        curve.start([])
        for k in sorted(cfg["eval_epochs"]):
            curve.log({"epoch": k, **{m: rmse[h][m][f"epochs_{k}"]["mean"] for m in methods}})
    write_summary(curves_root)
    # 3. analogies in the shared latent space (seed 0's adapters; all windows: no labels are used)
    first = {"models": {}}
    for name in METHODS:  # seed 0's models, from their checkpoints
        first["models"][name], meta0 = load_cyclic(ckpt_root / name / "seed_0" / "model.safetensors")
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
        "seconds_by_method": {m: round(sum(r["seconds"][m] for r in per_seed), 1) for m in methods},
    }
    write_atomic(out / "metrics.json", json.dumps(metrics, indent=2))
    log.info(
        "video2skill: full-horizon RMSE %s",
        json.dumps({m: rmse["full"][m] for m in methods} if "full" in rmse else {}),
    )
    return {**metrics, "timings": timings}
