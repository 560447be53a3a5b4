"""MCAP ingestion: JSON and ROS 2 logs written with the real writers, resampling, bad input."""

import json

import numpy as np
import pytest
import yaml

from pipelines.data.export_formats import T0_NS, export_mcap, mcap_mapping
from pipelines.ingest.common import IngestError
from pipelines.ingest.mcap_logs import ingest_mcap
from pipelines.inspect.validate import validate


def mapping_file(tmp_path, **changes):
    m = mcap_mapping(30, ["corner", "topview"])
    m.update(changes)
    path = tmp_path / "mapping.yaml"
    path.write_text(yaml.safe_dump(m))
    return path


@pytest.mark.heavy
@pytest.mark.parametrize("encoding", ["json", "ros2"])
def test_round_trip_with_jitter(smoke_demos, tmp_path, encoding, read_lerobot):
    src_root, _ = smoke_demos
    logs = tmp_path / "logs"
    # messages arrive up to 10 ms before their frame time; resampling picks each one back
    export_mcap(src_root, logs, encoding=encoding, jitter_s=0.01, episodes=[0, 5])
    out = tmp_path / "out"
    summary = ingest_mcap(logs, out, mapping_file(tmp_path))
    assert summary["episodes"] == 2
    src, back = read_lerobot(src_root), read_lerobot(out)
    sel = np.isin(src["episode_index"], [0, 5])
    np.testing.assert_allclose(back["observation.state"], src["observation.state"][sel], atol=1e-6)
    np.testing.assert_allclose(back["action"], src["action"][sel], atol=1e-6)
    assert back["task"] == [t for t, s in zip(src["task"], sel, strict=True) if s]
    for cam in ("corner", "topview"):
        assert (
            np.abs(back[f"observation.images.{cam}"] - src[f"observation.images.{cam}"][sel]).mean() < 3 / 255
        )
    assert all(c.ok for c in validate(out))


def _json_log(path, topics):
    """Write a JSON MCAP file: topics maps name -> list of (time_s, payload dict)."""
    from mcap.writer import Writer

    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        schema = w.register_schema(name="json", encoding="jsonschema", data=b"{}")
        for topic, msgs in topics.items():
            ch = w.register_channel(topic=topic, message_encoding="json", schema_id=schema)
            for t, payload in msgs:
                ns = T0_NS + int(round(t * 1e9))
                w.add_message(channel_id=ch, log_time=ns, publish_time=ns, data=json.dumps(payload).encode())
        w.finish()


def _simple(tmp_path, state_times, fps=10, **mapping):
    _json_log(
        tmp_path / "ep.mcap",
        {
            "/s": [(t, {"q": [t, 2 * t]}) for t in state_times],
            "/a": [(t, {"v": [t]}) for t in np.arange(0, 1.0001, 0.05)],
        },
    )
    m = {
        "fps": fps,
        "tolerance_s": 0.06,
        "state": {"topic": "/s", "field": "q"},
        "action": {"topic": "/a", "field": "v"},
        "task": "wave",
        **mapping,
    }
    (tmp_path / "m.yaml").write_text(yaml.safe_dump(m))
    return tmp_path / "ep.mcap", tmp_path / "m.yaml"


def test_resampling_takes_nearest_earlier_sample(tmp_path, read_lerobot, provenance_ok):
    log, m = _simple(tmp_path, np.arange(0, 1.0001, 0.03))
    ingest_mcap(log, tmp_path / "out", m)
    side = provenance_ok(tmp_path / "out", "ns")
    assert side["source_file"].tolist() == ["ep.mcap"] and side["source_record"][0] == "state=/s action=/a"
    assert side["source_start"][0] == T0_NS and side["source_end"][0] == T0_NS + 10**9
    # the oldest sample used: grid 0.2 s takes the state sample of 0.18 s
    assert abs(side["fidelity_source_ts_drift_s"][0] - 0.02) < 1e-6
    back = read_lerobot(tmp_path / "out")
    grid = np.arange(0, 1.0001, 0.1)
    samples = np.arange(0, 1.0001, 0.03)
    want = samples[np.searchsorted(samples, grid + 1e-9, side="right") - 1]
    np.testing.assert_allclose(back["observation.state"][:, 0], want, atol=1e-6)
    assert len(back["action"]) == len(grid)


def test_gap_beyond_tolerance_names_topic_and_time(tmp_path):
    times = [t for t in np.arange(0, 1.0001, 0.03) if not 0.4 < t < 0.62]
    log, m = _simple(tmp_path, times)
    with pytest.raises(IngestError, match=r"topic '/s': gap of 0\.\d+ s before t=1700000000\.5"):
        ingest_mcap(log, tmp_path / "out", m)
    assert not (tmp_path / "out").exists()


def test_missing_topic(tmp_path):
    log, m = _simple(tmp_path, np.arange(0, 1, 0.03), state={"topic": "/nope", "field": "q"})
    with pytest.raises(IngestError, match=r"topic\(s\) \['/nope'\] not in the log"):
        ingest_mcap(log, tmp_path / "out", m)


def test_missing_field(tmp_path):
    log, m = _simple(tmp_path, np.arange(0, 1, 0.03), state={"topic": "/s", "field": "position"})
    with pytest.raises(IngestError, match="topic '/s'.*no field 'position'"):
        ingest_mcap(log, tmp_path / "out", m)


def test_unknown_encoding(tmp_path):
    from mcap.writer import Writer

    with open(tmp_path / "ep.mcap", "wb") as f:
        w = Writer(f)
        w.start()
        for topic in ("/s", "/a"):
            ch = w.register_channel(topic=topic, message_encoding="msgpack", schema_id=0)
            w.add_message(channel_id=ch, log_time=T0_NS, publish_time=T0_NS, data=b"\x00")
        w.finish()
    m = tmp_path / "m.yaml"
    m.write_text(yaml.safe_dump({"fps": 10, "state": {"topic": "/s"}, "action": {"topic": "/a"}}))
    with pytest.raises(IngestError, match="topic '/[as]': unknown message encoding 'msgpack'"):
        ingest_mcap(tmp_path / "ep.mcap", tmp_path / "out", m)


def test_truncated_file(tmp_path):
    log, m = _simple(tmp_path, np.arange(0, 1, 0.03))
    data = log.read_bytes()
    log.write_bytes(data[: len(data) // 2])
    with pytest.raises(IngestError, match="truncated or corrupt"):
        ingest_mcap(log, tmp_path / "out", m)
    assert not (tmp_path / "out").exists()


def test_bad_file_skipped_in_a_folder(tmp_path):
    logs = tmp_path / "logs"
    logs.mkdir()
    for i, times in enumerate([np.arange(0, 1.0001, 0.03), [0.0, 0.9], np.arange(0, 1.0001, 0.03)]):
        sub = tmp_path / f"s{i}"
        sub.mkdir()
        log, m = _simple(sub, times)
        log.rename(logs / f"ep{i}.mcap")
    with pytest.raises(IngestError, match="ep1.mcap"):
        ingest_mcap(logs, tmp_path / "out", m)
    summary = ingest_mcap(logs, tmp_path / "out", m, skip_bad=True)
    assert summary["episodes"] == 2 and "ep1.mcap" in summary["skipped"][0]
