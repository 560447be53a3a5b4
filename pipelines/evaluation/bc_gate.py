"""The behaviour-cloning gate: what a frozen backbone gives a BC head, measured before any rollout.

    episode_action_mse(policy, feats, proprio, actions)   # per held-out episode, normalised actions
    placement_probe_r2(X, Y)                               # h -> object / goal position, by placement
    gate_metrics(cfg)                                      # stage bc_gate's metrics (BcGateConfig)

Both read demonstrations only. The head is the exact BC head stage `bc` trained on the task's demo
subset; it is scored on the task's other recorded demonstrations (`held_out`: other placements of
the objects and the goal). The probe is a ridge map from a frame's features to a position, fitted
within one task and scored on a placement it did not see (leave one episode out), against predicting
the training placements' mean: R^2 > 0 means the features locate the object / goal at a new placement.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from models.bc.policy import BCPolicy, PolicyConfig
from models.bc.training import normalise
from models.core.checkpoint_io import load_checkpoint
from models.core.feature_stats import effective_rank
from models.core.intervals import percentile_interval
from pipelines.config import ConfigError, StageConfig, stage_output
from pipelines.data.bc_grid import init_name, methods_of, policy_dir
from pipelines.data.demo_subsets import load_subset, subset_name
from pipelines.data.episode_arrays import load_episodes
from pipelines.evaluation.bootstrap import hierarchical_bootstrap
from pipelines.evaluation.policy_runner import PROPRIO_DIMS
from pipelines.shared_config import BcGrid, BcTasks, MethodSpec

ALPHAS = (0.1, 1.0, 10.0, 100.0, 1000.0)  # ridge penalties, chosen per fold on its training episodes


@torch.no_grad()
def episode_action_mse(
    policy: BCPolicy,
    feats: list[torch.Tensor],
    proprio: list[torch.Tensor] | None,
    actions: list[torch.Tensor],
) -> np.ndarray:
    """The head's mean squared error on each episode's normalised actions: feats[i] (T_i, D) frozen
    features (D = 0 for proprioception only), proprio[i] (T_i, P) normalised, actions[i] (T_i, A)
    normalised with the training demos' statistics -> (E,)."""
    policy.eval()
    out = []
    for i, (f, a) in enumerate(zip(feats, actions, strict=True)):
        p = None if proprio is None else proprio[i]
        pred = policy.head_forward(policy.body(f), p)  # (T_i, A)
        out.append(float(((pred - a) ** 2).mean()))
    return np.asarray(out)


def _ridge_fit(x: np.ndarray, y: np.ndarray, alpha: float) -> tuple[np.ndarray, ...]:
    """Ridge on standardised x (N, D) -> y (N, k); returns what _ridge_predict needs."""
    mu, sd = x.mean(0), x.std(0) + 1e-6
    xs = (x - mu) / sd
    y_mu = y.mean(0)
    # dual form: (X X^T + alpha I)^-1 y, cheap when N < D (1280-D ImageNet features)
    k = xs @ xs.T  # (N, N)
    coef = np.linalg.solve(k + alpha * np.eye(len(k)), y - y_mu)  # (N, k)
    return mu, sd, xs.T @ coef, y_mu  # w (D, k)


def _ridge_predict(model: tuple[np.ndarray, ...], x: np.ndarray) -> np.ndarray:
    mu, sd, w, y_mu = model
    return ((x - mu) / sd) @ w + y_mu


def _fold(xs: list[np.ndarray], ys: list[np.ndarray], i: int, alpha: float) -> tuple[float, float]:
    """Episode i held out: (sum of squared errors of a fit on the others, sum of squares about their mean)."""
    xt = np.concatenate([x for j, x in enumerate(xs) if j != i])
    yt = np.concatenate([y for j, y in enumerate(ys) if j != i])
    pred = _ridge_predict(_ridge_fit(xt, yt, alpha), xs[i])
    return float(((pred - ys[i]) ** 2).sum()), float(((ys[i] - yt.mean(0)) ** 2).sum())


