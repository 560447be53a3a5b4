"""Dataset writing is atomic, starts clean on rerun, and never duplicates episodes."""

import numpy as np
import pytest

from pipelines.data.fidelity import SOURCE_DRIFT_KEY, VIDEO_SAMPLES, EpisodeReference
from pipelines.data.lerobot_writer import (
    EpisodeError,
    EpisodeWriter,
    read_efm_episodes,
    vector_feature,
    video_feature,
)
from pipelines.data.provenance import source
from pipelines.data.v3_layout import V3Dataset

FEATS = {
    "observation.state": vector_feature(3),
    "action": vector_feature(2),
    "observation.images.cam": video_feature(16, 16),
}


def episode(n, seed=0):
    rng = np.random.default_rng(seed)
    return {
        "observation.state": rng.normal(size=(n, 3)).astype(np.float32),
        "action": rng.normal(size=(n, 2)).astype(np.float32),
        "observation.images.cam": rng.integers(0, 255, (n, 16, 16, 3), dtype=np.uint8),
    }


def write(out, n_eps, fail_at=None):
    with EpisodeWriter(out, 10, FEATS) as w:
        for e in range(n_eps):
            if e == fail_at:
                raise KeyboardInterrupt  # an interrupt mid-conversion
            w.add_episode(episode(5 + e, e), "task", f"ep{e}")


def test_interrupt_leaves_nothing(tmp_path):
    with pytest.raises(KeyboardInterrupt):
        write(tmp_path / "out", 3, fail_at=2)
    assert list(tmp_path.iterdir()) == []


def test_interrupt_keeps_previous_complete_dataset(tmp_path):
    write(tmp_path / "out", 2)
    with pytest.raises(KeyboardInterrupt):
        write(tmp_path / "out", 3, fail_at=2)
    assert V3Dataset(tmp_path / "out").info["total_episodes"] == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_rerun_replaces_never_appends(tmp_path):
    write(tmp_path / "out", 3)
    first = V3Dataset(tmp_path / "out").column("observation.state")
    write(tmp_path / "out", 3)
    ds = V3Dataset(tmp_path / "out")
    assert ds.info["total_episodes"] == 3
    np.testing.assert_array_equal(ds.column("observation.state"), first)


def test_stale_partial_from_a_crash_is_removed(tmp_path):
    stale = tmp_path / ".out.partial"
    stale.mkdir()
    (stale / "junk").write_text("x")
    write(tmp_path / "out", 1)
    assert not stale.exists() and V3Dataset(tmp_path / "out").info["total_episodes"] == 1


@pytest.mark.parametrize(
    "bad, match",
    [
        ({"action": np.full((5, 2), np.nan, np.float32)}, "action: non-finite value nan at frame 0"),
        ({"action": np.zeros((4, 2), np.float32)}, "different numbers of frames"),
        ({"action": np.zeros((5, 3), np.float32)}, "per-frame shape"),
    ],
)
def test_bad_episode_is_rejected_with_record_and_key(tmp_path, bad, match):
    with pytest.raises(EpisodeError, match=match):
        with EpisodeWriter(tmp_path / "out", 10, FEATS) as w:
            w.add_episode({**episode(5), **bad}, "task", "my-record")
    assert not (tmp_path / "out").exists()


def test_empty_episode_rejected(tmp_path):
    with pytest.raises(EpisodeError, match="rec: empty episode"):
        with EpisodeWriter(tmp_path / "out", 10, FEATS) as w:
            w.add_episode({k: v[:0] for k, v in episode(3).items()}, "task", "rec")


def test_bad_frame_mid_stream_discards_only_that_episode(tmp_path):
    def frames(n, bad_at=None):
        ep = episode(n)
        for i in range(n):
            f = {k: v[i] for k, v in ep.items()} | {
                "task": "t",
                SOURCE_DRIFT_KEY: 0.01 * (i % 3),
            }  # not written
            if i == bad_at:
                f["action"] = np.array([np.inf, 0], np.float32)
            yield f

    with EpisodeWriter(tmp_path / "out", 10, FEATS) as w:
        w.add_episode_stream(
            frames(6),
            "ep0",
            segments=[{"level": 0, "start_s": 0.0, "end_s": 0.6, "sentence": "a"}],
            provenance=source("v.mp4", "ep0", 0.0, 0.6, "s", 6),
        )
        with pytest.raises(EpisodeError, match="ep1: action: non-finite value at frame 3"):
            w.add_episode_stream(
                frames(7, bad_at=3), "ep1", provenance=source("v.mp4", "ep1", 0.0, 0.7, "s", 7)
            )
        w.add_episode_stream(frames(8), "ep2", provenance=source("v.mp4", "ep2", 0.0, 0.8, "s", 8))
    ds = V3Dataset(tmp_path / "out")
    assert ds.info["total_episodes"] == 2 and ds.info["total_frames"] == 14
    from pipelines.data.lerobot_writer import read_segments
    from pipelines.inspect.validate import validate

    assert all(c.ok for c in validate(tmp_path / "out"))
    assert read_segments(tmp_path / "out")["sentence"].tolist() == ["a"]
    side = read_efm_episodes(tmp_path / "out")
    assert side["source_record"].tolist() == ["ep0", "ep2"]  # the failed episode left no row
    assert side["fidelity_frames_written"].tolist() == side["fidelity_frames_source"].tolist() == [6, 8]
    assert side["fidelity_source_ts_drift_s"].tolist() == [0.02, 0.02]


def test_stream_reference_keeps_a_bounded_evenly_spaced_video_sample():
    ref = EpisodeReference(FEATS)
    ep = episode(1000)
    for i in range(1000):
        ref.add({k: v[i] for k, v in ep.items()} | {SOURCE_DRIFT_KEY: i / 1000})
    idx = sorted(ref.samples)
    assert VIDEO_SAMPLES <= len(idx) < 2 * VIDEO_SAMPLES and idx == list(range(0, 1000, ref.stride))
    np.testing.assert_array_equal(
        ref.samples[idx[-1]]["observation.images.cam"], ep["observation.images.cam"][idx[-1]]
    )
    assert len(ref.numeric["action"]) == 1000 and ref.source_drift == 0.999


def test_provenance_refuses_absolute_paths_and_unknown_units():
    with pytest.raises(ValueError, match="relative to the input root"):
        source("/data/kitchen.hdf5", "episode 0", 0, 10, "row", 10)
    with pytest.raises(ValueError, match="source unit"):
        source("kitchen.hdf5", "episode 0", 0, 10, "rows", 10)
