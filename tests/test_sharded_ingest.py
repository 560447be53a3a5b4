"""Sharded ingestion merged with LeRobot's aggregation equals single-process ingestion."""

import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from test_ingest_d4rl import write_h5
from test_ingest_video_corpora import write_video, youcook  # noqa: F401 (youcook is a fixture)

from pipelines.data.lerobot_writer import EFM_META, read_efm_episodes, read_segments
from pipelines.ingest.common import IngestError, Shard
from pipelines.ingest.sharded import ingest_sharded, shards_root
from pipelines.ingest.youcook2 import ingest_youcook2
from pipelines.inspect.validate import validate


def test_shard_blocks_cover_in_order():
    items = list(range(11))
    parts = [Shard(k, 4).select(items) for k in range(4)]
    assert sum(parts, []) == items
    assert [len(p) for p in parts] == [3, 3, 3, 2]
    assert Shard.parse("2/4") == Shard(2, 4)
    with pytest.raises(ValueError, match="K/N"):
        Shard.parse("2of4")
    with pytest.raises(ValueError, match="index < count"):
        Shard(4, 4)


def assert_same_dataset(a, b, read_lerobot):
    ra, rb = read_lerobot(a), read_lerobot(b)
    assert sorted(ra) == sorted(rb)
    assert ra["task"] == rb["task"]  # every frame's task string
    for k in ra:
        if k == "task_index":  # LeRobot numbers an episode's new tasks in set order: a label, not data
            continue
        if isinstance(ra[k], list):
            assert ra[k] == rb[k], k
        else:
            np.testing.assert_allclose(rb[k], ra[k], atol=1e-6, err_msg=k)
    ia, ib = (json.loads((r / "meta" / "info.json").read_text()) for r in (a, b))
    for key in ("total_episodes", "total_frames", "total_tasks", "fps", "features"):
        assert ia[key] == ib[key], key
    ta, tb = (pd.read_parquet(r / "meta" / "tasks.parquet") for r in (a, b))
    assert sorted(ta.index) == sorted(tb.index) and len(ta) == len(tb)
    sa, sb = (json.loads((r / "meta" / "stats.json").read_text()) for r in (a, b))
    assert sa.keys() == sb.keys()
    for feat in sa:
        if feat == "task_index":  # a label (see above)
            continue
        for stat in sa[feat]:
            np.testing.assert_allclose(
                np.asarray(sb[feat][stat], float),
                np.asarray(sa[feat][stat], float),
                rtol=1e-5,
                atol=1e-6,
                err_msg=f"{feat}.{stat}",
            )
    ea, eb = read_efm_episodes(a), read_efm_episodes(b)
    pd.testing.assert_frame_equal(ea, eb)
    if read_segments(a) is not None:
        pd.testing.assert_frame_equal(read_segments(a), read_segments(b))
    assert all(c.ok for c in validate(b)), [c for c in validate(b) if not c.ok]


def test_youcook2_in_two_shards_equals_one_process(youcook, tmp_path, read_lerobot, provenance_ok):  # noqa: F811
    ann, vdir, _ = youcook
    kwargs = dict(annotations=str(ann), video_dir=str(vdir), n_frames=8, image_size=(48, 64))
    single = tmp_path / "single"
    ingest_youcook2(output=single, **kwargs)
    merged = tmp_path / "merged"
    summary = ingest_sharded("youcook2", kwargs, merged, shards=2, workers=2)
    assert summary["episodes"] == 4 and summary["shards"] == 2 and summary["reused_shards"] == 0
    assert_same_dataset(single, merged, read_lerobot)  # the sidecar too: provenance + fidelity rows, in order
    side = provenance_ok(merged, "s")
    assert side["source_record"].tolist() == sorted(side["source_record"]) == ["vidA", "vidB", "vidC", "vidD"]
    card = json.loads((merged / EFM_META / "card.json").read_text())
    assert card["merged_from"]["shards"] == 2 and card["ingest"]["episodes"] == 4
    assert not shards_root(merged.absolute()).exists()


