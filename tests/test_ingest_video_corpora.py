"""YouCook2 and Something-Something-v2 ingestion from generated folders, and their bad input."""

import json

import av
import numpy as np
import pytest

from pipelines.data.lerobot_writer import read_efm_episodes, read_segments
from pipelines.ingest.common import IngestError
from pipelines.ingest.ssv2 import ingest_ssv2
from pipelines.ingest.video_frames import resampled_frames, target_times
from pipelines.ingest.youcook2 import ingest_youcook2
from pipelines.inspect.validate import validate


def write_video(path, n_frames, fps=10, size=(48, 64), codec=None):
    """Frame i is a flat grey of brightness 5*i (so the decoded frame tells which source frame it was)."""
    codec = (
        codec or {".mp4": "libx264", ".webm": "libvpx-vp9", ".mkv": "libx264", ".avi": "mpeg4"}[path.suffix]
    )
    with av.open(str(path), "w") as out:
        s = out.add_stream(codec, rate=fps)
        s.height, s.width, s.pix_fmt = size[0], size[1], "yuv420p"
        for i in range(n_frames):
            img = np.full((*size, 3), min(5 * i, 250), np.uint8)
            for p in s.encode(av.VideoFrame.from_ndarray(img, format="rgb24")):
                out.mux(p)
        for p in s.encode():
            out.mux(p)
    return path


@pytest.fixture
def youcook(tmp_path):
    vids = tmp_path / "videos" / "training" / "soup"
    vids.mkdir(parents=True)
    write_video(vids / "vidA.mp4", 40)
    write_video(vids / "vidB.webm", 30)
    write_video(tmp_path / "videos" / "vidC.mkv", 20)
    write_video(tmp_path / "videos" / "vidD.avi", 20)
    db = {
        "vidA": {
            "duration": 4.0,
            "subset": "training",
            "recipe_type": "soup",
            "annotations": [
                {"id": 0, "segment": [0.5, 2.0], "sentence": "chop the onion"},
                {"id": 1, "segment": [2.0, 3.5], "sentence": "stir the pot"},
            ],
            "low_level_annotations": [
                {"id": 0, "segment": [0.5, 1.2], "sentence": "chop", "motion": "chop"},
                {"id": 1, "segment": [1.2, 2.0], "sentence": "chop more", "motion": "chop"},
            ],
        },
        "vidB": {
            "duration": 3.0,
            "subset": "validation",
            "recipe_type": "soup",
            "annotations": [
                {"id": 0, "segment": [0.0, 1.0], "sentence": "pour water"},
                {"id": 1, "segment": [0.6, 2.5], "sentence": "stir"},
            ],
        },
        "vidC": {
            "duration": 2.0,
            "subset": "training",
            "recipe_type": "salad",
            "annotations": [{"id": 0, "segment": [0.2, 1.8], "sentence": "toss"}],
        },
        "vidD": {
            "duration": 2.0,
            "subset": "training",
            "recipe_type": "salad",
            "annotations": [{"id": 0, "segment": [0.0, 2.0], "sentence": "serve"}],
        },
    }
    ann = tmp_path / "ann.json"
    ann.write_text(json.dumps({"database": db}))
    return ann, tmp_path / "videos", db


