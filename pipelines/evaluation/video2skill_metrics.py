"""Video2Skill's dynamics results over the seeds: per robot-data size, then metrics.json's rows.

    sweep, labels = summarise_sweep(cfg, per_seed)       # per_seed: video2skill_protocol.run_seeds
    metrics = dynamics_metrics(cfg, sweep, labels, human, perturbed, replay_error)
    write_figures(cfg, sweep, labels, out, curves_root)    # then models.core.train_curves.write_summary

dynamics_rmse.<horizon>.<method>.<budget> = {mean, se, n_seeds} at the largest size (budget
converged | equal_updates | epochs_<k>); dynamics_rmse_diff[_equal_updates|_perturbed].<horizon>.
video2skill_vs_<control> = paired {mean, ci95_low, ci95_high, n_seeds}; data_sweep.<size>: the same
rows at each smaller size; headline: the acceptance rows at the smallest size.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from models.core.intervals import paired_t_interval
from models.core.train_curves import CurveLog
from pipelines.evaluation import video2skill_eval as ev
from pipelines.evaluation.video2skill_backbone import HumanSide
from pipelines.evaluation.video2skill_config import Video2SkillConfig
from pipelines.evaluation.video2skill_protocol import size_labels


def _pairs(best_pets: str, largest: bool) -> dict[str, str]:
    """The controls Video2Skill is compared with (name in the metrics -> method)."""
    pairs = {
        "random_backbone": "video2skill_random_backbone",
        "no_backbone": "no_backbone",
        "best_pets": best_pets,
    }
    return {**pairs, "noncausal": "video2skill_noncausal"} if largest else pairs


def summarise_size(cfg: Video2SkillConfig, per_seed: list[dict], size: str, largest: bool) -> dict:
    """One robot-data size over the seeds: RMSE per horizon / method / budget (mean, se), the paired
    differences video2skill - control per budget, the best PETS model (chosen on validation) and its
    full-horizon RMSE over Video2Skill's."""
    methods = list(per_seed[0]["rmse"][size])
    budgets = list(per_seed[0]["rmse"][size]["video2skill"])
    rmse = {
        h: {
            m: {k: ev.aggregate([r["rmse"][size][m][k][h] for r in per_seed]) for k in budgets}
            for m in methods
        }
        for h in cfg.horizons
    }
    val = {m: [r["val"][size][m]["val_full_rmse"] for r in per_seed] for m in methods}
    best_pets = min(cfg.baselines.methods, key=lambda m: float(np.mean(val[m])))
    pairs = _pairs(best_pets, largest)

    def diffs(budget: str) -> dict:
        return {
            h: {
                f"video2skill_vs_{o}": paired_t_interval(
                    [r["rmse"][size]["video2skill"][budget][h] for r in per_seed],
                    [r["rmse"][size][m][budget][h] for r in per_seed],
                )
                for o, m in pairs.items()
            }
            for h in cfg.horizons
        }

    out = {
        "fit_windows": ev.aggregate([r["windows"][size] for r in per_seed]),
        "dynamics_rmse": rmse,
        "dynamics_rmse_diff": diffs("converged"),
        "best_pets": best_pets,
        "best_pets_full_rmse_ratio": round(
            rmse["full"][best_pets]["converged"]["mean"] / rmse["full"]["video2skill"]["converged"]["mean"], 3
        ),
        "validation": {
            m: {
                "val_full_rmse": ev.aggregate(val[m]),
                "best_epoch": [r["val"][size][m]["best_epoch"] for r in per_seed],
            }
            for m in methods
        },
    }
    if "equal_updates" in budgets:
        out["dynamics_rmse_diff_equal_updates"] = diffs("equal_updates")
    if "perturbed" in budgets:
        out["dynamics_rmse_diff_perturbed"] = diffs("perturbed")
    return out


def summarise_sweep(cfg: Video2SkillConfig, per_seed: list[dict]) -> tuple[dict[str, dict], list[str]]:
    """summarise_size at every robot-data size -> ({size: summary}, the sizes smallest first)."""
    labels = size_labels(cfg.robot.fit_windows)
    return {size: summarise_size(cfg, per_seed, size, size == labels[-1]) for size in labels}, labels


