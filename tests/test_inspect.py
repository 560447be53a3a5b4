"""`efm inspect` on datasets LeRobot itself wrote, and on broken ones."""

import json

import av
import numpy as np
import pandas as pd
import pytest

from pipelines.cli import main as efm
from pipelines.inspect.summary import dataset_info, feature_stats
from pipelines.inspect.validate import validate


@pytest.fixture
def lerobot_written(tmp_path, write_plain_lerobot):
    """A dataset written with LeRobot's own API only (2 episodes x 20 frames, one 32x32 camera)."""
    return write_plain_lerobot(tmp_path / "plain")


def test_validate_passes_on_lerobot_written_dataset(lerobot_written, capsys):
    checks = validate(lerobot_written)
    assert all(c.ok for c in checks), [c.problems for c in checks]
    assert efm(["inspect", "validate", str(lerobot_written)]) == 0
    assert "OK" in capsys.readouterr().out


def _drop_frame(mp4, drop_index):
    """Re-encode a video without one of its frames (keeping every other frame's timestamp)."""
    tmp = mp4.with_suffix(".tmp.mp4")
    with av.open(str(mp4)) as src, av.open(str(tmp), "w") as dst:
        s_in = src.streams.video[0]
        s_out = dst.add_stream("libx264", rate=s_in.average_rate)
        s_out.width, s_out.height, s_out.pix_fmt = s_in.width, s_in.height, "yuv420p"
        s_out.time_base = s_in.time_base
        for i, frame in enumerate(src.decode(s_in)):
            if i == drop_index:
                continue
            new = av.VideoFrame.from_ndarray(frame.to_ndarray(format="rgb24"), format="rgb24")
            new.pts, new.time_base = frame.pts, frame.time_base
            for p in s_out.encode(new):
                dst.mux(p)
        for p in s_out.encode():
            dst.mux(p)
    tmp.replace(mp4)


def test_dropped_video_frame_fails_with_episode_and_camera(lerobot_written, capsys):
    mp4 = next((lerobot_written / "videos").rglob("*.mp4"))
    _drop_frame(mp4, 25)  # episode 1, frame 5
    checks = {c.name: c for c in validate(lerobot_written)}
    problems = checks["frame counts (meta vs parquet vs decoded video)"].problems
    assert problems == [
        "episode 1: observation.images.cam: 19 decoded video frames in [2.000, 4.000) s of "
        "videos/observation.images.cam/chunk-000/file-000.mp4, data parquet has 20"
    ]
    assert [f.code for f in checks["frame counts (meta vs parquet vs decoded video)"].findings] == [
        "EFM-VD003"
    ]
    assert efm(["inspect", "validate", str(lerobot_written)]) == 1
    assert "FAIL" in capsys.readouterr().out


def test_nan_action_fails_naming_episode_and_frame(lerobot_written):
    path = next((lerobot_written / "data").rglob("*.parquet"))
    df = pd.read_parquet(path)
    df.at[23, "action"] = np.array([0.0, np.nan], np.float32)
    df.to_parquet(path, index=False)
    checks = {c.name: c for c in validate(lerobot_written)}
    assert checks["finite numeric features (no NaN/Inf)"].problems == [
        "feature 'action': 1 non-finite value(s); first in episode 1 frame 3 (dim 1)"
    ]
    assert checks["frame counts (meta vs parquet vs decoded video)"].ok


def test_timestamps_off_grid_and_broken_indices(lerobot_written):
    path = next((lerobot_written / "data").rglob("*.parquet"))
    df = pd.read_parquet(path)
    df.at[4, "timestamp"] = df.at[4, "timestamp"] + 0.03
    df.at[30, "frame_index"] = 99
    df.to_parquet(path, index=False)
    checks = {c.name: c for c in validate(lerobot_written)}
    assert "episode 0: frame 4 timestamp" in checks["timestamps (monotonic, on the fps grid)"].problems[0]
    assert checks["contiguous indices"].problems == [
        "episode 1: frame_index is not 0..19 (row 10 of the episode has frame_index 99)"
    ]
    assert [f.code for c in checks.values() for f in c.findings] == ["EFM-IX003", "EFM-TS001"]


def test_not_a_dataset(tmp_path):
    checks = validate(tmp_path)
    assert [c.name for c in checks] == ["layout"] and "no meta/info.json" in checks[0].problems[0]
    assert checks[0].findings[0].code == "EFM-LY001"


def test_info_stats_show(lerobot_written, tmp_path, capsys):
    info = dataset_info(lerobot_written)
    assert (info["episodes"], info["frames"], info["fps"]) == (2, 40, 10)
    assert info["videos"]["observation.images.cam"]["resolution"] == "32x32"
    assert [(t["task"], t["episodes"], t["frames"]) for t in info["tasks"]] == [
        ("task 0", 1, 20),
        ("task 1", 1, 20),
    ]
    assert info["features"]["observation.state"]["names"] == ["a", "b", "c"]
    stats = feature_stats(lerobot_written)
    assert stats["observation.state"]["count"] == 40 and len(stats["action"]["mean"]) == 2
    assert efm(["inspect", "info", str(lerobot_written), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["episodes"] == 2
    png = tmp_path / "sheet.png"
    assert efm(["inspect", "show", str(lerobot_written), "--episode", "1", "--out", str(png), "--mp4"]) == 0
    assert png.stat().st_size > 10_000 and png.with_suffix(".mp4").stat().st_size > 0
    with av.open(str(png.with_suffix(".mp4"))) as c:
        assert sum(1 for _ in c.decode(video=0)) == 20
    assert efm(["inspect", "stats", str(lerobot_written)]) == 0
    assert "observation.state" in capsys.readouterr().out