def test_crashed_shard_is_rerun_alone(youcook, tmp_path, read_lerobot, monkeypatch):  # noqa: F811
    import pipelines.ingest.youcook2 as yc

    ann, vdir, _ = youcook
    kwargs = dict(annotations=str(ann), video_dir=str(vdir), n_frames=8, image_size=(48, 64))
    single = tmp_path / "single"
    ingest_youcook2(output=single, **kwargs)
    real = yc.ingest_youcook2

    def crash_in_shard_1(*a, shard=None, **kw):  # the worker of shard 1 dies midway (OOM, preemption)
        if shard is not None and shard.index == 1:
            raise RuntimeError("worker killed")
        return real(*a, shard=shard, **kw)

    monkeypatch.setattr(yc, "ingest_youcook2", crash_in_shard_1)
    out = tmp_path / "merged"
    with pytest.raises(RuntimeError, match="killed"):
        ingest_sharded("youcook2", kwargs, out, shards=2, workers=1)
    assert not out.exists()
    root = shards_root(out.absolute())
    assert (root / "shard-000-of-002" / "meta" / "info.json").exists()
    assert not (root / "shard-001-of-002").exists()
    monkeypatch.setattr(yc, "ingest_youcook2", real)
    summary = ingest_sharded("youcook2", kwargs, out, shards=2, workers=1)
    assert summary["reused_shards"] == 1
    assert_same_dataset(single, out, read_lerobot)


def test_changed_inputs_restart_clean(youcook, tmp_path):  # noqa: F811
    ann, vdir, _ = youcook
    kwargs = dict(annotations=str(ann), video_dir=str(vdir), n_frames=8, image_size=(48, 64))
    bad = vdir / "vidD.avi"
    good = bad.read_bytes()
    bad.write_bytes(b"not a video")
    with pytest.raises(IngestError, match="vidD"):
        ingest_sharded("youcook2", kwargs, tmp_path / "out", shards=2, workers=1)
    write_video(bad, 24)  # a different, good file: the request changed, shard 0 is not reused
    assert bad.read_bytes() != good
    assert ingest_sharded("youcook2", kwargs, tmp_path / "out", shards=2, workers=1)["reused_shards"] == 0


@pytest.mark.heavy
def test_cli_array_job_shards_then_merge(tmp_path, read_lerobot):
    h5 = tmp_path / "d.hdf5"
    write_h5(h5, n=60, ends=(9, 19, 34, 47))
    efm = [sys.executable, "-m", "pipelines.cli"]
    single = tmp_path / "single"
    subprocess.run([*efm, "ingest", "d4rl", str(h5), str(single)], check=True, capture_output=True)
    parts = [tmp_path / "parts" / f"shard-{k}" for k in range(3)]
    for k, p in enumerate(parts):
        subprocess.run(
            [*efm, "ingest", "d4rl", str(h5), str(p), "--shard", f"{k}/3"], check=True, capture_output=True
        )
    merged = tmp_path / "merged"
    r = subprocess.run(
        [*efm, "ingest", "merge", str(merged), *map(str, parts)], check=True, capture_output=True, text=True
    )
    assert json.loads(r.stdout.strip().splitlines()[-1])["episodes"] == 5
    assert_same_dataset(single, merged, read_lerobot)
    r = subprocess.run(
        [*efm, "ingest", "merge", str(tmp_path / "m2"), str(parts[0]), str(tmp_path / "nope")],
        capture_output=True,
        text=True,
    )
    assert r.returncode != 0 and "nope" in r.stderr and not (tmp_path / "m2").exists()
    r = subprocess.run(
        [*efm, "ingest", "merge", str(tmp_path / "m3"), str(parts[2]), str(parts[0])],
        capture_output=True,
        text=True,
    )  # shard 1 of 3 missing: refused, whatever the order
    assert (
        r.returncode == 2 and "[1]" in r.stderr and "missing" in r.stderr and not (tmp_path / "m3").exists()
    )


def test_more_shards_than_records(tmp_path, read_lerobot):
    from pipelines.ingest.d4rl import ingest_d4rl

    h5 = tmp_path / "d.hdf5"
    write_h5(h5, n=30, ends=(9, 19))  # 3 episodes
    ingest_d4rl(h5, tmp_path / "single")
    summary = ingest_sharded("d4rl", {"input_path": str(h5)}, tmp_path / "merged", shards=5, workers=1)
    assert summary["episodes"] == 3
    assert_same_dataset(tmp_path / "single", tmp_path / "merged", read_lerobot)


def test_human_corpus_stage_with_shards(youcook, tmp_path, read_lerobot):  # noqa: F811
    from pipelines.config import load_config
    from pipelines.stages.human_corpus import Config, run

    ann, vdir, _ = youcook
    cfg = load_config(Config, "human_corpus", profile="default").replace(
        n_frames=6,
        image_size=[48, 64],
        input={"format": "youcook2", "annotations": str(ann), "video_dir": str(vdir)},
    )
    run(cfg.replace(shards=1), tmp_path / "one")
    summary = run(cfg.replace(shards=3, workers=1), tmp_path / "three")
    assert summary["shards"] == 3 and summary["episodes"] == 4
    assert_same_dataset(tmp_path / "one", tmp_path / "three", read_lerobot)