def top_rmse(cfg: Video2SkillConfig, sweep: dict) -> dict:
    """dynamics_rmse at the largest size without the perturbed windows' budget."""
    return {
        h: {
            m: {k: v for k, v in b.items() if k != "perturbed"}
            for m, b in sweep["all"]["dynamics_rmse"][h].items()
        }
        for h in cfg.horizons
    }


def _headline(smallest: dict, size: str) -> dict:
    full = smallest["dynamics_rmse_diff"]["full"]
    return {
        "fit_windows": size,
        "video2skill_vs_random_backbone": full["video2skill_vs_random_backbone"],
        "video2skill_vs_no_backbone": full["video2skill_vs_no_backbone"],
        "best_pets": smallest["best_pets"],
        "best_pets_full_rmse_ratio": smallest["best_pets_full_rmse_ratio"],
        "measures": "causal models, full-horizon test RMSE at the smallest robot-data size (data_sweep.<size>)",
    }


def dynamics_metrics(
    cfg: Video2SkillConfig,
    sweep: dict,
    labels: list[str],
    human: HumanSide,
    perturbed=None,
    replay_error=None,
) -> dict[str, Any]:
    """metrics.json up to the analogies: the probe gate, the backbone's gamma, Table 6.1 at the largest
    size, the data sweep, and (with `perturbed` windows) their rows."""
    top, gate = sweep["all"], human.gate
    metrics: dict[str, Any] = {
        "backbone_probe": gate,
        "backbone_gate_holds": all(
            gate["diff"]["pretrained_vs_random"][t]["ci95_low"] > 0 for t in ("step", "primitive")
        ),
        "backbone_gamma": {
            "gamma": round(human.gamma, 5),
            "relative": cfg.pretrain.gamma_relative,
            "frame_cost_scale": round(human.cost_scale, 5),
        },
        "headline": _headline(sweep[labels[0]], labels[0]),
        "dynamics_rmse": top_rmse(cfg, sweep),
        "dynamics_rmse_diff": top["dynamics_rmse_diff"],
        "dynamics_rmse_diff_equal_updates": top["dynamics_rmse_diff_equal_updates"],
        "best_pets": top["best_pets"],
        "best_pets_full_rmse_ratio": top["best_pets_full_rmse_ratio"],
        "validation": top["validation"],
        "data_sweep": {
            size: {k: v for k, v in sweep[size].items() if k != "validation"} for size in labels[:-1]
        },
        "budgets": {
            "converged": f"weights of the best validation epoch within {cfg.epochs} epochs",
            "equal_updates": f"after exactly {cfg.equal_updates} optimiser updates",
            "epochs_k": "after k epochs (the paper's Table 6.1 budget; updates per epoch differ by method)",
        },
        "causal": "every model but video2skill_noncausal predicts s_t from s_0 and a_0..a_{t-1} only",
        "rmse_space": "normalised state (mean/std of the seed's whole fitting pool, the same at every size)",
        "pretrain_history": human.history,
    }
    if perturbed is not None:
        metrics["dynamics_rmse_perturbed"] = {
            h: {m: b["perturbed"] for m, b in top["dynamics_rmse"][h].items()} for h in cfg.horizons
        }
        metrics["dynamics_rmse_diff_perturbed"] = top["dynamics_rmse_diff_perturbed"]
        metrics["perturbed"] = {
            "windows": len(perturbed),
            "noise": cfg.perturbed.noise,
            "replay_max_abs_error": replay_error,
        }
    return metrics


def write_figures(
    cfg: Video2SkillConfig, sweep: dict, labels: list[str], out: Path, curves_root: Path
) -> None:
    """dynamics_rmse.png, data_sweep.png and the evaluation curves (mean RMSE over seeds after each of
    eval_epochs, per horizon) under `curves_root` (the caller writes the curves' summary)."""
    rmse = top_rmse(cfg, sweep)
    methods = list(rmse["full"])
    ev.rmse_figure(rmse, list(cfg.horizons), methods, "converged", out / "dynamics_rmse.png")
    ev.sweep_figure(sweep, labels, methods, out / "data_sweep.png")
    for h in cfg.horizons:
        curve = CurveLog(curves_root, f"dynamics_rmse/{h}")
        curve.start([])
        for k in sorted(cfg.eval_epochs):
            curve.log({"epoch": k, **{m: rmse[h][m][f"epochs_{k}"]["mean"] for m in methods}})
