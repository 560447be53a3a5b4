"""LeRobot's viewer on efm datasets: `lerobot-dataset-viz --save 1` writes a Rerun recording of an
episode of a dataset written by efm's writer, offline; `efm inspect view` names the extra to install
when rerun-sdk is missing."""

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pipelines.cli import main as efm

needs_rerun = pytest.mark.skipif(
    importlib.util.find_spec("rerun") is None, reason="rerun-sdk is not installed (pip install -e '.[viz]')"
)


@pytest.fixture(scope="module")
def demos(tmp_path_factory):
    """The efm writer: 2 episodes (6 and 9 frames), state, action and a 32x32 camera."""
    from pipelines.data.lerobot_writer import EpisodeWriter, vector_feature, video_feature

    root = tmp_path_factory.mktemp("efm") / "demos"
    feats = {
        "observation.state": vector_feature(3, ["x", "y", "z"]),
        "action": vector_feature(2),
        "observation.images.cam": video_feature(32, 32),
    }
    rng = np.random.default_rng(0)
    with EpisodeWriter(root, 10, feats, card={"source": "test"}) as w:
        for e, n in enumerate([6, 9]):
            w.add_episode(
                {
                    "observation.state": rng.normal(size=(n, 3)).astype(np.float32),
                    "action": rng.normal(size=(n, 2)).astype(np.float32),
                    "observation.images.cam": rng.integers(0, 255, (n, 32, 32, 3), dtype=np.uint8),
                },
                "reach",
                f"ep{e}",
            )
    return root


def assert_recording(rrd: Path):
    assert rrd.is_file(), rrd
    data = rrd.read_bytes()
    assert data[:4] == b"RRF2"  # Rerun's .rrd file header
    for entity in (b"observation.images.cam", b"action", b"state"):  # what the viewer logged
        assert entity in data, entity


@needs_rerun
@pytest.mark.heavy  # a fresh interpreter importing LeRobot and torch: ~45 s on 2 cores
def test_lerobot_dataset_viz_saves_an_efm_episode(demos, tmp_path):
    viz = Path(sys.executable).with_name("lerobot-dataset-viz")
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "HF_DATASETS_OFFLINE": "1"}
    proc = subprocess.run(
        [
            str(viz),
            "--repo-id",
            "efm/demos",
            "--root",
            str(demos),
            "--episode-index",
            "1",
            "--save",
            "1",
            "--output-dir",
            str(tmp_path),
            "--num-workers",
            "0",
        ],
        capture_output=True,
        text=True,
        timeout=600,
        env=env,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert_recording(tmp_path / "efm_demos_episode_1.rrd")


@needs_rerun
def test_efm_inspect_view_writes_a_recording(demos, tmp_path, capsys):
    assert efm(["inspect", "view", str(demos), "--episode", "0", "--rrd", str(tmp_path)]) == 0
    rrd = tmp_path / "efm_demos_episode_0.rrd"
    assert capsys.readouterr().out.strip() == f"wrote {rrd}"
    assert_recording(rrd)


def test_efm_inspect_view_without_rerun_names_the_extra(demos, monkeypatch, capsys):
    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name, *a: None if name == "rerun" else real(name, *a)
    )
    assert efm(["inspect", "view", str(demos)]) == 2
    assert ".[viz]" in capsys.readouterr().err