def placement_probe_r2(xs: list[np.ndarray], ys: list[np.ndarray], alphas=ALPHAS) -> float:
    """R^2 of a ridge map from features xs[i] (T_i, D) to targets ys[i] (T_i, k), each episode (one
    placement) held out in turn; the penalty is chosen on the other episodes alone (an inner leave-one-
    episode-out). 1 - sum SSE / sum of squares about the training episodes' mean (0: no better than
    the mean of the placements seen). Needs at least 3 episodes."""
    if len(xs) < 3:
        raise ValueError(f"a placement probe needs at least 3 episodes, got {len(xs)}")
    sse = sst = 0.0
    for i in range(len(xs)):
        train_x, train_y = xs[:i] + xs[i + 1 :], ys[:i] + ys[i + 1 :]
        inner = [sum(_fold(train_x, train_y, j, a)[0] for j in range(len(train_x))) for a in alphas]
        e, t = _fold(xs, ys, i, alphas[int(np.argmin(inner))])
        sse, sst = sse + e, sst + t
    return 1.0 - sse / max(sst, 1e-12)


class BcGateConfig(StageConfig):
    """conf/bc_gate.yaml, with the shared sections the gate reads (the grid of stage bc's heads)."""

    SHARED = {"bc_tasks": "bc_tasks", "bc_grid": "bc_grid"}
    demos: int  # the demo subset whose heads are scored
    targets: dict[str, tuple[int, int]]  # probe targets: [start, stop) slices of observation.state
    comparisons: list[tuple[str, str]]  # paired held-out MSE differences a - b
    bootstrap: int
    bootstrap_seed: int
    threads: int
    bc_tasks: BcTasks
    bc_grid: BcGrid


def _features(method: str, spec: MethodSpec, task: str, seed: int) -> dict[str, torch.Tensor]:
    """Stage bc_features' copy-0 features of every episode of (method, task, init), (T, D) each."""
    if spec.backbone == "none":
        return {}
    folder = stage_output("checkpoints") / "bc_features" / method / task / init_name(spec, seed)
    tensors, _, _ = load_checkpoint(folder)
    return {k: v[0] for k, v in tensors.items() if k.startswith("episode_")}


def _task_scores(
    cfg: BcGateConfig, method: str, task: str, seed: int, episodes: dict, demo_ids: list, held_ids: list
) -> tuple[np.ndarray, dict, float]:
    """(held-out MSE per episode, {target: probe R^2}, effective rank) of one method, task, seed."""
    spec = cfg.bc_grid.protocols["frozen"][method]
    tensors, meta, _ = load_checkpoint(
        policy_dir(stage_output("checkpoints") / "bc", "frozen", cfg.demos, method, task, seed)
    )
    policy = BCPolicy(PolicyConfig(**meta["policy"]))
    policy.load_state_dict(tensors)
    if meta["episodes"] != demo_ids:
        raise ConfigError(
            f"{method}/{task}/seed_{seed}: trained on episodes {meta['episodes']}, "
            f"subset {subset_name(cfg.demos)} is {demo_ids} (rerun stage bc)"
        )
    feats = _features(method, spec, task, seed)
    missing = [e for e in held_ids + demo_ids if feats and f"episode_{e}" not in feats]
    if missing:
        raise ConfigError(
            f"{method}/{task}: no bc_features of episode(s) {missing} (rerun stage bc_features)"
        )

    def x(e: int) -> torch.Tensor:  # the head's image input of episode e: (T, D), D = 0 for no image
        return feats[f"episode_{e}"] if feats else torch.zeros(len(episodes[e].action), 0)

    ps = meta["proprio_stats"]
    proprio = None if ps is None else [normalise(episodes[e].state[:, :PROPRIO_DIMS], ps) for e in held_ids]
    actions = [normalise(episodes[e].action, meta["action_stats"]) for e in held_ids]
    mse = episode_action_mse(policy, [x(e) for e in held_ids], proprio, actions)
    probe_x = [x(e).numpy() if feats else episodes[e].state[:, :PROPRIO_DIMS] for e in demo_ids + held_ids]
    probes = {
        name: round(
            placement_probe_r2(probe_x, [episodes[e].state[:, lo:hi] for e in demo_ids + held_ids]), 4
        )
        for name, (lo, hi) in cfg.targets.items()
    }
    rank = effective_rank(np.concatenate([probe_x[i] for i in range(len(demo_ids))])) if feats else 0.0
    return mse, probes, rank