def test_youcook2_fixed_count(youcook, tmp_path, read_lerobot, provenance_ok):
    ann, vdir, db = youcook
    out = tmp_path / "out"
    summary = ingest_youcook2(ann, vdir, out, n_frames=10, image_size=(24, 32))
    assert summary["episodes"] == 4 and summary["frames"] == 40
    back = read_lerobot(out)
    assert back["observation.images.frame"].shape[1:] == (3, 24, 32)
    meta = read_efm_episodes(out).set_index("video_id")
    a = meta.loc["vidA", "episode_index"]
    sel = back["episode_index"] == a
    # 10 frames over 4 s: bin centres 0.2, 0.6, ... 3.8 s -> source frames 2, 6, ..., 38 (nearest earlier)
    np.testing.assert_allclose(back["source_time"][sel], np.arange(10) * 0.4 + 0.2, atol=1e-5)
    np.testing.assert_allclose(
        back["observation.images.frame"][sel][:, 0, 0, 0] * 255, 5 * (np.arange(10) * 4 + 2), atol=4
    )
    langs = [t for t, s in zip(back["task"], sel, strict=True) if s]
    assert langs == ["soup"] + ["chop the onion"] * 4 + ["stir the pot"] * 4 + ["soup"]
    seg = read_segments(out)
    sa = seg[seg.episode_index == a].sort_values(["level", "start_s"])
    assert sa[["level", "start_s", "end_s", "sentence"]].values.tolist() == [
        [0, 0.5, 2.0, "chop the onion"],
        [0, 2.0, 3.5, "stir the pot"],
        [1, 0.5, 1.2, "chop"],
        [1, 1.2, 2.0, "chop more"],
    ]
    assert sa["start_frame"].tolist() == [1, 5, 1, 3] and sa["end_frame"].tolist() == [5, 9, 3, 5]
    assert (sa["motion"].iloc[2:] == "chop").all()
    # overlapping segments (vidB): the later-starting one wins for per-frame language
    b = meta.loc["vidB", "episode_index"]
    lb = [t for t, e in zip(back["task"], back["episode_index"], strict=True) if e == b]
    assert lb[:4] == ["pour water", "pour water", "stir", "stir"]
    assert meta.loc["vidA", "recipe_type"] == "soup"
    # provenance: the video file relative to the video folder, the seconds it covers
    side = provenance_ok(out, "s").set_index("video_id")
    assert (
        side.loc["vidA", "source_file"] == "training/soup/vidA.mp4"
        and side.loc["vidA", "source_record"] == "vidA"
    )
    assert side.loc["vidA", ["source_start", "source_end"]].tolist() == [0.0, 4.0]
    # vidA's targets 0.2, 0.6, ... s fall on its 10 fps frames; vidB's 0.15, 0.45, ... s take the frame
    # 0.05 s before: the drift against the source's own timestamps is at most one source frame interval
    drift = side["fidelity_source_ts_drift_s"]
    assert drift["vidA"] < 0.01 and abs(drift["vidB"] - 0.05) < 0.01 and (drift <= 0.1 + 1e-6).all()
    assert (side["fidelity_video_sample_frames"] == 10).all()
    assert all(c.ok for c in validate(out))


def test_youcook2_fps_and_subset(youcook, tmp_path):
    ann, vdir, _ = youcook
    summary = ingest_youcook2(ann, vdir, tmp_path / "out", fps=5, image_size=(24, 32), subset="training")
    assert summary["episodes"] == 3 and summary["frames"] == 20 + 10 + 10


def test_streaming_decode_holds_one_frame(tmp_path):
    """The decoder is a generator: frames come one at a time, not after decoding the whole file."""
    path = write_video(tmp_path / "long.mp4", 300)
    gen = resampled_frames(path, target_times(30.0, fps=2), (16, 16))
    t, img = next(gen)
    assert t == 0.0 and img.shape == (16, 16, 3)
    assert sum(1 for _ in gen) == 59


@pytest.mark.parametrize(
    "mutate, match",
    [
        (
            lambda db: db["vidA"]["annotations"][0].update(segment=[2.0, 1.0]),
            r"database\['vidA'\]: annotations\[0\]: segment end 1.0 <= start 2.0",
        ),
        (
            lambda db: db["vidA"]["annotations"][1].update(segment=[3.0, 9.0]),
            r"annotations\[1\]: segment \[3.0, 9.0\] lies outside the video's duration 4.0",
        ),
        (lambda db: db.update({"../etc": dict(db["vidC"])}), r"video id '../etc' is not a plain name"),
        (lambda db: db.update({"a/b": dict(db["vidC"])}), r"video id 'a/b' is not a plain name"),
        (lambda db: db.update({"vidZ": dict(db["vidC"])}), r"database\['vidZ'\]: no video file vidZ"),
        (lambda db: db["vidC"].pop("duration"), r"database\['vidC'\]: needs a numeric 'duration'"),
    ],
)
def test_youcook2_bad_records(youcook, tmp_path, mutate, match):
    ann, vdir, db = youcook
    mutate(db)
    ann.write_text(json.dumps({"database": db}))
    with pytest.raises(IngestError, match=match):
        ingest_youcook2(ann, vdir, tmp_path / "out", n_frames=5, image_size=(24, 32))
    assert not (tmp_path / "out").exists()
    summary = ingest_youcook2(ann, vdir, tmp_path / "out", n_frames=5, image_size=(24, 32), skip_bad=True)
    assert len(summary["skipped"]) == 1 and summary["episodes"] >= 3


