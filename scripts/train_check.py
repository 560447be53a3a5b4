"""Runs every training loop of efm for a few steps and prints samples/s, peak memory and the loss curve.

    python scripts/train_check.py --out /tmp/check.json                      # one process (CPU or GPU)
    accelerate launch --multi_gpu --num_processes 2 scripts/train_check.py --out /tmp/check2.json  # CPU: gloo
    accelerate launch --num_processes 8 scripts/train_check.py --size paper --steps 300       # a GPU node

The inputs are random tensors with each model's input shapes (labelled as such in the output):
this is a probe of the training loops and of the device (speed, memory, data-parallel agreement),
not a result. Each model trains through its real training function (models/*_training.py) with a
fixed *global* batch, so one process and N processes follow the same loss curve. Only the main
process writes --out. `--crash-after-epochs K` makes the RoboGPT and SHERLock runs stop after K
epochs as a crash would (their checkpoints written), for the resume test.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from models.core.train_engine import TrainEngine  # noqa: E402

SIZES = {  # batch, model widths and sequence lengths per size; "paper" follows conf/profiles/paper.yaml
    "tiny": dict(
        batch=8,
        frames=48,
        words=16,
        frame_dim=48,
        word_dim=32,
        d_model=32,
        image=32,
        robogpt_width=8,
        robogpt_emb=64,
        robogpt_d=64,
        future=2,
        states=16,
        hidden=64,
        effnet=64,
    ),
    "default": dict(
        batch=32,
        frames=200,
        words=96,
        frame_dim=768,
        word_dim=384,
        d_model=64,
        image=64,
        robogpt_width=32,
        robogpt_emb=256,
        robogpt_d=256,
        future=18,
        states=32,
        hidden=128,
        effnet=128,
    ),
    "paper": dict(
        batch=64,
        frames=200,
        words=96,
        frame_dim=768,
        word_dim=384,
        d_model=768,
        image=128,
        robogpt_width=64,
        robogpt_emb=512,
        robogpt_d=512,
        future=18,
        states=32,
        hidden=256,
        effnet=224,
    ),
}


class Crash(RuntimeError):
    pass


_ORIGINAL_WAIT = TrainEngine.wait


def _crash_after(epochs: int):
    """Makes TrainEngine.wait (called once per epoch, after the checkpoint is written) raise on
    every process after `epochs` calls, as a crash would."""
    calls = {"n": 0}

    def wait(self):
        _ORIGINAL_WAIT(self)
        calls["n"] += 1
        if calls["n"] >= epochs:
            raise Crash(f"simulated crash after epoch {calls['n']}")

    TrainEngine.wait = wait


def _videos(rng, n, s):
    from models.sherlock.event_video import EventVideo

    out = []
    for i in range(n):
        T, L = (
            int(rng.integers(s["frames"] // 2, s["frames"] + 1)),
            int(rng.integers(s["words"] // 2, s["words"] + 1)),
        )
        out.append(
            EventVideo(
                i,
                rng.normal(size=(T, s["frame_dim"])).astype(np.float32),
                rng.normal(size=(L, s["word_dim"])).astype(np.float32),
                {0: [T]},
                "train",
            )
        )
    return out


def _timed(t0: float, loss: list[float], samples: int, **extra) -> dict:
    dt = time.perf_counter() - t0
    return {
        "loss": [float(x) for x in loss],
        "samples": samples,
        "seconds": round(dt, 3),
        "samples_per_s": round(samples / dt, 2),
        **extra,
    }


def check_sherlock(s, steps, seed, ckpt):
    from models.sherlock.model import SherlockConfig
    from models.sherlock.training import FrameSpace, SherlockTraining, train_sherlock

    rng = np.random.default_rng(seed)
    # one video more than whole batches: the last batch (1 video) leaves the other processes empty
    train, val = _videos(rng, s["batch"] * steps + 1, s), _videos(rng, 4, s)
    space = FrameSpace(train, dim=min(64, s["frame_dim"]))
    cfg = SherlockConfig(
        frame_dim=space.components.shape[0],
        word_dim=s["word_dim"],
        d_model=s["d_model"],
        n_low=8,
        n_high=4,
        frames_per_event=6,
        dropout=0.0,
    )
    t0 = time.perf_counter()
    _, hist = train_sherlock(
        cfg, train, val, space, ckpt, SherlockTraining(epochs=3, batch_size=s["batch"], lr=3e-3, seed=seed)
    )
    return {"sherlock": _timed(t0, hist["train_loss"], 3 * len(train), val=hist["val_loss"])}


def check_video2skill(s, steps, seed):
    from models.sherlock.training import FrameSpace
    from models.video2skill.dynamics_baselines import DynamicsConfig, DynamicsEnsemble, train_epochs
    from models.video2skill.model import AdapterConfig, Backbone, BackboneConfig, CyclicHomomorphism
    from models.video2skill.training import pretrain_backbone, train_adapters

    rng = np.random.default_rng(seed)
    train, val = _videos(rng, s["batch"] * steps, s), _videos(rng, 4, s)
    space = FrameSpace(train, dim=min(64, s["frame_dim"]))
    bcfg = BackboneConfig(
        frame_dim=space.components.shape[0],
        word_dim=s["word_dim"],
        d_model=s["d_model"],
        n_events=4,
        frames_per_event=6,
    )
    t0 = time.perf_counter()
    backbone, hist = pretrain_backbone(
        bcfg, train, val, space, epochs=2, batch_size=s["batch"], lr=3e-3, seed=seed
    )
    out = {"video2skill_backbone": _timed(t0, hist["train_loss"], 2 * len(train))}
    # adapters map (states, actions) into the backbone's modalities: they see its frame/word dims
    model = CyclicHomomorphism(
        Backbone(bcfg).freeze(), AdapterConfig(state_dim=39, action_dim=4, hidden=s["hidden"])
    )
    n = s["batch"] * steps + 3  # batches of uneven size: shares that differ between processes
    states = rng.normal(size=(n, s["states"], 39)).astype(np.float32)
    actions = rng.normal(size=(n, s["states"] - 1, 4)).astype(np.float32)
    t0 = time.perf_counter()
    out["video2skill_adapters"] = _timed(
        t0, train_adapters(model, states, actions, epochs=2, seed=seed, batch_size=s["batch"]), 2 * n
    )
    dyn = DynamicsEnsemble(
        DynamicsConfig(state_dim=39, action_dim=4, hidden=s["hidden"], n_members=5, probabilistic=True)
    )
    m = 8 * s["batch"] * steps
    x, a = rng.normal(size=(m, 39)).astype(np.float32), rng.normal(size=(m, 4)).astype(np.float32)
    t0 = time.perf_counter()
    out["dynamics_pe"] = _timed(
        t0,
        train_epochs(
            dyn, x, a, x + 0.1 * a.sum(1, keepdims=True), epochs=2, seed=seed, batch_size=8 * s["batch"]
        ),
        2 * m,
    )
    return out


def _episodes(rng, n_eps, length, size):
    return [rng.integers(0, 256, size=(length, size, size, 3), dtype=np.uint8) for _ in range(n_eps)]


def check_robogpt(s, steps, seed, ckpt):
    from models.robogpt.model import RoboGPTConfig
    from models.robogpt.training import RoboGPTTraining, WindowSampler, train_robogpt

    rng = np.random.default_rng(seed)
    cfg = RoboGPTConfig(
        image_size=s["image"],
        emb_dim=s["robogpt_emb"],
        width=s["robogpt_width"],
        text_dim=384,
        n_future=s["future"],
        d_model=s["robogpt_d"],
    )
    eps = _episodes(rng, 4, 2 + s["future"] + 12, s["image"])
    texts = [rng.normal(size=384).astype(np.float32) for _ in eps]
    train = WindowSampler(eps[:3], texts[:3], 2, s["future"])
    val = WindowSampler(eps[3:], texts[3:], 2, s["future"])
    t0 = time.perf_counter()
    res = train_robogpt(
        cfg,
        train,
        val,
        ckpt,
        RoboGPTTraining(
            epochs=3,
            steps_per_epoch=steps,
            batch_size=s["batch"],
            lr=1e-3,
            weight_decay=0.0,
            max_decoded_frames=2,
            val_windows=8,
            seed=seed,
            desc="robogpt",
        ),
    )
    return {
        "robogpt": _timed(
            t0,
            [h["train_mse"] for h in res["history"]],
            3 * steps * s["batch"],
            val=[h["val_mse"] for h in res["history"]],
        )
    }


def check_bc(s, steps, seed):
    from models.bc.policy import BCPolicy, PolicyConfig
    from models.bc.training import BCTraining, train_bc, train_inverse_dynamics
    from models.robogpt.model import InverseDynamics, RoboGPT, RoboGPTConfig

    rng = np.random.default_rng(seed)
    rcfg = dict(
        image_size=s["image"], emb_dim=s["robogpt_emb"], width=s["robogpt_width"], d_model=s["robogpt_d"]
    )
    eps = _episodes(rng, 3, 40, s["image"])
    frames = np.concatenate(eps)
    actions = rng.normal(size=(len(frames), 4)).astype(np.float32)
    proprio = rng.normal(size=(len(frames), 4)).astype(np.float32)
    out = {}
    torch.manual_seed(seed)
    policy = BCPolicy(
        PolicyConfig(backbone="robogpt_cnn", image_size=s["image"], robogpt=rcfg, proprio_dim=4)
    )
    t0 = time.perf_counter()
    out["bc_robogpt_cnn"] = _timed(
        t0,
        train_bc(
            policy,
            frames,
            proprio,
            actions,
            BCTraining(steps, s["batch"], 1e-3, 1e-4, shift=4, aug_copies=2, seed=seed, backbone_lr=3e-4),
        )[0],
        steps * s["batch"],
    )
    try:
        policy = BCPolicy(
            PolicyConfig(backbone="efficientnet", image_size=s["effnet"], finetune_from_block=12)
        )
    except Exception as e:  # the encoders extra is optional
        out["bc_efficientnet"] = {"skipped": f"{type(e).__name__}: {e}"}
    else:
        # stochastic depth draws per process, like dropout: off, so that 1 and N processes agree exactly
        net = policy.effnet.net
        net._global_params = net._global_params._replace(drop_connect_rate=0.0)
        big = np.concatenate(_episodes(rng, 1, 24, s["effnet"]))
        t0 = time.perf_counter()
        out["bc_efficientnet"] = _timed(
            t0,
            train_bc(
                policy,
                big,
                None,
                actions[: len(big)],
                BCTraining(steps, s["batch"], 1e-3, 1e-4, shift=4, aug_copies=2, seed=seed, backbone_lr=3e-4),
            )[0],
            steps * s["batch"],
        )
    torch.manual_seed(seed)
    predictor = RoboGPT(RoboGPTConfig(**rcfg))
    omega = InverseDynamics(s["robogpt_emb"], 4, 4)
    t0 = time.perf_counter()
    out["idm"] = _timed(
        t0,
        train_inverse_dynamics(
            omega,
            predictor,
            eps,
            [proprio[:40]] * 3,
            [actions[:40]] * 3,
            BCTraining(steps, s["batch"], 1e-3, 1e-4, shift=4, aug_copies=2, seed=seed),
        ),
        steps * s["batch"],
    )
    return out


def _peak_memory_mib() -> float:
    if torch.cuda.is_available():
        return torch.cuda.max_memory_allocated() / 2**20
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--size", choices=sorted(SIZES), default="tiny")
    ap.add_argument("--steps", type=int, default=4, help="optimiser steps per epoch (per model)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--only", nargs="*", default=None, help="subset of: sherlock video2skill robogpt bc")
    ap.add_argument("--ckpt", default=None, help="checkpoint folder (kept; default: a temporary one)")
    ap.add_argument("--crash-after-epochs", type=int, default=None)
    ap.add_argument("--out", default=None, help="JSON file with every loss curve and timing (main process)")
    args = ap.parse_args(argv)
    torch.set_num_threads(max(1, int(os.environ.get("EFM_TORCH_THREADS", "1"))))
    engine = TrainEngine()
    s = SIZES[args.size]
    ckpt = Path(args.ckpt or tempfile.mkdtemp(prefix="efm-train-check-"))
    checks = {
        "sherlock": lambda: check_sherlock(s, args.steps, args.seed, ckpt / "sherlock"),
        "video2skill": lambda: check_video2skill(s, args.steps, args.seed),
        "robogpt": lambda: check_robogpt(s, args.steps, args.seed, ckpt / "robogpt"),
        "bc": lambda: check_bc(s, args.steps, args.seed),
    }
    result = {
        "inputs": "random tensors with the models' input shapes (a probe, not a result)",
        "world_size": engine.world,
        "device": str(engine.device),
        "mixed_precision": engine.acc.mixed_precision,
        "size": args.size,
        "steps": args.steps,
        "models": {},
    }
    code = 0
    for name, fn in checks.items():
        if args.only and name not in args.only:
            continue
        if args.crash_after_epochs is not None:
            _crash_after(args.crash_after_epochs)
        if torch.cuda.is_available():
            torch.cuda.reset_peak_memory_stats()
        try:
            res = fn()
        except Crash as e:
            result["models"][name] = {"crashed": str(e)}
            code = 3
            continue
        peak = round(_peak_memory_mib(), 1)  # GPU: this model's peak; CPU: the process's so far
        for r in res.values():
            r["peak_memory_mib"] = peak
        result["models"].update(res)
        if engine.is_main:
            print(f"{name}: peak memory {peak:.0f} MiB", flush=True)
    result["peak_memory_mib"] = round(_peak_memory_mib(), 1)
    if engine.is_main:
        text = json.dumps(result, indent=2)
        if args.out:
            Path(args.out).parent.mkdir(parents=True, exist_ok=True)
            Path(args.out).write_text(text)
        for key, r in result["models"].items():
            if "loss" in r:
                print(
                    f"  {key:22s} loss {r['loss'][0]:.4f} -> {r['loss'][-1]:.4f}  {r['samples_per_s']} samples/s  "
                    f"{r['peak_memory_mib']:.0f} MiB"
                )
    return code


if __name__ == "__main__":
    sys.exit(main())
