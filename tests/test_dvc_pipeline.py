"""`dvc repro` on the smoke profile runs every stage end to end; a second repro does nothing."""

import csv
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.heavy
def test_dvc_repro_smoke_profile(tmp_path):
    proj = tmp_path / "proj"
    proj.mkdir()
    for name in ("dvc.yaml", "conf", "pipelines", "models", "benchmarks", ".dvc/config", ".dvcignore"):
        src = ROOT / name
        dst = proj / name
        dst.parent.mkdir(parents=True, exist_ok=True)
        if src.is_dir():
            shutil.copytree(src, dst, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy(src, dst)
    (proj / "conf" / "profile.yaml").write_text("profile: smoke\n")
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}",
           "DVC_NO_ANALYTICS": "1", "EFM_ROOT": str(proj)}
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
        for method in ("sherlock_with_comment", "sherlock_without_comment", "uniform", "kmeans_k4", "kmeans_best",
                       "gru_change_point", "gru_supervised_segments"):
            entry = metrics["tw_iou"][corpus][method]
            assert 0 <= entry["mean"] <= 100 and entry["std"] >= 0 and entry["n_seeds"] == 1, (corpus, method, entry)
        # every metric table scores the same methods, and they are real scores, not one placeholder value
        assert set(metrics["tw_iou"][corpus]) == set(metrics["mof"][corpus]) == set(metrics["boundary_f1"][corpus])
        assert len({e["mean"] for e in metrics["tw_iou"][corpus].values()}) > 1, metrics["tw_iou"][corpus]
    assert "sherlock_without_l2" in metrics["tw_iou"]["human_corpus"]
    bench = json.loads((proj / "reports" / "soft_dtw_bench.json").read_text())["cases"][0]
    assert 0 < bench["seconds"]["efm"] < 60, bench
    for name, ratio in bench["speedup_vs"].items():  # the reported speed-ups are the measured times' ratios
        assert ratio == pytest.approx(bench["seconds"][name] / bench["seconds"]["efm"]), (name, bench)
    assert (proj / "reports" / "sherlock" / "timelines_human_corpus.png").stat().st_size > 5000
    bc = json.loads((proj / "reports" / "bc_eval" / "metrics.json").read_text())["bc_success"]
    for group in ("demos_1", "demos_3"):
        idm = ("robogpt_idm",) if group == "demos_3" else ()
        for method in ("scratch", "imagenet_frozen", "imagenet_finetuned", "robogpt_2to1", "robogpt_2to18",
                       "expert", *idm):
            entry = bc[group][method]
            assert entry["ci95_low"] <= entry["mean"] <= entry["ci95_high"] and entry["n_episodes"] == 2, entry
    robogpt = json.loads((proj / "reports" / "robogpt" / "metrics.json").read_text())["robogpt"]
    assert robogpt["robogpt_2to18"]["n_future"] == 18 and robogpt["robogpt_2to1"]["n_future"] == 1
    for name in ("robogpt_2to1", "robogpt_2to18"):  # the metric is the minimum of the written curve
        with open(proj / "reports" / "robogpt" / f"curve_{name}.csv") as f:
            val = [float(row["val_mse"]) for row in csv.DictReader(f)]
        assert len(val) == robogpt[name]["epochs"] == 2
        assert robogpt[name]["best_val_mse"] == pytest.approx(min(val), abs=1e-6) and min(val) > 0
        assert robogpt[name]["best_epoch"] == int(np.argmin(val)) + 1
    ev = json.loads((proj / "reports" / "eval_bench.json").read_text())["eval_bench"]
    assert ev["bare_steps_per_s"] > 0 and ev["harness_steps_per_s"] > 0
    assert ev["ratio"] == pytest.approx(ev["harness_steps_per_s"] / ev["bare_steps_per_s"], abs=2e-3), ev
    assert ev["speedup"] == pytest.approx(ev["seconds_1_worker"] / ev[f"seconds_{ev['workers']}_workers"], abs=2e-3), ev
    assert list((proj / "reports" / "bc_eval" / "videos").glob("*.mp4"))
    html = (proj / "reports" / "report" / "index.html").read_text()
    assert "Behaviour cloning" in html or "behaviour cloning" in html.lower()
    shown = dvc("metrics", "show", "--json")
    assert shown.returncode == 0 and "sherlock_with_comment" in shown.stdout, shown.stderr
    second = dvc("repro")
    assert second.returncode == 0, second.stderr
    assert "Data and pipelines are up to date" in second.stdout, second.stdout
    status = dvc("status")
    assert "up to date" in status.stdout, status.stdout
