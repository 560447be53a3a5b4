"""Video2Skill's dynamics protocol for one training seed: splits, the robot-data sweep, every model.

    per_seed = run_seeds(cfg, episodes, ckpt_root, curves_root, perturbed)   # every seed, over processes
    r = run_seed(cfg, seed, episodes, backbones, ckpt_root, curves_root, perturbed)
    r["rmse"][size][method][budget][horizon], r["val"][size][method] = {val_full_rmse, best_epoch}

Splits (by episode, seeded): test episodes, then validation episodes out of the rest; the remaining
fitting windows are the POOL. Each robot-data size n of `robot.fit_windows` trains on the first n of
one seeded permutation of the pool (so the sizes are nested and every method sees the same windows at
a size); "all" is the whole pool. States and actions are standardised with the pool's statistics at
every size, so all sizes are scored in one space. Validation and test windows are the same at every
size; the test windows are scored only at the reported budgets (`converged` = the best validation
epoch; at the largest size also `equal_updates` and `epochs_<k>`).

Every headline model is causal: the state at t comes from s_0 and a_0..a_{t-1} alone (PETS roll out
one step at a time; Video2Skill and its controls are trained on action prefixes and scored one prefix
per predicted state). `video2skill_noncausal` (the same model fed the whole window's actions, which
reveal where an expert is going) is trained at the largest size only and labelled as such.
The summaries over seeds are pipelines/evaluation/video2skill_metrics.py.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from models.core.train_curves import CurveLog
from models.video2skill.dynamics_baselines import BASELINES, DynamicsConfig, DynamicsEnsemble, train_epochs
from models.video2skill.model import AdapterConfig, Backbone, CyclicHomomorphism
from models.video2skill.training import load_backbone, load_cyclic, save_cyclic, train_adapters
from pipelines.config import ConfigError
from pipelines.data.robot_windows import Normaliser, RobotWindows, make_windows, split_episodes
from pipelines.evaluation import video2skill_eval as ev
from pipelines.evaluation.video2skill_config import AdapterSettings, RobotData, Video2SkillConfig
from pipelines.job_pool import n_workers, spawn_pool

log = logging.getLogger(__name__)
# adapter-trained models: the backbone each reads and whether it is scored causally
ADAPTER_METHODS = {
    "video2skill": ("pretrained", True),
    "video2skill_random_backbone": ("random", True),
    "no_backbone": (None, True),
    "video2skill_noncausal": ("pretrained", False),
}
NONCAUSAL = ("video2skill_noncausal",)  # trained at the largest robot-data size only


@dataclass
class SeedSplit:
    fit_ids: list[int]
    val_ids: list[int]
    test_ids: list[int]
    pool: RobotWindows  # every fitting window
    val: RobotWindows
    test: RobotWindows
    ns: Normaliser
    na: Normaliser
    # the validation / test (states, actions), normalised once with the pool's statistics
    val_norm: tuple[np.ndarray, np.ndarray] = field(init=False)
    test_norm: tuple[np.ndarray, np.ndarray] = field(init=False)

    def __post_init__(self) -> None:
        self.val_norm = self.ns(self.val.states), self.na(self.val.actions)
        self.test_norm = self.ns(self.test.states), self.na(self.test.actions)


def _windows(episodes, ids, rc: RobotData) -> RobotWindows:
    keep = set(ids)
    return make_windows([e for e in episodes if e.episode in keep], rc.window, rc.stride)


def split_seed(rc: RobotData, seed: int, episodes) -> SeedSplit:
    """Test / validation / fitting episodes of one seed, their windows and the pool's normalisers."""
    train_ids, test_ids = split_episodes([e.episode for e in episodes], seed, rc.test_fraction)
    fit_ids, val_ids = split_episodes(train_ids, 1_000_003 * (seed + 1), rc.val_fraction)
    parts = {
        name: _windows(episodes, ids, rc)
        for name, ids in (("fitting", fit_ids), ("validation", val_ids), ("test", test_ids))
    }
    for part, w in parts.items():
        if not len(w):
            raise ConfigError(
                f"video2skill seed {seed}: no {part} window of {rc.window} states (episodes too short "
                f"or too few for test_fraction {rc.test_fraction} / val_fraction {rc.val_fraction})"
            )
    pool = parts["fitting"]
    return SeedSplit(
        fit_ids,
        val_ids,
        test_ids,
        pool,
        parts["validation"],
        parts["test"],
        Normaliser.fit(pool.states),
        Normaliser.fit(pool.actions),
    )


