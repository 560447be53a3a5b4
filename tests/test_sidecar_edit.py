"""LeRobot's dataset edits on efm datasets: `efm dataset split|merge|delete-episodes` carry meta/efm/ over
(renumbered, every episodes column kept) and validate passes with --require-sidecar; LeRobot's bare
tools (what lerobot-edit-dataset runs) give a reported finding, never a silent OK."""

import json
import shutil

import numpy as np
import pandas as pd
import pytest

from pipelines.cli import main as efm
from pipelines.data import sidecar_edit
from pipelines.data.sidecar_edit import EditError
from pipelines.inspect.validate import findings, validate

TASKS = ["reach", "push", "reach", "push"]
N = 8  # frames per episode: all equal, so only the fingerprints tell reordered episodes apart


@pytest.fixture(scope="module")
def demos(tmp_path_factory):
    """The efm writer: 4 episodes x 8 frames (reach, push, reach, push), a 32x32 camera, segments, demo
    subsets, per-episode provenance and fidelity, and a column of the ingester's own (`origin`) that every
    edit must keep."""
    from pipelines.data.lerobot_writer import EpisodeWriter, vector_feature, video_feature
    from pipelines.data.provenance import source

    root = tmp_path_factory.mktemp("efm") / "demos"
    feats = {
        "observation.state": vector_feature(3),
        "action": vector_feature(2),
        "observation.images.cam": video_feature(32, 32),
    }
    rng = np.random.default_rng(0)
    with EpisodeWriter(root, 10, feats, card={"source": "test"}) as w:
        for e, task in enumerate(TASKS):
            frames = {
                "observation.state": rng.normal(size=(N, 3)).astype(np.float32),
                "action": rng.normal(size=(N, 2)).astype(np.float32),
                "observation.images.cam": np.full((N, 32, 32, 3), 30 * e, np.uint8),
            }
            w.add_episode(
                frames,
                task,
                f"ep{e}",
                metadata={"task": task, "origin": f"file{e}.hdf5"},
                provenance=source(f"file{e}.hdf5", f"episode {e}", 0, N, "row", N),
                segments=[
                    {"level": 0, "start_frame": 0, "end_frame": N // 2, "sentence": f"{task} a"},
                    {"level": 0, "start_frame": N // 2, "end_frame": N, "sentence": f"{task} b"},
                ],
            )
        w.set_subsets(
            {
                "1_demo": {"seed": 0, "episodes": {"reach": [2], "push": [1]}},
                "held_out": {"seed": 0, "episodes": {"reach": [0], "push": [3]}},
            }
        )
    return root


def sidecar(root):
    meta = root / "meta" / "efm"
    return (
        pd.read_parquet(meta / "episodes.parquet"),
        pd.read_parquet(meta / "segments.parquet"),
        json.loads((meta / "subsets.json").read_text()),
        json.loads((meta / "card.json").read_text()),
    )


def records(root):
    return sidecar(root)[0]["record"].tolist()


def assert_valid(root):
    fs = findings(validate(root, require_sidecar=True))
    assert fs == [], fs


def codes(root, **kw):
    return sorted({f.code for f in findings(validate(root, **kw)) if f.severity == "error"})


def load(root):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    return LeRobotDataset(f"efm/{root.name}", root=root)


# -- the efm commands ----------------------------------------------------------------------------------
def test_delete_episodes_carries_the_sidecar(demos, tmp_path):
    out = tmp_path / "pruned"
    assert efm(["dataset", "delete-episodes", str(demos), str(out), "--episodes", "1"]) == 0
    assert_valid(out)
    eps, seg, subsets, card = sidecar(out)
    assert eps["record"].tolist() == ["ep0", "ep2", "ep3"] and eps["episode_index"].tolist() == [0, 1, 2]
    assert eps["origin"].tolist() == ["file0.hdf5", "file2.hdf5", "file3.hdf5"]  # columns carried generically
    assert eps["source_file"].tolist() == ["file0.hdf5", "file2.hdf5", "file3.hdf5"]  # provenance too
    assert seg["episode_index"].tolist() == [0, 0, 1, 1, 2, 2] and seg["sentence"].tolist()[2] == "reach a"
    # 1_demo's push episode (1) is gone: the subset keeps its reach episode (2 -> 1) and says what it lost
    assert subsets == {
        "1_demo": {"seed": 0, "episodes": {"reach": [1]}},
        "held_out": {"seed": 0, "episodes": {"reach": [0], "push": [2]}},
    }
    assert card["source"] == "test"
    assert card["edits"] == [
        {
            "op": "delete_episodes",
            "with": "lerobot.datasets.dataset_tools.delete_episodes",
            "lerobot": "0.6.1",
            "source": "demos",
            "deleted": [1],
            "subsets": {"reduced": {"1_demo": {"push": 1}}},
        }
    ]


def test_split_carries_the_sidecar(demos, tmp_path):
    out = tmp_path / "split"
    assert (
        efm(["dataset", "split", str(demos), str(out), "--splits", '{"train": [3, 0, 1], "val": [2]}']) == 0
    )
    for name in ("train", "val"):
        assert_valid(out / name)
    assert records(out / "train") == ["ep0", "ep1", "ep3"]  # sorted, as LeRobot numbers a split
    assert records(out / "val") == ["ep2"]
    _, _, subsets, card = sidecar(out / "val")
    assert subsets == {"1_demo": {"seed": 0, "episodes": {"reach": [0]}}}  # held_out left nothing in val
    assert card["edits"][0]["split"] == "val" and card["edits"][0]["subsets"]["dropped"] == ["held_out"]
    assert not list(tmp_path.glob(".*"))  # no partial folder left


def test_merge_carries_the_sidecar_and_redoing_a_split_gives_the_source_back(demos, tmp_path):
    split = tmp_path / "split"
    efm(["dataset", "split", str(demos), str(split), "--splits", '{"a": [0, 1], "b": [2, 3]}'])
    out = tmp_path / "merged"
    assert efm(["dataset", "merge", str(out), str(split / "a"), str(split / "b")]) == 0
    assert_valid(out)
    eps, seg, subsets, card = sidecar(out)
    src = sidecar(demos)
    pd.testing.assert_frame_equal(eps, src[0])  # every column, the fingerprints included
    pd.testing.assert_frame_equal(seg, src[1])
    assert subsets == src[2]
    assert [e["op"] for e in card["edits"]] == ["split", "merge"]
    assert [s["name"] for s in card["edits"][1]["sources"]] == ["a", "b"]


def test_edit_in_place_and_rerun_replace_the_output_whole(demos, tmp_path):
    root = shutil.copytree(demos, tmp_path / "demos")
    assert efm(["dataset", "delete-episodes", str(root), str(root), "--episodes", "0", "3"]) == 0
    assert records(root) == ["ep1", "ep2"]
    assert_valid(root)


def test_a_failed_edit_writes_nothing(demos, tmp_path, monkeypatch):
    out = tmp_path / "out"
    shutil.copytree(demos, out)
    before = sorted(p.relative_to(out) for p in out.rglob("*"))
    with pytest.raises(EditError, match="Cannot delete all episodes"):
        sidecar_edit.delete_episodes(demos, [0, 1, 2, 3], out)

    def interrupted(*args):
        raise KeyboardInterrupt  # after LeRobot's edit, while the sidecar is being carried

    monkeypatch.setattr(sidecar_edit, "_carry_subsets", interrupted)
    with pytest.raises(KeyboardInterrupt):
        sidecar_edit.delete_episodes(demos, [0], out)
    assert sorted(p.relative_to(out) for p in out.rglob("*")) == before and records(out) == records(demos)
    assert [p.name for p in tmp_path.iterdir()] == ["out"]  # no partial folder left


def test_a_stale_source_sidecar_is_refused(demos, tmp_path):
    from lerobot.datasets.dataset_tools import delete_episodes

    stale = tmp_path / "stale"
    delete_episodes(load(demos), [0], output_dir=stale, repo_id="efm/stale")
    shutil.copytree(demos / "meta" / "efm", stale / "meta" / "efm")
    with pytest.raises(EditError, match="does not match its data"):
        sidecar_edit.split(stale, {"a": [0], "b": [1, 2]}, tmp_path / "out")
    assert not (tmp_path / "out").exists()


# -- LeRobot's bare tools -------------------------------------------------------------------------------
def test_lerobot_bare_edits_drop_the_sidecar_which_validate_reports(demos, tmp_path):
    """What lerobot-edit-dataset leaves: no meta/efm/ (EFM-SD001 with --require-sidecar); with the old
    sidecar copied along, a stale-sidecar finding, also where episode counts and lengths still agree."""
    from lerobot.datasets.dataset_tools import delete_episodes, merge_datasets, split_dataset

    src = load(demos)
    deleted = tmp_path / "deleted"
    delete_episodes(src, [1], output_dir=deleted, repo_id="efm/deleted")
    parts = split_dataset(src, {"a": [0, 1], "b": [2, 3]}, output_dir=tmp_path / "split")
    swapped = tmp_path / "swapped"  # b then a: the same 4 episodes of the same lengths, in another order
    merge_datasets([parts["b"], parts["a"]], "efm/swapped", output_dir=swapped)
    outputs = [deleted, tmp_path / "split" / "a", tmp_path / "split" / "b", swapped]
    for root in outputs:
        assert not (root / "meta" / "efm").exists()
        assert codes(root) == []  # a foreign dataset as far as validate can tell ...
        assert codes(root, require_sidecar=True) == ["EFM-SD001"]  # ... unless the sidecar is required
        shutil.copytree(demos / "meta" / "efm", root / "meta" / "efm")
        assert codes(root), root  # the copied sidecar is stale
    assert codes(swapped) == ["EFM-SD008"]  # only the fingerprints tell


@pytest.mark.heavy  # a fresh interpreter importing LeRobot: ~45 s on 2 cores
def test_lerobot_edit_dataset_cli_output_is_reported(demos, tmp_path):
    """The console script itself, as a user runs it."""
    import subprocess
    import sys
    from pathlib import Path

    out = tmp_path / "deleted"
    cli = Path(sys.executable).with_name("lerobot-edit-dataset")
    proc = subprocess.run(
        [
            str(cli),
            "--repo_id",
            "efm/demos",
            "--root",
            str(demos),
            "--new_repo_id",
            "efm/deleted",
            "--new_root",
            str(out),
            "--operation.type",
            "delete_episodes",
            "--operation.episode_indices",
            "[0]",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert codes(out, require_sidecar=True) == ["EFM-SD001"]
    assert efm(["inspect", "validate", str(out), "--require-sidecar"]) == 1
