"""RoboGPT, behaviour cloning and the Metaworld evaluation harness on tiny sizes."""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest
import torch

from models.bc.policy import BCPolicy, EfficientNetParts, PolicyConfig
from models.bc.training import BCTraining, norm_stats, train_bc
from models.core.checkpoint_io import load_checkpoint, prefixed, save_checkpoint
from models.robogpt.model import InverseDynamics, RoboGPT, RoboGPTConfig
from models.robogpt.training import RoboGPTTraining, WindowSampler, load_robogpt, train_robogpt
from pipelines.config import ConfigError
from pipelines.evaluation.policy_runner import load_policy

TINY = dict(image_size=16, emb_dim=16, width=8, d_model=16, n_heads=2, n_layers=1, text_dim=8)


def _episodes(n=3, length=24, size=16, seed=0):
    rng = np.random.default_rng(seed)
    return [rng.integers(0, 255, (length, size, size, 3), dtype=np.uint8) for _ in range(n)]


def test_windows_hold_the_right_frames():
    # frame t of episode e is filled with the value 10 * e + t
    eps = [
        np.full((12, 4, 4, 3), 10 * e, np.uint8) + np.arange(12, dtype=np.uint8)[:, None, None, None]
        for e in range(2)
    ]
    s = WindowSampler(eps, [np.zeros(8, np.float32)] * 2, n_past=2, n_future=3)
    assert len(s.starts) == 2 * (12 - 2 - 3 + 1)
    b = s.batch(np.random.default_rng(0), 16)
    past = (b["past"][:, :, 0, 0, 0] * 255).round().long()  # (B, 2)
    future = (b["future"][:, :, 0, 0, 0] * 255).round().long()  # (B, 3)
    assert torch.equal(past[:, 1] - past[:, 0], torch.ones(16, dtype=torch.long))
    assert torch.equal(future - past[:, 1:], torch.arange(1, 4).expand(16, 3))
    sub = s.batch(np.random.default_rng(1), 8, n_targets=2)
    fut = (sub["future"][:, :, 0, 0, 0] * 255).round().long()
    past1 = (sub["past"][:, 1, 0, 0, 0] * 255).round().long()
    assert torch.equal(fut - past1[:, None], sub["future_index"] + 1)  # targets are the frames they claim
    with pytest.raises(ValueError, match="long enough"):
        WindowSampler([eps[0][:4]], [np.zeros(8)], n_past=2, n_future=3)


@pytest.mark.parametrize("loss", ["pixel", "embedding", "latent"])
def test_robogpt_shapes_and_losses(loss):
    torch.manual_seed(0)
    model = RoboGPT(RoboGPTConfig(**TINY, n_future=18, loss=loss))
    s = WindowSampler(_episodes(length=30), [np.ones(8, np.float32)] * 3, 2, 18)
    b = s.batch(np.random.default_rng(0), 4, n_targets=3)
    assert b["past"].shape == (4, 2, 3, 16, 16) and b["future"].shape == (4, 3, 3, 16, 16)
    value, metrics = model(b)
    assert torch.isfinite(value) and metrics["mse"] > 0
    value.backward()
    assert model.predict(b["past"], b["text"]).shape == (4, 18, 16)
    assert model.next_embedding(b["past"], b["text"]).shape == (4, 16)


def _tiny_run(n_future: int) -> tuple[WindowSampler, WindowSampler, dict]:
    """Three training episodes, one validation episode, and RoboGPTTraining's other arguments."""
    eps = _episodes(n=4, length=20)
    texts = [np.ones(8, np.float32)] * 4
    train = WindowSampler(eps[:3], texts[:3], 2, n_future)
    val = WindowSampler(eps[3:], texts[3:], 2, n_future)
    args = dict(
        batch_size=8, lr=3e-3, weight_decay=0.0, max_decoded_frames=None, val_windows=8, seed=0, desc="t"
    )
    return train, val, args