def size_labels(fit_windows: list[int | str]) -> list[str]:
    """The robot-data sizes (robot.fit_windows) as metric keys, smallest first ("all" last)."""
    nums = sorted(int(s) for s in fit_windows if s != "all")
    if len(nums) != len(set(nums)) or any(n < 1 for n in nums):
        raise ConfigError(
            f"conf/video2skill.yaml robot.fit_windows: distinct positive sizes or 'all', not {fit_windows}"
        )
    return [str(n) for n in nums] + ["all"]


def subset(pool: RobotWindows, size: str, seed: int) -> RobotWindows:
    """The first `size` windows of the pool in one seeded order (nested across sizes); "all": the pool."""
    if size == "all":
        return pool
    n = int(size)
    if n > len(pool):
        raise ConfigError(
            f"video2skill: robot.fit_windows {n} > the {len(pool)} fitting windows of seed {seed}"
        )
    i = np.sort(np.random.default_rng([seed, 7]).permutation(len(pool))[:n])
    return RobotWindows(pool.states[i], pool.actions[i], pool.episode[i], pool.start[i], pool.task[i])


def transitions(windows: RobotWindows, norm_s: Normaliser, norm_a: Normaliser):
    """The (s_t, a_t, s_{t+1}) inside the windows, each frame once (windows overlap), in window order."""
    seen, s, a, s1 = set(), [], [], []
    for w in range(len(windows)):
        for t in range(windows.actions.shape[1]):
            key = (int(windows.episode[w]), int(windows.start[w]) + t)
            if key not in seen:
                seen.add(key)
                s.append(windows.states[w, t])
                a.append(windows.actions[w, t])
                s1.append(windows.states[w, t + 1])
    return norm_s(np.stack(s)), norm_a(np.stack(a)), norm_s(np.stack(s1))


def passes_per_epoch(n: int, batch_size: int, min_updates: int) -> int:
    """Passes over n examples that make an epoch of at least `min_updates` optimiser updates."""
    return max(1, int(np.ceil(min_updates / max(1, int(np.ceil(n / batch_size))))))


class Scorer:
    """The validation / test scoring hooks of one model at one size: the test windows only at the budgets."""

    def __init__(self, cfg: Video2SkillConfig, split: SeedSplit, predict, largest: bool, perturbed=None):
        self.predict, self.largest = predict, largest
        self.horizons, self.stride, self.epochs = cfg.horizons, cfg.validation_stride, cfg.epochs
        self.val, self.test = split.val_norm, split.test_norm
        self.perturbed = perturbed
        self.vals: list[float] = []
        self.rmse: dict[str, dict] = {}
        self.eval_at = set(cfg.eval_epochs) if largest else set()
        self.updates = int(cfg.equal_updates) if largest else -1

    def _score(self, model, data) -> dict:
        return ev.horizon_rmse(self.predict(model, *data), data[0], self.horizons)

    def validate(self, model) -> float:
        """Full-window RMSE at every `validation_stride`-th prefix (and the last) of the validation windows."""
        S, A = self.val
        steps = ev.validation_steps(A.shape[1], int(self.stride))
        self.vals.append(ev.steps_rmse(self.predict(model, S, A, steps=steps), S, steps))
        return self.vals[-1]

    def on_epoch(self, epoch: int, model) -> None:
        if epoch in self.eval_at:
            self.rmse[f"epochs_{epoch}"] = self._score(model, self.test)

    def on_update(self, n: int, model) -> None:
        if n == self.updates:
            model.eval()
            self.rmse["equal_updates"] = self._score(model, self.test)
            model.train()

    def converged(self, name: str, model) -> dict:
        if self.largest and "equal_updates" not in self.rmse:
            raise ConfigError(
                f"video2skill: {name} made fewer than equal_updates = {self.updates} optimiser updates in "
                f"{self.epochs} epochs; lower equal_updates or raise epochs"
            )
        self.rmse["converged"] = self._score(model, self.test)
        if self.perturbed is not None:
            self.rmse["perturbed"] = self._score(model, self.perturbed)
        best = int(np.argmin(self.vals))
        return {"val_full_rmse": self.vals[best], "best_epoch": best + 1}