def _scores(cfg: BcGateConfig, methods: list[str], tasks: list[str]) -> tuple[np.ndarray, dict, dict, int]:
    """(held-out MSE (methods, tasks, seeds, held-out episodes), probe R^2 per method and target,
    effective ranks per method, held-out episodes per task): probes and ranks once per backbone
    initialisation (per seed at random init)."""
    root = stage_output(cfg.bc_tasks.dataset)
    seeds = list(cfg.bc_grid.seeds)
    held = {t: load_subset(root, "held_out", [t]) for t in tasks}
    n_held = min(len(v) for v in held.values())
    if n_held < 1:
        raise ConfigError(f"{root}: a task has no held-out demonstration; record more episodes per task")
    mse = np.zeros((len(methods), len(tasks), len(seeds), n_held))
    probes: dict[str, dict[str, list[float]]] = {m: {k: [] for k in cfg.targets} for m in methods}
    ranks: dict[str, list[float]] = {m: [] for m in methods}
    for ti, task in enumerate(tqdm(tasks, desc="bc gate", unit="task")):
        demo_ids, held_ids = load_subset(root, subset_name(cfg.demos), [task]), held[task][:n_held]
        episodes = {e.index: e for e in load_episodes(root, None, 16, demo_ids + held_ids, desc=task)}
        for mi, method in enumerate(methods):
            for si, seed in enumerate(seeds):
                m, p, r = _task_scores(cfg, method, task, seed, episodes, demo_ids, held_ids)
                mse[mi, ti, si] = m
                if si == 0 or init_name(cfg.bc_grid.protocols["frozen"][method], seed) != "pretrained":
                    for k, v in p.items():
                        probes[method][k].append(v)
                    ranks[method].append(r)
    return mse, probes, ranks, n_held


def gate_metrics(cfg: BcGateConfig) -> dict[str, Any]:
    """Stage bc_gate's metrics: the protocol, held-out action MSE per method and the configured
    paired differences (hierarchical bootstrap: training seeds, then held-out episodes within each
    task), the placement probes' R^2 and the features' effective rank."""
    methods = methods_of(cfg.bc_grid, "frozen", cfg.demos)
    tasks = cfg.bc_tasks.of(cfg.demos)
    mse, probes, ranks, n_held = _scores(cfg, methods, tasks)
    boots = hierarchical_bootstrap(mse, cfg.bootstrap, cfg.bootstrap_seed)
    metrics: dict[str, Any] = {
        "protocol": {
            "demos": cfg.demos,
            "tasks": tasks,
            "seeds": list(cfg.bc_grid.seeds),
            "heldout_episodes_per_task": n_held,
        },
        "heldout_action_mse": {m: round(float(mse[i].mean()), 5) for i, m in enumerate(methods)},
        "heldout_action_mse_diff": {},
        "probe_r2": {m: {k: round(float(np.mean(v)), 4) for k, v in probes[m].items()} for m in methods},
        "effective_rank": {m: round(float(np.median(ranks[m])), 3) for m in methods},
    }
    for a, b in cfg.comparisons:
        if a in methods and b in methods:
            i, j = methods.index(a), methods.index(b)
            metrics["heldout_action_mse_diff"][f"{a}_vs_{b}"] = percentile_interval(
                boots[:, i] - boots[:, j], mse[i].mean() - mse[j].mean(), 0.95, digits=4
            )
    return metrics