def test_robogpt_learns_and_resume_equals_unbroken_run(tmp_path):
    cfg = RoboGPTConfig(**TINY, n_future=1)
    train, val, args = _tiny_run(1)
    args["steps_per_epoch"] = 15
    full = train_robogpt(cfg, train, val, tmp_path / "a", RoboGPTTraining(epochs=3, **args))
    first = train_robogpt(
        cfg, train, val, tmp_path / "b", RoboGPTTraining(epochs=2, **args)
    )  # a finished run
    resumed = train_robogpt(
        cfg, train, val, tmp_path / "b", RoboGPTTraining(epochs=3, **args)
    )  # extended to 3
    # epochs 1-2 were read back from the checkpoint, not recomputed (it keeps no run times; only the
    # epoch this call ran is timed) ...
    assert resumed["history"][:2] == [
        {k: v for k, v in h.items() if k != "seconds"} for h in first["history"]
    ]
    assert "seconds" in resumed["history"][2]
    # ... and the extension equals the unbroken run (optimiser state and batches continued exactly)
    strip = [{k: v for k, v in h.items() if k != "seconds"} for h in full["history"]]
    assert strip == [{k: v for k, v in h.items() if k != "seconds"} for h in resumed["history"]]
    for name in ("best", "last"):
        a, _, _ = load_checkpoint(tmp_path / "a" / name)
        b, _, _ = load_checkpoint(tmp_path / "b" / name)
        assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a), name
    a, _ = load_robogpt(tmp_path / "a" / "best")
    b, meta = load_robogpt(tmp_path / "b" / "best")
    for (k, va), vb in zip(a.state_dict().items(), b.state_dict().values(), strict=True):
        assert torch.equal(va, vb), k
    h = full["history"]
    assert h[-1]["train_mse"] < h[0]["train_mse"]
    assert meta["best_val_mse"] == min(x["val_mse"] for x in h)


def test_efficientnet_split_equals_the_whole_network():
    x = torch.rand(2, 3, 64, 64)
    full = EfficientNetParts(None)
    ref = full.prefix(x)  # frozen: the prefix is the whole network, pooled
    assert ref.shape == (2, 1280) and torch.equal(full.body(ref), ref)
    split = EfficientNetParts(12)
    split.eval()
    with torch.no_grad():
        got = split.body(split.prefix(x))
    assert torch.allclose(got, ref, atol=1e-5)
    names = {id(p) for p in split.trainable_parameters()}
    assert names and all(id(p) in names for p in split.net._blocks[12].parameters())
    assert not any(id(p) in names for p in split.net._blocks[11].parameters())