def _curves(curves_root: Path | None, name: str, seed: int, largest: bool) -> CurveLog | None:
    return None if curves_root is None or not largest else CurveLog(curves_root, f"{name}/seed_{seed}")


def train_baseline(cfg: Video2SkillConfig, name, seed, data, scorer, curves):
    """A PETS model on the transitions `data` = (s, a, s1) of the fitting windows (transitions())."""
    bc = cfg.baselines
    s, a, s1 = data
    members, prob = BASELINES[name]
    torch.manual_seed(seed)
    model = DynamicsEnsemble(DynamicsConfig(s.shape[1], a.shape[1], bc.hidden, bc.n_layers, members, prob))
    train_epochs(
        model,
        s,
        a,
        s1,
        cfg.epochs,
        seed,
        bc.batch_size,
        bc.lr,
        on_epoch=scorer.on_epoch,
        curves=curves,
        validate=scorer.validate,
        on_update=scorer.on_update,
        passes=passes_per_epoch(len(s), bc.batch_size, cfg.min_updates_per_epoch),
    )
    return model


def adapter_config(ac: AdapterSettings, split: SeedSplit) -> AdapterConfig:
    return AdapterConfig(
        state_dim=split.pool.states.shape[-1],
        action_dim=split.pool.actions.shape[-1],
        hidden=ac.hidden,
        gamma=ac.gamma,
        band=ac.band,
        skip=ac.skip,
        pointwise=ac.pointwise,
        decoder_lr_scale=ac.decoder_lr_scale,
    )


def train_adapter_model(
    cfg: Video2SkillConfig, name, seed, fit, split, scorer, curves, backbones, frame_dim, word_dim
):
    which, causal = ADAPTER_METHODS[name]
    ac = cfg.adapters
    torch.manual_seed(seed)
    model = CyclicHomomorphism(
        None if which is None else backbones[which], adapter_config(ac, split), frame_dim, word_dim
    )
    hist = train_adapters(
        model,
        split.ns(fit.states),
        split.na(fit.actions),
        cfg.epochs,
        seed,
        ac.batch_size,
        ac.lr,
        on_epoch=scorer.on_epoch,
        desc=f"{name}/{seed}",
        curves=curves,
        validate=scorer.validate,
        on_update=scorer.on_update,
        prefixes=causal,
        passes=passes_per_epoch(len(fit), ac.batch_size, cfg.min_updates_per_epoch),
    )
    return model, hist


def predictor(name: str):
    """How method `name` is scored: PETS roll out, Video2Skill and its controls one prefix per state
    (causal), the non-causal variant in one pass over the whole window's actions."""
    if name not in ADAPTER_METHODS:
        return ev.predict_baseline
    return ev.predict_video2skill_causal if ADAPTER_METHODS[name][1] else ev.predict_video2skill


def checkpoint_path(ckpt_root: Path, name: str, size: str, seed: int) -> Path:
    """Where run_seed saves method `name`'s model at robot-data size `size` for `seed`."""
    return ckpt_root / name / f"fit_{size}" / f"seed_{seed}" / "model.safetensors"


def _checkpoint_meta(rc: RobotData, split: SeedSplit, seed: int, size: str, hist, val: dict) -> dict:
    return {
        "state_norm": split.ns.to_dict(),
        "action_norm": split.na.to_dict(),
        "window": rc.window,
        "dataset": rc.dataset,
        "state_key": rc.state_key,
        "action_key": rc.action_key,
        "seed": seed,
        "fit_windows": size,
        "fit_episodes": split.fit_ids,
        "validation_episodes": split.val_ids,
        "test_episodes": split.test_ids,
        "loss_history": hist,
        **val,
    }


@dataclass
class SeedRun:
    """What run_seed fills in, size by size."""

    rmse: dict
    val: dict
    seconds: dict
    windows: dict