def test_youcook2_malformed_json_gives_line_and_column(tmp_path):
    (tmp_path / "v").mkdir()
    (tmp_path / "a.json").write_text('{"database": {\n  "x": {"duration": 1,}\n}}')
    with pytest.raises(IngestError, match=r"a.json: malformed JSON at line 2, column \d+"):
        ingest_youcook2(tmp_path / "a.json", tmp_path / "v", tmp_path / "out")


@pytest.mark.parametrize(
    "damage, match",
    [
        (lambda p: p.write_bytes(b""), "video file is empty"),
        (
            lambda p: p.write_bytes(p.read_bytes()[: len(p.read_bytes()) // 3]),
            "truncated|cannot open|decoding failed",
        ),
        (lambda p: p.write_bytes(b"\x00\x01garbage" * 500), "cannot open video"),
    ],
)
def test_youcook2_bad_videos(youcook, tmp_path, damage, match):
    ann, vdir, _ = youcook
    damage(vdir / "training" / "soup" / "vidA.mp4")
    with pytest.raises(IngestError, match=match):
        ingest_youcook2(ann, vdir, tmp_path / "out", n_frames=10, image_size=(24, 32))
    assert not (tmp_path / "out").exists()


def test_ssv2(tmp_path, read_lerobot, provenance_ok):
    vdir = tmp_path / "clips"
    vdir.mkdir()
    write_video(vdir / "101.webm", 24, fps=12)
    write_video(vdir / "102.webm", 30, fps=12)
    labels = [
        {
            "id": "101",
            "label": "pushing cup from left to right",
            "template": "Pushing [something] from left to right",
            "placeholders": ["cup"],
        },
        {"id": "102", "label": "holding a pen", "template": "Holding [something]", "placeholders": ["a pen"]},
    ]
    (tmp_path / "l.json").write_text(json.dumps(labels))
    summary = ingest_ssv2(tmp_path / "l.json", vdir, tmp_path / "out", fps=12, image_size=(24, 32))
    assert summary["frames"] == 54
    back = read_lerobot(tmp_path / "out")
    assert (
        back["task"][:24] == ["pushing cup from left to right"] * 24 and back["task"][24] == "holding a pen"
    )
    np.testing.assert_allclose(
        back["observation.images.frame"][:24, 0, 0, 0] * 255, 5 * np.arange(24), atol=4
    )
    meta = read_efm_episodes(tmp_path / "out")
    assert meta["template"].tolist() == ["Pushing [something] from left to right", "Holding [something]"]
    side = provenance_ok(tmp_path / "out", "s")
    assert side["source_file"].tolist() == ["101.webm", "102.webm"]
    assert side["source_record"].tolist() == ["record 0 (id 101)", "record 1 (id 102)"]
    np.testing.assert_allclose(side["source_end"], [2.0, 2.5], atol=0.1)
    assert (side["fidelity_source_ts_drift_s"] < 0.01).all()
    assert all(c.ok for c in validate(tmp_path / "out"))
    del labels[1]["label"]
    (tmp_path / "l.json").write_text(json.dumps(labels))
    with pytest.raises(IngestError, match=r"record 1 \(id 102\): label missing"):
        ingest_ssv2(tmp_path / "l.json", vdir, tmp_path / "out2")
    assert not (tmp_path / "out2").exists()