def _bc_data(n=64, size=16, seed=0):
    """Images whose bright square's position determines the action: a policy must read the pixels."""
    rng = np.random.default_rng(seed)
    col = rng.integers(0, size - size // 4, n)
    level = col / (size - size // 4)
    frames = np.zeros((n, size, size, 3), np.uint8)
    for i, c in enumerate(col):
        frames[i, size // 4 : size // 2, c : c + size // 4] = 255
    actions = np.stack([2 * level - 1, 1 - 2 * level, level, -level], 1).astype(np.float32)
    return frames, actions


def test_bc_learns_from_pixels():
    frames, actions = _bc_data()
    stats = norm_stats(actions, 0.05)
    y = ((actions - np.asarray(stats["mean"])) / np.asarray(stats["std"])).astype(np.float32)
    policy = BCPolicy(PolicyConfig(image_size=16, robogpt=TINY, head_hidden=32))
    losses, info = train_bc(
        policy,
        frames,
        None,
        y,
        BCTraining(
            steps=150,
            batch_size=16,
            lr=3e-3,
            backbone_lr=3e-3,
            weight_decay=0.0,
            shift=0,
            aug_copies=1,
            seed=0,
        ),
    )
    assert np.mean(losses[-10:]) < 0.25 * np.mean(losses[:10])
    assert info.steps == 150 and info.stopped == "max_steps"


def test_plateau_stopping_stops_when_the_block_loss_stops_falling():
    """A frozen head on features that carry the answer: the loss falls, then plateaus; with blocks,
    training stops there (before max) and says so; the reference loss fed to `fit` only falls on
    an improvement of at least min_delta."""
    from models.bc.training import plateau_monitor

    torch.manual_seed(0)
    d = TINY["emb_dim"]
    feats = torch.randn(1, 64, d)  # (copies, N, D)
    y = (feats[0] @ torch.randn(d, 4)).numpy()
    policy = BCPolicy(
        PolicyConfig(
            backbone="robogpt_cnn", image_size=16, robogpt=TINY, frozen_backbone=True, head_hidden=32
        )
    )
    run = BCTraining(5000, 32, 3e-3, 0.0, 0, 1, 0, block=50, patience=3, min_delta=0.01)
    losses, info = train_bc(policy, None, None, y, run, features=feats)
    assert info.stopped == "plateau" and 150 <= info.steps < 5000 and len(losses) == info.steps
    assert np.mean(losses[-50:]) < 0.2 * np.mean(losses[:50])
    assert not any(p.requires_grad for p in policy.cnn.parameters())  # frozen: only the head trains
    feed = plateau_monitor(BCTraining(10, 1, 1e-3, 0.0, 0, 1, 0, min_delta=0.1))  # 0.1 of the first: 0.2
    assert [feed(v)["plateau_ref"] for v in (2.0, 1.9, 1.7, 1.6, 1.0, 0.9)] == [2.0, 2.0, 1.7, 1.7, 1.0, 1.0]


def test_frozen_policy_reads_cached_features_like_its_own_encoder():
    """The frozen protocol's head trained on cached features acts on raw images identically: the
    prefix is the whole encoder, the body the identity."""
    from models.robogpt.model import FrameEncoder

    torch.manual_seed(0)
    policy = BCPolicy(
        PolicyConfig(image_size=16, robogpt=TINY, frozen_backbone=True, proprio_dim=4, head_hidden=8)
    )
    enc = FrameEncoder(RoboGPTConfig(**TINY))
    enc.load_state_dict(policy.cnn.state_dict())
    x, q = torch.rand(3, 3, 16, 16), torch.rand(3, 4)
    assert policy.has_frozen_prefix and policy.frozen_features
    assert torch.allclose(policy.prefix(x), enc(x), atol=1e-6)
    assert torch.allclose(policy(x, q), policy.head_forward(enc(x), q), atol=1e-6)
    trained = [n for n, p in policy.named_parameters() if p.requires_grad]
    assert trained and all(n.startswith(("head.", "norm.")) for n in trained)


def _meta(policy, stats, camera="observation.images.corner", size=(48, 48)):
    return {
        "kind": "bc",
        "policy": policy.config_dict(),
        "action_stats": stats,
        "proprio_stats": None,
        "camera": camera,
        "source_resolution": list(size),
        "task": "reach-v3",
    }


def test_bc_checkpoint_round_trip_without_pickle(tmp_path):
    frames, actions = _bc_data(n=8, size=48)
    policy = BCPolicy(PolicyConfig(image_size=16, robogpt=TINY, head_hidden=32)).eval()
    stats = norm_stats(actions, 0.05)
    save_checkpoint(tmp_path / "p", policy.state_dict(), _meta(policy, stats))
    assert sorted(p.name for p in (tmp_path / "p").iterdir()) == ["meta.json", "weights.safetensors"]
    runner = load_policy(tmp_path / "p")
    obs = np.zeros((8, 39))
    got = runner.act(frames, obs)
    from pipelines.evaluation.policy_runner import _images

    with torch.no_grad():
        ref = policy(_images(frames, 16)).numpy() * np.asarray(stats["std"]) + np.asarray(stats["mean"])
    assert np.allclose(got, np.clip(ref, -1, 1), atol=1e-6)
    assert got.shape == (8, 4) and np.all(np.abs(got) <= 1)


def test_idm_policy_uses_the_previous_frame(tmp_path):
    cfg = RoboGPTConfig(**TINY, n_future=1)
    predictor = RoboGPT(cfg).eval()
    omega = InverseDynamics(16, 4, 0, 32)
    stats = {"mean": [0.0] * 4, "std": [1.0] * 4}
    tensors = {
        **prefixed("robogpt", predictor.state_dict()),
        **prefixed("omega", omega.state_dict()),
        "text": torch.ones(8),
    }
    save_checkpoint(
        tmp_path / "idm",
        tensors,
        {
            "kind": "idm",
            "robogpt": asdict(cfg),
            "action_stats": stats,
            "omega": dict(emb_dim=16, action_dim=4, proprio_dim=0, hidden=32),
            "proprio_stats": None,
            "camera": "observation.images.corner",
        },
    )
    runner = load_policy(tmp_path / "idm")
    rng = np.random.default_rng(0)
    a, b = rng.integers(0, 255, (2, 2, 16, 16, 3), dtype=np.uint8)
    obs = np.zeros((2, 39))
    runner.reset()
    runner.act(a, obs, np.array([0, 1]))
    second = runner.act(b, obs, np.array([0, 1]))
    runner.reset()
    fresh = runner.act(b, obs, np.array([0, 1]))  # no history: the frame is its own predecessor
    assert second.shape == (2, 4) and not np.allclose(second, fresh)


@pytest.mark.heavy
def test_evaluation_is_deterministic_and_worker_count_free(tmp_path):
    from pipelines.evaluation.metaworld_eval import EvalJob, MetaworldEvaluator

    policy = BCPolicy(PolicyConfig(image_size=16, robogpt=TINY, head_hidden=32)).eval()
    save_checkpoint(tmp_path / "p", policy.state_dict(), _meta(policy, {"mean": [0.0] * 4, "std": [1.0] * 4}))
    jobs = [
        EvalJob(str(tmp_path / "p"), "reach-v3", [10, 11], 12, [10], {"method": "m"}),
        EvalJob(str(tmp_path / "p"), "reach-v3", [12], 12),
    ]
    one = MetaworldEvaluator(0, workers=1).run(jobs)
    two = MetaworldEvaluator(0, workers=2).run(jobs)
    assert one[0]["video"].shape == (12, 48, 48, 3) and "video" not in one[1]
    for r1, r2 in zip(one, two, strict=True):
        assert {k: v for k, v in r1.items() if k != "video"} == {k: v for k, v in r2.items() if k != "video"}
    assert [r["placement"] for r in one] == [10, 11, 12] and one[0]["method"] == "m"
    expert = MetaworldEvaluator(0, workers=1).run([EvalJob("expert:reach-v3", "reach-v3", [10, 11], 200)])
    assert all(r["success"] and 0 <= r["first_success_step"] < 200 for r in expert)


def test_sharded_evaluation_merges_to_the_unsharded_results(tmp_path):
    from pipelines.data.shards import Shard
    from pipelines.evaluation.metaworld_eval import EvalJob, MetaworldEvaluator

    policy = BCPolicy(PolicyConfig(image_size=16, robogpt=TINY, head_hidden=32)).eval()
    save_checkpoint(tmp_path / "p", policy.state_dict(), _meta(policy, {"mean": [0.0] * 4, "std": [1.0] * 4}))
    jobs = [
        EvalJob(str(tmp_path / "p"), "reach-v3", [10, 11], 10, [10], {"method": "m"}),
        EvalJob(str(tmp_path / "p"), "reach-v3", [12], 10),
        EvalJob("expert:reach-v3", "reach-v3", [13, 14], 10, [], {"method": "expert"}),
    ]
    ev = MetaworldEvaluator(0, workers=1)
    whole = ev.run(jobs)
    shards = tmp_path / "shards"
    ev.run_shard(jobs, Shard(0, 2), shards)  # jobs 0 and 1; shard 1 (job 2) "crashed"
    ran = []
    original = ev._run_jobs
    ev._run_jobs = lambda js, desc, pool=False: ran.extend(js) or original(js, desc, pool)
    merged = ev.run(jobs, shards_dir=shards)
    assert ran == [jobs[2]]  # only the missing shard ran again
    assert len(merged) == len(whole) == 5
    for a, b in zip(whole, merged, strict=True):
        assert {k: v for k, v in a.items() if k != "video"} == {k: v for k, v in b.items() if k != "video"}
    np.testing.assert_array_equal(whole[0]["video"], merged[0]["video"])
    other = [EvalJob(j.policy, j.task, j.placements, 11, j.video_placements, j.key) for j in jobs]
    ran.clear()
    ev.run(other, shards_dir=shards)  # another grid (step limit): the shards do not apply
    assert ran == other


def test_hierarchical_bootstrap_is_paired_and_protocol_checks():
    from pipelines.config import ConfigError
    from pipelines.evaluation.bc_eval_protocol import eval_placements
    from pipelines.evaluation.bootstrap import hierarchical_bootstrap

    rng = np.random.default_rng(0)
    a = (rng.random((3, 4, 20)) < 0.6).astype(float)  # (T, S, P)
    b = a.copy()
    b[:, :, :5] = 1.0 - b[:, :, :5]  # b differs from a on a quarter of the episodes
    boots = hierarchical_bootstrap(np.stack([a, a, b, np.ones_like(a)]), 500, 0)  # (500, 4)
    assert boots.shape == (500, 4)
    assert np.array_equal(boots[:, 0], boots[:, 1])  # the same draw for every method: a - a is 0
    assert np.all(boots[:, 3] == 1.0)
    # each draw is a weighted mean of the same cells: its mean is the point estimate's, roughly
    assert boots[:, 0].mean() == pytest.approx(a.mean(), abs=0.02)
    diff = boots[:, 0] - boots[:, 2]
    lo, hi = np.quantile(diff, [0.025, 0.975])
    assert lo < a.mean() - b.mean() < hi
    # paired: narrower than the difference of two independent draws
    other = hierarchical_bootstrap(b[None], 500, 1)[:, 0]
    assert np.std(diff) < np.std(boots[:, 0] - other)
    # resampling seeds widens the interval when seeds differ systematically
    c = a.copy()
    c[:, 0] = 1.0
    assert np.std(hierarchical_bootstrap(c[None], 500, 0)) > np.std(hierarchical_bootstrap(a[None], 500, 0))
    assert eval_placements(10, 3, {"t": {0, 1, 2}}) == [10, 11, 12]
    with pytest.raises(ConfigError, match="demonstration placements"):
        eval_placements(2, 3, {"t": {0, 1, 2}})
    with pytest.raises(ConfigError, match="MT1 has 50"):
        eval_placements(48, 3, {"t": {0, 1, 2}})


def _bc_sections(tasks_1: list[str], tasks_3: list[str], **grid: object) -> dict:
    """bc_tasks and bc_grid of the smoke profile with these tasks and grid settings (a config's
    `replace(**_bc_sections(...))`)."""
    from pipelines.config import load_shared

    return {
        "bc_tasks": {**load_shared("bc_tasks", "smoke"), "tasks_1_demo": tasks_1, "tasks_3_demos": tasks_3},
        "bc_grid": {**load_shared("bc_grid", "smoke"), **grid},
    }


def test_success_grid_and_paired_differences():
    from pipelines.config import load_config
    from pipelines.evaluation.bc_eval_protocol import BcEvalConfig, aggregate

    cnn = {"backbone": "robogpt_cnn"}
    bc = _bc_sections(
        ["t1"],
        ["t1", "t2"],
        seeds=[0, 1],
        protocols={"frozen": {"a": cnn, "b": cnn}, "finetuned": {"a": cnn, "c": cnn}},
        demos_methods={"frozen": {"demos_1": ["a"], "demos_3": None}, "finetuned": {"demos_1": []}},
        idm={"enabled": False, "demos": [3], "predictor": "robogpt_2to1"},
    )
    results = []
    for task in ("t1", "t2"):
        for p in (10, 11, 12):
            results.append(
                dict(
                    protocol="expert",
                    demos=0,
                    method="expert",
                    seed=0,
                    task=task,
                    placement=p,
                    success=True,
                    **{"return": 1.0},
                )
            )
            for seed in (0, 1):
                for pr, m, ok in (
                    ("frozen", "a", True),
                    ("frozen", "b", p == 10),
                    ("finetuned", "a", p != 11),
                    ("finetuned", "c", False),
                ):
                    results.append(
                        dict(
                            protocol=pr,
                            demos=3,
                            method=m,
                            seed=seed,
                            task=task,
                            placement=p,
                            success=ok,
                            **{"return": 0.0},
                        )
                    )
                if task == "t1":
                    results.append(
                        dict(
                            protocol="frozen",
                            demos=1,
                            method="a",
                            seed=seed,
                            task=task,
                            placement=p,
                            success=p != 12,
                            **{"return": 0.0},
                        )
                    )
    cfg = load_config(BcEvalConfig, "bc_eval", profile="smoke").replace(
        **bc,
        bootstrap=300,
        bootstrap_seed=0,
        ci_level=0.95,
        methods={},
        comparisons={"frozen": {"demos_3": [["a", "b"]]}, "finetuned": {"demos_3": [["a", "c"]]}},
    )
    out = aggregate(results, cfg)
    frozen = out["bc_success"]["frozen"]
    assert frozen["demos_3"]["a"] == {
        "mean": 1.0,
        "ci95_low": 1.0,
        "ci95_high": 1.0,
        "n_tasks": 2,
        "n_seeds": 2,
        "n_episodes": 12,
    }
    assert frozen["demos_3"]["expert"]["n_seeds"] == 1
    assert frozen["demos_1"]["a"]["mean"] == pytest.approx(2 / 3, abs=1e-4)
    assert set(frozen["demos_1"]) == {"a", "expert"}  # b is not cloned from 1 demo
    # the fine-tuned protocol sits at the top level, its methods apart from the frozen ones
    assert set(out["bc_success"]) == {"frozen", "demos_3"} and set(out["bc_success"]["demos_3"]) == {
        "a",
        "c",
        "expert",
    }
    assert out["bc_success"]["demos_3"]["a"]["mean"] == pytest.approx(2 / 3, abs=1e-4)
    d = out["bc_success_diff"]["frozen"]["demos_3"]["a_vs_b"]
    assert d["mean"] == pytest.approx(2 / 3, abs=1e-4) and d["ci95_low"] > 0
    assert d["agreement"] == pytest.approx(1 / 3, abs=1e-4)
    assert d["half_width"] == pytest.approx((d["ci95_high"] - d["ci95_low"]) / 2, abs=1e-4)
    assert out["ci_half_width"]["frozen"]["demos_3"]["a_vs_b"] == d["half_width"]
    assert out["bc_success_diff"]["demos_3"]["a_vs_c"]["mean"] == pytest.approx(2 / 3, abs=1e-4)
    with pytest.raises(ValueError, match="no episodes of finetuned/a"):
        aggregate(
            [
                r
                for r in results
                if not (r["protocol"] == "finetuned" and r["task"] == "t2" and r["method"] == "a")
            ],
            cfg,
        )
    # conf/bc_eval.yaml `methods`: a trained method left out of the evaluation needs no episodes
    only_a = cfg.replace(methods={"frozen": ["a"]}, comparisons={"finetuned": cfg.comparisons["finetuned"]})
    out = aggregate([r for r in results if not (r["protocol"] == "frozen" and r["method"] == "b")], only_a)
    assert set(out["bc_success"]["frozen"]["demos_3"]) == {"a", "expert"}
    assert set(out["bc_success"]["demos_3"]) == {"a", "c", "expert"}  # fine-tuned: null = all
    with pytest.raises(ConfigError, match="b is not evaluated"):
        aggregate(results, only_a.replace(comparisons=cfg.comparisons))
    with pytest.raises(ConfigError, match="methods.frozen"):
        aggregate(results, cfg.replace(methods={"frozen": ["zz"]}))


def test_bc_grid_methods_per_protocol_and_demo_count_and_schedule():
    from models.bc.training import BCTraining, lr_factor
    from pipelines.data.bc_grid import demo_counts, jobs_of, methods_of, policy_dir
    from pipelines.shared_config import BcGrid, BcTasks

    cnn = {"backbone": "robogpt_cnn"}
    bc = _bc_sections(
        ["t"],
        ["t"],
        seeds=[0, 1, 2],
        protocols={"frozen": {"a": cnn, "b": cnn}, "finetuned": {"a": cnn}},
        demos_methods={"frozen": {"demos_1": ["b"]}, "finetuned": {"demos_1": []}},
        idm={"enabled": False, "demos": [3], "predictor": "robogpt_2to1"},
    )
    tasks, grid = BcTasks.model_validate(bc["bc_tasks"]), BcGrid.model_validate(bc["bc_grid"])
    assert methods_of(grid, "frozen", 1) == ["b"] and methods_of(grid, "frozen", 3) == ["a", "b"]
    assert methods_of(grid, "finetuned", 1) == [] and methods_of(grid, "finetuned", 3) == ["a"]
    assert demo_counts(grid) == [1, 3]
    jobs = jobs_of(tasks, grid)
    assert len(jobs) == 3 * (2 + 1 + 1) and jobs[0]["protocol"] == "finetuned"  # the costly ones first
    assert len({policy_dir(Path("c"), **j) for j in jobs}) == len(jobs)  # one folder per policy
    assert list(jobs[0]) == ["protocol", "demos", "method", "task", "seed"]  # as train.json has them
    with_idm = BcGrid.model_validate({**bc["bc_grid"], "idm": {**bc["bc_grid"]["idm"], "enabled": True}})
    idm = [j for j in jobs_of(tasks, with_idm) if j["method"] == "robogpt_idm"]
    assert [(j["protocol"], j["demos"], j["seed"]) for j in idm] == [("frozen", 3, s) for s in (0, 1, 2)]
    with pytest.raises(ValueError, match="unknown method"):
        methods_of(grid.model_copy(update={"demos_methods": {"frozen": {"demos_1": ["c"]}}}), "frozen", 1)
    run = BCTraining(100, 8, 1e-3, 0.0, 0, 1, 0, schedule="cosine")
    assert lr_factor(run, 0) == 1.0 and lr_factor(run, 50) == pytest.approx(0.5)
    assert lr_factor(BCTraining(100, 8, 1e-3, 0.0, 0, 1, 0), 99) == 1.0


def test_policy_with_frozen_stages_equals_the_encoder_and_proprio_only_needs_no_image():
    from models.bc.policy import BCPolicy, PolicyConfig
    from models.robogpt.model import FrameEncoder, RoboGPTConfig

    rcfg = {"image_size": 32, "emb_dim": 16, "width": 8}
    torch.manual_seed(0)
    x = torch.rand(3, 3, 32, 32)
    for k in (0, 2):
        policy = BCPolicy(PolicyConfig(image_size=32, robogpt=rcfg, frozen_stages=k, head_hidden=8))
        enc = FrameEncoder(RoboGPTConfig(**rcfg))
        enc.load_state_dict(policy.cnn.state_dict())
        assert torch.allclose(policy.body(policy.prefix(x)), enc(x), atol=1e-6)
        assert policy.has_frozen_prefix == (k > 0)
        trained = {n for n, p in policy.cnn.named_parameters() if p.requires_grad}
        assert not any(n.startswith(("convs.0.", "convs.6.")) for n in trained) == (k == 2)
    only = BCPolicy(PolicyConfig(backbone="none", proprio_dim=4, head_hidden=8))
    assert not only.needs_images
    assert only(None, torch.rand(5, 4)).shape == (5, 4)
    with pytest.raises(ValueError, match="proprio_dim"):
        BCPolicy(PolicyConfig(backbone="none"))


def test_window_stride_and_copy_last_weights():
    from models.robogpt.training import WindowSampler, copy_last_weights

    eps = [np.arange(20, dtype=np.uint8)[:, None, None, None].repeat(4, 1).repeat(4, 2).repeat(3, 3)]
    s = WindowSampler(eps, [np.zeros(8, np.float32)], n_past=2, n_future=3, stride=2)
    assert [t for _, t in s.starts] == list(range(2, 20 - 6))  # (k-1) s <= t <= T-1-h s
    b = s.batch(np.random.default_rng(0), 1, picks=np.array([0]))
    assert (b["past"][0, :, 0, 0, 0] * 255).round().tolist() == [0, 2]
    assert (b["future"][0, :, 0, 0, 0] * 255).round().tolist() == [4, 6, 8]
    with pytest.raises(ValueError, match="stride"):
        WindowSampler(eps, [np.zeros(8)], 2, 9, stride=2)
    # a steadily brightening video: copying errs more at far horizons, so they weigh less
    w = copy_last_weights(s, 0, n=16)
    assert w.mean() == pytest.approx(1.0) and w[0] > w[1] > w[2]
    bw = s.with_weights(w).batch(np.random.default_rng(0), 2, n_targets=2)
    assert torch.allclose(bw["weight"], torch.from_numpy(w.astype(np.float32))[bw["future_index"]])


def test_pretraining_tasks_must_not_be_bc_tasks():
    from pipelines.config import ConfigError, load_config
    from pipelines.evaluation.expert_demos import features
    from pipelines.stages.metaworld_videos import Config, check_disjoint_from_bc

    cfg = load_config(Config, "metaworld_videos")
    bc_task = cfg.bc_tasks.tasks_1_demo[0]
    with pytest.raises(ConfigError, match=bc_task):
        check_disjoint_from_bc(["assembly-v3", bc_task], cfg.bc_tasks)
    check_disjoint_from_bc(cfg.tasks, cfg.bc_tasks)
    assert list(features(["corner"], (8, 8), action_free=True)) == ["observation.images.corner"]


def test_robogpt_stage_config_variants_and_bc_task_check():
    """Stage robogpt: each variant is conf/shared.yaml robogpt_model with its own fields; the
    pretraining video's instructions must not be those of BC tasks (conf/shared.yaml bc_tasks)."""
    from pipelines.config import ConfigError, load_config
    from pipelines.evaluation.metaworld_env import task_sentences
    from pipelines.evaluation.robogpt_pretraining import check_no_bc_tasks
    from pipelines.stages.robogpt import Config

    cfg = load_config(Config, "robogpt", profile="paper")
    mcfgs = {n: v.model_config_of(cfg.robogpt_model, 384) for n, v in cfg.variants.items()}
    assert [m.n_future for m in mcfgs.values()] == [1, 18, 18]
    assert mcfgs["robogpt_2to18_pixel"].loss == "pixel"
    assert mcfgs["robogpt_2to18"].loss == cfg.robogpt_model.loss
    assert all(m.text_dim == 384 and m.emb_dim == cfg.robogpt_model.emb_dim for m in mcfgs.values())
    sentences = task_sentences()
    bc = sentences[cfg.bc_tasks.tasks_3_demos[0]]
    with pytest.raises(ConfigError, match="behaviour-cloning"):
        check_no_bc_tasks({bc, "something else"}, cfg.bc_tasks)
    pretraining = {sentences[t] for t in ("soccer-v3", "sweep-v3")}  # paper pretraining tasks
    check_no_bc_tasks(pretraining, cfg.bc_tasks)


def test_checkpoint_rejects_a_folder_without_weights(tmp_path):
    (tmp_path / "x").mkdir()
    (tmp_path / "x" / "meta.json").write_text(json.dumps({"kind": "bc"}))
    with pytest.raises(FileNotFoundError, match="weights.safetensors"):
        load_checkpoint(tmp_path / "x")


def _moving_squares(n=4, length=24, size=16, seed=0):
    """Episodes of one static textured scene (as a fixed robot workspace) in which a bright 4x4 square
    starts at a random place and moves 1 px per frame."""
    rng = np.random.default_rng(seed)
    bg = rng.integers(0, 60, (size, size, 3), dtype=np.uint8)
    eps = []
    for _ in range(n):
        x0, y0, dx = int(rng.integers(0, size - 4)), int(rng.integers(0, size - 4)), 1
        frames = np.repeat(bg[None], length, 0)
        for t in range(length):
            x = (x0 + dx * t) % (size - 4)
            frames[t, y0 : y0 + 4, x : x + 4] = 250
        eps.append(frames)
    return eps


def test_residual_target_starts_as_copy_last_frame_and_learns_to_beat_it(tmp_path):
    from models.robogpt.training import horizon_mse, validation_picks

    eps, texts = _moving_squares(n=5), [np.ones(8, np.float32)] * 5
    cfg = RoboGPTConfig(**{**TINY, "emb_dim": 64, "d_model": 32}, n_future=3, target="residual")
    train, val = WindowSampler(eps[:4], texts[:4], 2, 3), WindowSampler(eps[4:], texts[4:], 2, 3)
    torch.manual_seed(0)
    picks = validation_picks(val, 0, 16)
    at_init = horizon_mse(RoboGPT(cfg), val, picks, 8)
    assert at_init["model"].shape == (3,) and (at_init["copy_last_frame"] > 0).all()
    np.testing.assert_allclose(at_init["model"], at_init["copy_last_frame"], rtol=1e-6)  # exactly a copy
    assert at_init["copy_last_frame"][2] > at_init["copy_last_frame"][0]  # further ahead, more change
    args = dict(
        steps_per_epoch=40,
        batch_size=16,
        lr=2e-3,
        weight_decay=0.0,
        max_decoded_frames=None,
        val_windows=16,
        seed=0,
        desc="t",
    )
    train_robogpt(cfg, train, val, tmp_path / "r", RoboGPTTraining(epochs=6, **args))
    model, _ = load_robogpt(tmp_path / "r" / "best")
    after = horizon_mse(model, val, picks, 8)
    assert (after["model"] < after["copy_last_frame"]).all(), after
    with pytest.raises(ValueError, match="target"):
        RoboGPT(RoboGPTConfig(**TINY, target="delta"))


def test_latent_training_keeps_the_last_epoch_and_spreads_h(tmp_path):
    cfg = RoboGPTConfig(**TINY, n_future=2, loss="latent")
    train, val, args = _tiny_run(2)
    run = RoboGPTTraining(epochs=2, steps_per_epoch=5, shift=2, **args)
    out = train_robogpt(cfg, train, val, tmp_path / "r", run)
    assert out["monitor"] is None and len(out["history"]) == 2 and "val_align" in out["history"][0]
    best, meta_b, _ = load_checkpoint(tmp_path / "r" / "best")
    last, _, _ = load_checkpoint(tmp_path / "r" / "last")
    assert meta_b["best_epoch"] == 2 and all(torch.equal(best[k], last[k]) for k in best)
    model, _ = load_robogpt(tmp_path / "r" / "best")  # the EMA target comes back with the weights
    assert any(k.startswith("target_encoder.") for k in model.state_dict())