def _run_size(cfg, seed, size, largest, split, pe, backbones, ckpt_root, curves_root, res: SeedRun) -> None:
    """Every method at one robot-data size: train, score, save the adapter models' checkpoints."""
    fit = subset(split.pool, size, seed)
    res.windows[size] = len(fit)
    methods = [*cfg.baselines.methods, *(m for m in ADAPTER_METHODS if largest or m not in NONCAUSAL)]
    frame_dim, word_dim = backbones["pretrained"].cfg.frame_dim, backbones["pretrained"].cfg.word_dim
    data = None  # the PETS models' transitions, the same for every one of them at this size
    for name in methods:
        t0 = time.time()
        scorer = Scorer(cfg, split, predictor(name), largest, pe if largest else None)
        curves = _curves(curves_root, name, seed, largest)
        if name in ADAPTER_METHODS:
            model, hist = train_adapter_model(
                cfg, name, seed, fit, split, scorer, curves, backbones, frame_dim, word_dim
            )
        else:
            data = data if data is not None else transitions(fit, split.ns, split.na)
            model, hist = train_baseline(cfg, name, seed, data, scorer, curves), None
        res.val.setdefault(size, {})[name] = scorer.converged(name, model)
        res.rmse.setdefault(size, {})[name] = scorer.rmse
        if hist is not None:
            meta = _checkpoint_meta(cfg.robot, split, seed, size, hist, res.val[size][name])
            save_cyclic(model, checkpoint_path(ckpt_root, name, size, seed), meta)
        res.seconds[name] = round(res.seconds.get(name, 0.0) + time.time() - t0, 1)
    log.info(
        "seed %d, %s fitting windows: full-horizon test RMSE %s",
        seed,
        size,
        {m: round(r["converged"]["full"], 4) for m, r in res.rmse[size].items()},
    )


def run_seed(
    cfg: Video2SkillConfig,
    seed: int,
    episodes,
    backbones: dict[str, Backbone],
    ckpt_root: Path,
    curves_root: Path | None = None,
    perturbed=None,
) -> dict:
    """Every method at every robot-data size for one training seed -> {"rmse": {size: {method: {budget:
    {horizon: rmse}}}}, "val": {size: {method: {val_full_rmse, best_epoch}}}, "seconds", "windows"}.
    Checkpoints: <ckpt_root>/<method>/fit_<size>/seed_<seed>/model.safetensors. `perturbed`
    (RobotWindows from the simulator, optional): its test episodes scored at `converged`, largest size."""
    split = split_seed(cfg.robot, seed, episodes)
    labels = size_labels(cfg.robot.fit_windows)
    pe = None
    if perturbed is not None:
        keep = np.isin(perturbed.episode, split.test_ids)
        pe = split.ns(perturbed.states[keep]), split.na(perturbed.actions[keep])
    log.info(
        "seed %d: pool %d windows (%d episodes), %d validation (%d), %d test (%d); sizes %s",
        seed,
        len(split.pool),
        len(split.fit_ids),
        len(split.val),
        len(split.val_ids),
        len(split.test),
        len(split.test_ids),
        labels,
    )
    res = SeedRun({}, {}, {}, {})
    for size in labels:
        _run_size(cfg, seed, size, size == labels[-1], split, pe, backbones, ckpt_root, curves_root, res)
    return {"rmse": res.rmse, "val": res.val, "seconds": res.seconds, "windows": res.windows}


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
    return run_seed(
        job["cfg"],
        job["seed"],
        job["episodes"],
        backbones,
        ckpt_root,
        Path(job["curves_root"]),
        job["perturbed"],
    )


def run_seeds(
    cfg: Video2SkillConfig, episodes, ckpt_root: Path, curves_root: Path, perturbed=None
) -> list[dict]:
    """run_seed for seeds 0..seeds-1 over `workers` processes (the backbones read from
    <ckpt_root>/{backbone,random_backbone}.safetensors); results in seed order."""
    jobs = [
        dict(
            cfg=cfg,
            seed=seed,
            episodes=episodes,
            ckpt_root=str(ckpt_root),
            curves_root=str(curves_root),
            perturbed=perturbed,
        )
        for seed in range(cfg.seeds)
    ]
    workers = min(n_workers(cfg.workers), len(jobs))
    log.info("video2skill: %d seeds over %d process(es)", len(jobs), workers)
    if workers == 1:
        return [seed_job(j) for j in jobs]
    with spawn_pool(workers, initializer=_worker_init) as pool:
        return list(pool.imap(seed_job, jobs))


def load_seed_models(ckpt_root: Path, names, size: str = "all", seed: int = 0):
    """Methods `names`' models of one seed at one size, from their checkpoints -> (models by name, the
    state and action normalisers of that seed's fitting pool)."""
    models, meta = {}, {}
    for name in names:
        models[name], meta = load_cyclic(checkpoint_path(ckpt_root, name, size, seed))
    return models, Normaliser.from_dict(meta["state_norm"]), Normaliser.from_dict(meta["action_norm"])
