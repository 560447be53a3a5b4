"""`dvc repro` on the smoke profile runs every stage end to end; a second repro does nothing."""

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

pytestmark = pytest.mark.heavy  # the smoke dvc repro of every stage: ~5 min on 2 cores

ROOT = Path(__file__).resolve().parent.parent


def _smoke_fingerprint():
    """scripts/smoke_fingerprint.py, whose copy_project builds the smoke project (one list of what is copied)."""
    spec = importlib.util.spec_from_file_location(
        "smoke_fingerprint", ROOT / "scripts" / "smoke_fingerprint.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_dvc_repro_smoke_profile(tmp_path):
    proj = tmp_path / "proj"
    proj.mkdir()
    _smoke_fingerprint().copy_project(ROOT, proj)
    env = {
        **os.environ,
        "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}",
        "DVC_NO_ANALYTICS": "1",
        "EFM_ROOT": str(proj),
    }
    bindir = Path(sys.executable).parent

    def dvc(*args):
        return subprocess.run([str(bindir / "dvc"), *args], cwd=proj, env=env, capture_output=True, text=True)

    assert dvc("config", "core.no_scm", "true").returncode == 0
    first = dvc("repro")
    assert first.returncode == 0, first.stdout + first.stderr
    stages = yaml.safe_load((proj / "dvc.yaml").read_text())["stages"]
    for name in ("metaworld_demos", "human_corpus", "chess_openings"):
        assert name in stages and (proj / "datasets" / name / "meta" / "info.json").exists(), name
    assert (proj / "datasets" / "procedural_raw" / "annotations.json").exists()
    for name in yaml.safe_load((proj / "conf" / "embeddings.yaml").read_text())["datasets"]:
        assert (proj / "datasets" / "embeddings" / name / "manifest.json").exists(), name
    import json

    metrics = json.loads((proj / "reports" / "sherlock" / "metrics.json").read_text())
    for corpus in ("human_corpus", "chess_openings"):
        for method in (
            "sherlock_with_comment",
            "sherlock_without_comment",
            "uniform",
            "kmeans",
            "change_point",
            "best_unsupervised",
            "gru_change_point",
            "gru_supervised_segments",
        ):
            for key in (
                "tw_iou_ksent",
                "mof_ksent",
                "tw_iou",
                "tw_iou_k4",
                "mof",
                "f1_boundary",
                "f1_at_50",
                "edit",
            ):
                entry = metrics[key][corpus][method]
                assert entry["ci95_low"] <= entry["mean"] <= entry["ci95_high"] and entry["n_seeds"] == 2, (
                    key,
                    corpus,
                    method,
                    entry,
                )
        for key in ("tw_iou_ksent_diff", "mof_ksent_diff", "tw_iou_diff"):
            diff = metrics[key][corpus]["sherlock_with_comment_vs_best_unsupervised"]
            assert diff["ci95_low"] <= diff["mean"] <= diff["ci95_high"]
        assert set(metrics["corpus_gate"][corpus]) >= {
            "oracle_minus_uniform",
            "supervised_minus_uniform",
            "holds",
        }
    assert "family_median" in metrics["tw_iou_ksent"]["chess_openings"]  # chess's reported-only reference
    ablations = json.loads((proj / "reports" / "sherlock_ablations" / "metrics.json").read_text())
    assert {
        "sherlock_with_comment",
        "sherlock_without_cross_decoding",
        "sherlock_three_levels",
        "sherlock_with_comment_16_frames",
    } == set(ablations["tw_iou"]["human_corpus"])
    assert (
        "sherlock_without_cross_decoding_vs_sherlock_with_comment" in ablations["tw_iou_diff"]["human_corpus"]
    )
    bench = json.loads((proj / "reports" / "soft_dtw_bench.json").read_text())["b4_n50_m40_d8"]
    assert {"efm", "pysdtw", "tslearn"} <= set(bench) and bench["speedup_vs_fastest_peer"] > 0
    assert all(0 < bench[i]["fwd_s"] <= bench[i]["total_s"] for i in ("efm", "pysdtw", "tslearn"))
    # the reported speed-up is the measured times' ratio
    peers = min(bench[i]["total_s"] for i in ("pysdtw", "tslearn"))
    assert abs(bench["speedup_vs_fastest_peer"] - peers / bench["efm"]["total_s"]) < 1e-9
    assert (proj / "reports" / "sherlock" / "timelines_human_corpus.png").stat().st_size > 5000
    bc_metrics = json.loads((proj / "reports" / "bc_eval" / "metrics.json").read_text())
    success = bc_metrics["bc_success"]
    expected = {  # (protocol table, demos) -> methods: the smoke profile's grid
        ("frozen", "demos_1"): {"robogpt_2to18", "proprio_only"},
        ("frozen", "demos_3"): {"robogpt_2to18", "robogpt_2to1", "imagenet", "random", "proprio_only"},
        ("finetuned", "demos_3"): {"robogpt_2to18", "scratch", "proprio_only"},
    }
    for (protocol, group), methods in expected.items():
        table = success["frozen"][group] if protocol == "frozen" else success[group]
        assert set(table) == {*methods, "expert"}, (protocol, group, table)
        for method in methods:
            entry = table[method]
            assert entry["ci95_low"] <= entry["mean"] <= entry["ci95_high"] and entry["n_episodes"] == 2, (
                entry
            )
    assert "demos_1" not in success  # no fine-tuned 1-demo policies in the smoke grid
    for diff in (
        bc_metrics["bc_success_diff"]["demos_3"]["robogpt_2to18_vs_scratch"],
        bc_metrics["bc_success_diff"]["frozen"]["demos_3"]["robogpt_2to18_vs_imagenet"],
    ):
        assert diff["ci95_low"] <= diff["mean"] <= diff["ci95_high"]
        assert abs(diff["half_width"] - (diff["ci95_high"] - diff["ci95_low"]) / 2) < 1e-3
    assert bc_metrics["protocol"]["tasks"] == ["drawer-open-v3"]
    assert bc_metrics["protocol"]["ci_half_width"]["frozen"]["demos_3"]["robogpt_2to18_vs_random"] >= 0
    # the frozen head was trained on exactly what its encoder computes at evaluation: the cached
    # features of copy 0 (unshifted) equal the checkpointed policy's prefix on the decoded demo frames
    import torch

    from models.bc.policy import BCPolicy, PolicyConfig
    from models.bc.training import to_float
    from models.core.checkpoint_io import load_checkpoint
    from pipelines.data.episode_arrays import load_episodes

    for method, init in (("random", "seed_0"), ("robogpt_2to18", "pretrained")):
        tensors, meta, _ = load_checkpoint(
            proj / "checkpoints" / "bc" / "frozen" / "demos_3" / method / "drawer-open-v3" / "seed_0"
        )
        policy = BCPolicy(PolicyConfig(**meta["policy"]))
        policy.load_state_dict(tensors)
        cache, _, _ = load_checkpoint(proj / "checkpoints" / "bc_features" / method / "drawer-open-v3" / init)
        ep = meta["episodes"][0]
        (arrays,) = load_episodes(
            proj / "datasets" / "metaworld_demos", meta["camera"], policy.cfg.image_size, [ep]
        )
        with torch.no_grad():
            mine = policy.eval().prefix(to_float(arrays.frames))
        assert torch.allclose(mine, cache[f"episode_{ep}"][0], atol=1e-5), method
    train = json.loads((proj / "reports" / "bc" / "train.json").read_text())
    assert all(p["stopped"] in ("plateau", "max_steps") and p["steps"] >= 1 for p in train["policies"])
    robogpt = json.loads((proj / "reports" / "robogpt" / "metrics.json").read_text())["robogpt"]
    assert robogpt["robogpt_2to18"]["n_future"] == 18 and robogpt["robogpt_2to1"]["best_val_mse"] > 0
    assert json.loads((proj / "reports" / "eval_bench.json").read_text())["eval_bench"]["ratio"] > 0
    probe = json.loads((proj / "reports" / "representation_probe" / "metrics.json").read_text())
    assert {"random_init", "robogpt_2to1", "robogpt_2to18", "imagenet"} <= set(probe["probe_r2"])
    assert "robogpt_2to18_vs_random_init" in probe["probe_r2_diff"]
    assert list((proj / "reports" / "bc_eval" / "videos").glob("*.mp4"))
    html = (proj / "reports" / "report" / "index.html").read_text()
    assert "Behaviour cloning" in html or "behaviour cloning" in html.lower()
    # run times are recorded beside the outputs (reports/timings/), one file per stage run, and reported
    timing = json.loads((proj / "reports" / "timings" / "sherlock.json").read_text())
    assert timing["wall_s"] > 0 and timing["profile"] == "smoke" and timing["details"]["workers"] >= 1
    assert (proj / "reports" / "timings" / "embeddings.human_corpus.json").exists()
    assert not (proj / "reports" / "timings" / "report.json").exists()
    assert "reports/timings" in html and "sherlock" in html
    shown = dvc("metrics", "show", "--json")
    assert shown.returncode == 0 and "sherlock_with_comment" in shown.stdout, shown.stderr
    second = dvc("repro")
    assert second.returncode == 0, second.stderr
    assert "Data and pipelines are up to date" in second.stdout, second.stdout
    status = dvc("status")
    assert "up to date" in status.stdout, status.stdout
