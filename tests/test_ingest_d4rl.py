"""D4RL HDF5 ingestion: round trip from Metaworld demos, Franka Kitchen naming, and bad input."""

import json

import h5py
import numpy as np
import pytest

from pipelines.cli import main as efm
from pipelines.data.export_formats import export_d4rl
from pipelines.data.lerobot_writer import EpisodeError
from pipelines.data.v3_layout import V3Dataset
from pipelines.ingest.common import IngestError
from pipelines.ingest.d4rl import KITCHEN_STATE_NAMES, episode_bounds, ingest_d4rl
from pipelines.inspect.validate import validate


def test_round_trip_metaworld_demos(smoke_demos, tmp_path, read_lerobot):
    src_root, _ = smoke_demos
    h5 = export_d4rl(src_root, tmp_path / "demos.hdf5")
    out = tmp_path / "from_d4rl"
    summary = ingest_d4rl(h5, out, fps=30)
    src, back = read_lerobot(src_root), read_lerobot(out)
    assert summary["episodes"] == V3Dataset(src_root).info["total_episodes"]
    np.testing.assert_allclose(back["observation.state"], src["observation.state"], atol=1e-6)
    np.testing.assert_allclose(back["action"], src["action"], atol=1e-6)
    np.testing.assert_array_equal(back["episode_index"], src["episode_index"])
    np.testing.assert_allclose(back["next.reward"], src["next.reward"], atol=1e-6)
    for cam in ("corner", "topview"):
        a, b = src[f"observation.images.{cam}"], back[f"observation.images.{cam}"]
        assert a.shape == b.shape
        assert np.abs(a - b).mean() < 3 / 255  # a second lossy encode, nothing more
    assert all(c.ok for c in validate(out))


def write_h5(path, n=30, obs_dim=5, act_dim=2, ends=(9, 19), **overrides):
    rng = np.random.default_rng(0)
    arrays = {
        "observations": rng.normal(size=(n, obs_dim)).astype(np.float32),
        "actions": rng.normal(size=(n, act_dim)).astype(np.float32),
        "rewards": rng.normal(size=n).astype(np.float32),
        "terminals": np.isin(np.arange(n), ends),
        "timeouts": np.zeros(n, bool),
    }
    arrays.update(overrides)
    with h5py.File(path, "w") as f:
        for k, v in arrays.items():
            if v is not None:
                f.create_dataset(k, data=v)
    return arrays


def test_split_on_terminals_or_timeouts():
    t = np.array([0, 0, 1, 0, 0, 0, 0], bool)
    o = np.array([0, 0, 0, 0, 1, 0, 0], bool)
    assert episode_bounds(t, o) == [(0, 3, True), (3, 5, True), (5, 7, False)]


def test_kitchen_files_get_named_dimensions(tmp_path):
    write_h5(tmp_path / "kitchen.hdf5", obs_dim=60, act_dim=9)
    ingest_d4rl(tmp_path / "kitchen.hdf5", tmp_path / "out")
    feats = V3Dataset(tmp_path / "out").features
    assert feats["observation.state"]["names"] == KITCHEN_STATE_NAMES
    assert feats["observation.state"]["names"][:9][-1] == "gripper_finger_2"
    assert feats["action"]["names"][0] == "joint_velocity_1"
    assert V3Dataset(tmp_path / "out").info["total_episodes"] == 3


def test_infos_become_features(tmp_path, provenance_ok):
    arrays = write_h5(tmp_path / "f.hdf5")
    with h5py.File(tmp_path / "f.hdf5", "a") as f:
        f.create_dataset("infos/qpos", data=np.arange(60, dtype=np.float64).reshape(30, 2))
    ingest_d4rl(tmp_path / "f.hdf5", tmp_path / "out")
    ds = V3Dataset(tmp_path / "out")
    np.testing.assert_allclose(ds.column("info.qpos"), np.arange(60).reshape(30, 2))
    np.testing.assert_allclose(ds.column("observation.state"), arrays["observations"], atol=1e-7)
    # provenance: the HDF5 file and each episode's half-open row range; fidelity measured on re-read
    side = provenance_ok(tmp_path / "out", "row")
    assert side[["source_file", "source_record", "source_start", "source_end"]].values.tolist() == [
        ["f.hdf5", "episode 0", 0, 10],
        ["f.hdf5", "episode 1", 10, 20],
        ["f.hdf5", "episode 2", 20, 30],
    ]
    assert json.loads(side["fidelity_max_abs_err"][0]) == {
        "action": 0.0,
        "info.qpos": 0.0,
        "next.done": 0.0,
        "next.reward": 0.0,
        "observation.state": 0.0,
    }


@pytest.mark.parametrize(
    "overrides, match",
    [
        ({"actions": None}, r"missing required key\(s\) \['actions'\]"),
        ({"actions": np.zeros((29, 2), np.float32)}, "key 'actions' has 29 rows but 'observations' has 30"),
    ],
)
def test_bad_file_structure(tmp_path, overrides, match):
    write_h5(tmp_path / "bad.hdf5", **overrides)
    with pytest.raises(IngestError, match=match):
        ingest_d4rl(tmp_path / "bad.hdf5", tmp_path / "out")
    assert not (tmp_path / "out").exists() and sorted(p.name for p in tmp_path.iterdir()) == ["bad.hdf5"]


def test_nan_action_names_record_and_key_and_can_be_skipped(tmp_path, capsys):
    actions = np.zeros((30, 2), np.float32)
    actions[12, 1] = np.nan  # inside episode 1 (rows 10-19)
    write_h5(tmp_path / "nan.hdf5", actions=actions)
    with pytest.raises(
        EpisodeError, match=r"nan.hdf5: episode 1 \(rows 10-19\): action: non-finite value nan at frame 2"
    ):
        ingest_d4rl(tmp_path / "nan.hdf5", tmp_path / "out")
    assert not (tmp_path / "out").exists()
    assert efm(["ingest", "d4rl", str(tmp_path / "nan.hdf5"), str(tmp_path / "out")]) == 2
    assert "episode 1" in capsys.readouterr().err and not (tmp_path / "out").exists()
    summary = ingest_d4rl(tmp_path / "nan.hdf5", tmp_path / "out", skip_bad=True)
    assert summary["episodes"] == 2 and "episode 1" in summary["skipped"][0]


def test_empty_file(tmp_path):
    write_h5(tmp_path / "empty.hdf5", n=0, ends=())
    with pytest.raises(IngestError, match="no episodes"):
        ingest_d4rl(tmp_path / "empty.hdf5", tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_truncated_and_corrupt_files(tmp_path):
    write_h5(tmp_path / "ok.hdf5", n=3000)
    data = (tmp_path / "ok.hdf5").read_bytes()
    (tmp_path / "trunc.hdf5").write_bytes(data[: len(data) // 2])
    (tmp_path / "junk.hdf5").write_bytes(b"not hdf5 at all" * 10)
    for name in ("trunc.hdf5", "junk.hdf5"):
        with pytest.raises(IngestError, match=f"{name}: .*(truncated or corrupt)"):
            ingest_d4rl(tmp_path / name, tmp_path / "out")
        assert not (tmp_path / "out").exists()


def test_refuses_to_replace_a_foreign_folder(tmp_path):
    write_h5(tmp_path / "f.hdf5")
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "precious.txt").write_text("keep me")
    with pytest.raises(IngestError, match="not a LeRobot dataset"):
        ingest_d4rl(tmp_path / "f.hdf5", tmp_path / "out")
    assert (tmp_path / "out" / "precious.txt").exists()
