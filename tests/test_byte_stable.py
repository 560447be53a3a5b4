"""Byte-stable outputs: the same config and seed give the same bytes in every file a stage writes,
whatever the number of worker processes and however loaded the machine is (so a fresh `dvc repro`
matches the committed dvc.lock on the same stack). The generated corpus: tests/test_procedural_corpus.py."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
from contextlib import contextmanager
from pathlib import Path

import pytest


def tree_digest(root: Path) -> dict[str, str]:
    """relative path -> sha256 of every file under `root` (what DVC's directory hash covers)."""
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def assert_same_tree(a: Path, b: Path) -> None:
    da, db = tree_digest(a), tree_digest(b)
    assert sorted(da) == sorted(db), f"different files: {sorted(set(da) ^ set(db))}"
    differ = [k for k in da if da[k] != db[k]]
    assert not differ, f"files whose bytes differ between the two runs: {differ}"


# Children start with normal (not real-time) scheduling whatever their parent has: see conftest.py.
NORMAL_SCHEDULING = "import os; os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))"


@contextmanager
def cpu_load(n: int = 2):
    """`n` busy processes competing for the cores while the block runs (the CI machine under load)."""
    procs = [
        subprocess.Popen([sys.executable, "-c", NORMAL_SCHEDULING + "\nwhile True: pass"]) for _ in range(n)
    ]
    try:
        yield
    finally:
        for p in procs:
            p.kill()
            p.wait()


def run_fresh(function: str, cfg, output: Path, timeout: float = 900) -> dict:
    """`function(cfg, output)` (a dotted name) run in a fresh Python process, as `efm stage` runs a
    stage, and its JSON-able return value. The test fails, with the child's output, if the child
    errors or is still running after `timeout` s (its process group, pool workers included, is
    killed), so a wedged worker pool costs minutes, never the whole CI run."""
    module, name = function.rsplit(".", 1)
    load = "json.loads(sys.argv[1])"
    if hasattr(cfg, "model_dump"):  # a typed config: rebuilt from its JSON in the child
        schema = type(cfg)
        load = f"getattr(import_module({schema.__module__!r}), {schema.__qualname__!r}).model_validate_json(sys.argv[1])"
        cfg = cfg.model_dump(mode="json")
    code = NORMAL_SCHEDULING + (
        "\nimport json, sys; from importlib import import_module; "
        f"r = getattr(import_module({module!r}), {name!r})({load}, sys.argv[2]); "
        "print('RESULT ' + json.dumps(r, default=str))"
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", code, json.dumps(cfg), str(output)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
        env=os.environ.copy(),
    )
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, _ = proc.communicate()
        pytest.fail(
            f"{function} in a fresh process did not finish in {timeout:.0f} s; its output:\n{out[-6000:]}"
        )
    assert proc.returncode == 0, f"{function} in a fresh process failed ({proc.returncode}):\n{out[-6000:]}"
    lines = [ln for ln in out.splitlines() if ln.startswith("RESULT ")]
    return json.loads(lines[-1][len("RESULT ") :])


@pytest.mark.heavy
def test_metaworld_demos_same_bytes_any_worker_count(tmp_path, smoke_cfg):
    from pipelines.evaluation.expert_demos import record_dataset

    cfg = smoke_cfg.replace(
        tasks=["reach-v3"], episodes_per_task=2, cameras=["corner"], subsets={"seed": 0, "demos": [1]}
    )
    record_dataset(cfg.replace(workers=1), tmp_path / "a")
    with cpu_load():
        run_fresh("pipelines.evaluation.expert_demos.record_dataset", cfg.replace(workers=2), tmp_path / "b")
    assert_same_tree(tmp_path / "a", tmp_path / "b")


def test_d4rl_ingestion_same_bytes_twice(smoke_demos, tmp_path):
    """One ingester end to end (HDF5 with camera images -> LeRobot, video encoded) run twice."""
    from pipelines.data.export_formats import export_d4rl
    from pipelines.ingest.d4rl import ingest_d4rl

    h5 = export_d4rl(smoke_demos[0], tmp_path / "demos.hdf5")
    ingest_d4rl(h5, tmp_path / "a", fps=30)
    with cpu_load():
        ingest_d4rl(h5, tmp_path / "b", fps=30)
    assert_same_tree(tmp_path / "a", tmp_path / "b")


def test_children_start_with_normal_scheduling(write_plain_lerobot, tmp_path):
    """LeRobot's default AV1 encoder, run as root, leaves the writing thread real-time (SCHED_FIFO);
    the processes these tests start must not inherit that (they would starve the machine)."""
    write_plain_lerobot(tmp_path / "plain")
    child = subprocess.run(
        [sys.executable, "-c", NORMAL_SCHEDULING + "\nprint(os.sched_getscheduler(0))"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert child.stdout.strip() == str(os.SCHED_OTHER), child.stderr


def test_multi_task_ingestion_same_bytes_whatever_the_hash_seed(tmp_path):
    """The same YouCook2 ingestion (per-frame sentences: several tasks per episode) in two fresh
    processes with different PYTHONHASHSEED writes the same bytes in every file: tasks get their
    indices in order of first appearance, never in a set's order (pipelines/data/lerobot_writer.py)."""
    from test_ingest_video_corpora import write_video

    vids = tmp_path / "videos"
    vids.mkdir()
    write_video(vids / "vidA.mp4", 40)
    write_video(vids / "vidB.mp4", 30)
    sentences = [
        "chop the onion",
        "stir the pot",
        "add salt",
        "pour water",
        "serve the soup",
        "taste",
        "wash",
    ]
    db = {
        "vidA": {
            "duration": 4.0,
            "subset": "training",
            "recipe_type": "soup",
            "annotations": [
                {"id": i, "segment": [i * 0.9, i * 0.9 + 0.8], "sentence": s}
                for i, s in enumerate(sentences[:4])
            ],
        },
        "vidB": {
            "duration": 3.0,
            "subset": "validation",
            "recipe_type": "soup",
            "annotations": [
                {"id": i, "segment": [i * 0.9, i * 0.9 + 0.8], "sentence": s}
                for i, s in enumerate(sentences[3:])
            ],
        },
    }
    ann = tmp_path / "ann.json"
    ann.write_text(json.dumps({"database": db}))
    code = NORMAL_SCHEDULING + (
        "\nimport sys; from pipelines.ingest.youcook2 import ingest_youcook2; "
        "ingest_youcook2(sys.argv[1], sys.argv[2], sys.argv[3], n_frames=20, image_size=(24, 32))"
    )
    for name, seed in (("a", "1"), ("b", "2")):
        proc = subprocess.run(
            [sys.executable, "-c", code, str(ann), str(vids), str(tmp_path / name)],
            capture_output=True,
            text=True,
            timeout=600,
            env={**os.environ, "PYTHONHASHSEED": seed},
        )
        assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    import pandas as pd

    tasks = pd.read_parquet(tmp_path / "a" / "meta" / "tasks.parquet")
    assert len(tasks) >= 6  # a multi-task dataset
    assert_same_tree(tmp_path / "a", tmp_path / "b")
