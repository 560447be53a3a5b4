"""`efm inspect validate`: each finding code on a dataset broken in exactly that way, one at a time;
no finding on datasets written by LeRobot's API and by the pipeline's writer; `--json` and `--fail-on`."""

import json
import shutil
import subprocess
import sys

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from pipelines.cli import main as efm
from pipelines.inspect.validate import findings, validate


@pytest.fixture(scope="module")
def lerobot_base(tmp_path_factory, write_plain_lerobot):
    """LeRobot's own API only: 2 episodes x 20 frames at 10 fps, one 32x32 camera, tasks 'task 0'/'task 1'."""
    return write_plain_lerobot(tmp_path_factory.mktemp("lerobot") / "plain")


@pytest.fixture(scope="module")
def efm_base(tmp_path_factory):
    """The pipeline's writer: 3 episodes (6, 7, 8 frames) of tasks reach/push/reach, sidecar with
    per-episode records (with provenance and fidelity), a demo subset and segments."""
    from pipelines.data.lerobot_writer import EpisodeWriter, vector_feature, video_feature
    from pipelines.data.provenance import source

    root = tmp_path_factory.mktemp("efm") / "demos"
    feats = {
        "observation.state": vector_feature(3),
        "action": vector_feature(2),
        "observation.images.cam": video_feature(16, 16),
    }
    rng = np.random.default_rng(0)
    ramp = (
        np.arange(16)[:, None, None] * 6 + np.arange(16)[None, :, None] * 3 + np.array([0, 30, 60])
    )  # (16, 16, 3)
    with EpisodeWriter(root, 10, feats, card={"source": "test"}) as w:
        for e, task in enumerate(["reach", "push", "reach"]):
            n = 6 + e
            frames = {
                "observation.state": rng.normal(size=(n, 3)).astype(np.float32),
                "action": rng.normal(size=(n, 2)).astype(np.float32),
                # smooth images (a moving gradient), as cameras see: noise would not survive yuv420
                "observation.images.cam": np.clip(
                    ramp[None] + 20 * np.arange(n)[:, None, None, None], 0, 255
                ).astype(np.uint8),
            }
            w.add_episode(
                frames,
                task,
                f"ep{e}",
                metadata={"task": task},
                segments=[{"level": 0, "start_frame": 0, "end_frame": n, "sentence": task}],
                provenance=source("demos.hdf5", f"episode {e}", 21 * e, 21 * e + n, "row", n),
            )
        w.set_subsets({"1_demo": {"seed": 0, "episodes": {"reach": [2], "push": [1]}}})
    return root


def copy(base, tmp_path):
    return shutil.copytree(base, tmp_path / base.name)


def codes(root, severity="error", **kw):
    return sorted({f.code for f in findings(validate(root, **kw)) if f.severity == severity})


# -- what breaks a dataset, one thing at a time --------------------------------------------------
def data_file(root):
    return next((root / "data").rglob("*.parquet"))


def edit_data(root, fn):
    path = data_file(root)
    df = pd.read_parquet(path)
    fn(df)
    df.to_parquet(path, index=False)


def edit_episodes(root, column, values):
    """Set meta/episodes `column` to `values` ({row: value} or a full list), keeping its arrow type
    (pandas cannot write the nested stats columns back)."""
    path = next((root / "meta" / "episodes").rglob("*.parquet"))
    table = pq.read_table(path)
    col = table.column(column)
    new = col.to_pylist()
    for row, v in values.items() if isinstance(values, dict) else enumerate(values):
        new[row] = v
    table = table.set_column(table.schema.get_field_index(column), column, pa.array(new, type=col.type))
    pq.write_table(table, path)


def drop_episode_row(root, row):
    path = next((root / "meta" / "episodes").rglob("*.parquet"))
    table = pq.read_table(path)
    pq.write_table(table.filter(pa.array([i != row for i in range(len(table))])), path)


def edit_json(root, rel, fn):
    path = root / rel
    d = json.loads(path.read_text())
    fn(d)
    path.write_text(json.dumps(d))


def edit_sidecar(root, name, fn):
    path = root / "meta" / "efm" / name
    df = pd.read_parquet(path)
    df = fn(df)
    df.to_parquet(path, index=False)


def truncate_data(root):
    path = data_file(root)
    path.write_bytes(path.read_bytes()[:-200])  # no footer: what a crash before finalize() leaves


def split_data_file(root):
    """Episode 1's frames into their own data file (a valid layout), for the IX006 case."""
    path = data_file(root)
    df = pd.read_parquet(path)
    df[df["episode_index"] == 0].to_parquet(path, index=False)
    df[df["episode_index"] == 1].to_parquet(path.with_name("file-001.parquet"), index=False)
    edit_episodes(root, "data/file_index", [0, 1])


def set_at(df, row, col, value):
    df.at[row, col] = value


def tasks_with_duplicate(root):
    path = root / "meta" / "tasks.parquet"
    t = pd.read_parquet(path)
    extra = pd.DataFrame({"task_index": [2]}, index=pd.Index(["task 0"], name=t.index.name))
    pd.concat([t, extra]).to_parquet(path)
    edit_json(root, "meta/info.json", lambda i: i.__setitem__("total_tasks", 3))


def undeclared_column(root):
    edit_data(root, lambda d: d.__setitem__("extra", 1.0))


BROKEN_LEROBOT = {  # id: (how to break the LeRobot-written dataset, the error codes expected)
    "EFM-LY002 info.json": (lambda r: (r / "meta/info.json").write_text('{"fps": 10,'), ["EFM-LY002"]),
    "EFM-LY002 stats.json": (lambda r: (r / "meta/stats.json").write_text("{"), ["EFM-LY002"]),
    "EFM-LY003": (truncate_data, ["EFM-LY003"]),
    "EFM-LY004": (lambda r: (r / "meta/tasks.parquet").unlink(), ["EFM-LY004"]),
    "EFM-LY005": (lambda r: edit_episodes(r, "data/file_index", {1: 5}), ["EFM-LY005"]),
    "EFM-SC001": (
        lambda r: edit_json(r, "meta/info.json", lambda i: i.update(codebase_version="v2.1")),
        ["EFM-SC001"],
    ),
    "EFM-SC002": (
        lambda r: edit_json(
            r,
            "meta/info.json",
            lambda i: i["features"].update(
                {"observation.extra": {"dtype": "float32", "shape": [2], "names": None}}
            ),
        ),
        ["EFM-SC002"],
    ),
    "EFM-SC003": (
        lambda r: edit_json(r, "meta/info.json", lambda i: i["features"]["action"].update(shape=[3])),
        ["EFM-SC003"],
    ),
    "EFM-SC004": (
        lambda r: edit_json(r, "meta/info.json", lambda i: i.update(total_frames=41)),
        ["EFM-SC004"],
    ),
    "EFM-IX001": (lambda r: edit_data(r, lambda d: set_at(d, 10, "index", 11)), ["EFM-IX001"]),
    "EFM-IX002 renumbered": (
        lambda r: edit_episodes(r, "episode_index", {1: 2}),
        ["EFM-EP001", "EFM-IX002", "EFM-IX004", "EFM-VD003"],
    ),
    "EFM-IX003": (lambda r: edit_data(r, lambda d: set_at(d, 30, "frame_index", 99)), ["EFM-IX003"]),
    "EFM-IX005": (lambda r: edit_episodes(r, "dataset_from_index", {1: 21}), ["EFM-IX005"]),
    "EFM-EP001": (lambda r: edit_episodes(r, "length", {1: 19}), ["EFM-EP001"]),
    "EFM-TS001": (
        lambda r: edit_data(r, lambda d: set_at(d, 4, "timestamp", d.at[4, "timestamp"] + 0.03)),
        ["EFM-TS001"],
    ),
    "EFM-TS002": (
        lambda r: edit_data(r, lambda d: set_at(d, 5, "timestamp", d.at[4, "timestamp"])),
        ["EFM-TS002"],
    ),
    "EFM-TK001": (
        lambda r: edit_data(
            r, lambda d: d.__setitem__("task_index", np.where(d["episode_index"] == 1, 7, 0))
        ),
        ["EFM-TK001"],
    ),
    "EFM-TK002": (tasks_with_duplicate, ["EFM-TK002"]),
    "EFM-TK003": (lambda r: edit_episodes(r, "tasks", {1: ["task 0"]}), ["EFM-TK003"]),
    "EFM-NF001": (
        lambda r: edit_data(r, lambda d: set_at(d, 23, "action", np.array([0.0, np.nan], np.float32))),
        ["EFM-NF001"],
    ),
    "EFM-ST002": (lambda r: edit_json(r, "meta/stats.json", lambda s: s.pop("action")), ["EFM-ST002"]),
    "EFM-ST003": (
        lambda r: edit_json(r, "meta/stats.json", lambda s: s["action"]["max"].__setitem__(0, 9.0)),
        ["EFM-ST003"],
    ),
    "EFM-ST005": (lambda r: edit_episodes(r, "stats/action/mean", {1: [5.0, 5.0]}), ["EFM-ST005"]),
    "EFM-VD001": (lambda r: next((r / "videos").rglob("*.mp4")).unlink(), ["EFM-VD001"]),
    "EFM-VD002": (
        lambda r: next((r / "videos").rglob("*.mp4")).write_bytes(b"not a video" * 100),
        ["EFM-VD002"],
    ),
    "EFM-VD004": (
        lambda r: edit_episodes(r, "videos/observation.images.cam/to_timestamp", {1: 4.5}),
        ["EFM-VD004"],
    ),
}


@pytest.mark.parametrize("case", list(BROKEN_LEROBOT))
def test_each_break_gives_its_code(lerobot_base, tmp_path, case):
    root = copy(lerobot_base, tmp_path)
    breaker, expected = BROKEN_LEROBOT[case]
    breaker(root)
    assert codes(root) == expected


def unused_task(root):
    path = root / "meta" / "tasks.parquet"
    t = pd.read_parquet(path)
    pd.concat(
        [t, pd.DataFrame({"task_index": [2]}, index=pd.Index(["task 2"], name=t.index.name))]
    ).to_parquet(path)
    edit_json(root, "meta/info.json", lambda i: i.__setitem__("total_tasks", 3))


WARNED_LEROBOT = {  # id: (how to break it, the warning codes expected; no error expected)
    "EFM-SC005": (undeclared_column, ["EFM-SC005"]),
    "EFM-TK004": (unused_task, ["EFM-TK004"]),
    "EFM-ST001": (lambda r: (r / "meta/stats.json").unlink(), ["EFM-ST001"]),
    "EFM-ST004": (
        lambda r: edit_json(r, "meta/stats.json", lambda s: s["action"].update(count=[41])),
        ["EFM-ST004"],
    ),
}


@pytest.mark.parametrize("case", list(WARNED_LEROBOT))
def test_each_warning_gives_its_code(lerobot_base, tmp_path, case):
    root = copy(lerobot_base, tmp_path)
    breaker, expected = WARNED_LEROBOT[case]
    breaker(root)
    assert (codes(root), codes(root, "warning")) == ([], expected)


def test_ix006_episode_pointed_at_the_wrong_data_file(lerobot_base, tmp_path):
    root = copy(lerobot_base, tmp_path)
    split_data_file(root)
    assert codes(root) == [] and len(list((root / "data").rglob("*.parquet"))) == 2  # two files: still valid
    edit_episodes(root, "data/file_index", [0, 0])
    msgs = [f.message for f in findings(validate(root)) if f.code == "EFM-IX006"]
    assert codes(root) == ["EFM-IX006"] and msgs == [
        "episode 1: meta/episodes names data file data/chunk-000/file-000.parquet, which holds none of its frames"
    ]


def test_messages_name_episode_frame_and_file(lerobot_base, tmp_path):
    root = copy(lerobot_base, tmp_path)
    edit_data(root, lambda d: set_at(d, 4, "timestamp", d.at[4, "timestamp"] + 0.03))
    (ts,) = [f for f in findings(validate(root)) if f.code == "EFM-TS001"]
    assert ts.message.startswith("episode 0: frame 4 timestamp 0.4300 s is 0.0300 s off the 10 fps grid")
    assert ts.check == "timestamps (monotonic, on the fps grid)"
    truncate_data(root)
    (ly,) = findings(validate(root))
    assert ly.code == "EFM-LY003" and "data/chunk-000/file-000.parquet: cannot be read" in ly.message


def test_warnings_do_not_fail_validation_but_fail_on_warning(lerobot_base, tmp_path, capsys):
    root = copy(lerobot_base, tmp_path)
    undeclared_column(root)
    (root / "meta/stats.json").unlink()
    assert codes(root) == [] and codes(root, "warning") == ["EFM-SC005", "EFM-ST001"]
    assert efm(["inspect", "validate", str(root)]) == 0
    assert "EFM-SC005 warning: data column 'extra'" in capsys.readouterr().out
    assert efm(["inspect", "validate", str(root), "--fail-on", "warning"]) == 1
    capsys.readouterr()
    assert efm(["inspect", "validate", str(root), "--json", "--fail-on", "warning"]) == 1
    doc = json.loads(capsys.readouterr().out)
    assert doc["summary"] == {"errors": 0, "warnings": 2, "ok": True, "failed": True}
    assert efm(["inspect", "validate", str(root), "--json"]) == 0


def test_json_output_shape(lerobot_base, tmp_path, capsys):
    root = copy(lerobot_base, tmp_path)
    undeclared_column(root)
    edit_data(root, lambda d: set_at(d, 23, "action", np.array([0.0, np.nan], np.float32)))
    assert efm(["inspect", "validate", str(root), "--json"]) == 1
    doc = json.loads(capsys.readouterr().out)
    assert doc["dataset"] == str(root) and doc["fail_on"] == "error" and doc["tolerance_s"] == 1e-4
    assert (
        "timestamps (monotonic, on the fps grid)" in doc["checks"]
        and "efm sidecar (meta/efm/)" in doc["checks"]
    )
    assert doc["summary"] == {"errors": 1, "warnings": 1, "ok": False, "failed": True}
    assert [(f["code"], f["severity"]) for f in doc["findings"]] == [
        ("EFM-SC005", "warning"),
        ("EFM-NF001", "error"),
    ]
    assert set(doc["findings"][1]) == {"code", "severity", "check", "message"}
    assert (
        doc["findings"][1]["message"]
        == "feature 'action': 1 non-finite value(s); first in episode 1 frame 3 (dim 1)"
    )
    assert efm(["inspect", "validate", str(root), "--json", "--fail-on", "warning"]) == 1
    edit_data(root, lambda d: set_at(d, 23, "action", np.array([0.0, 0.0], np.float32)))
    edit_data(root, lambda d: d.drop(columns="extra", inplace=True))
    capsys.readouterr()
    # the value changed, so meta/stats.json no longer matches: a stats finding, as it should be
    assert efm(["inspect", "validate", str(root), "--json", "--fail-on", "warning"]) in (0, 1)
    doc = json.loads(capsys.readouterr().out)
    assert {f["code"] for f in doc["findings"]} <= {"EFM-ST003", "EFM-ST005"}


def test_not_a_dataset_is_a_finding(tmp_path, capsys):
    assert codes(tmp_path) == ["EFM-LY001"]
    assert efm(["inspect", "validate", str(tmp_path), "--json"]) == 1
    doc = json.loads(capsys.readouterr().out)
    assert doc["findings"][0]["code"] == "EFM-LY001" and doc["summary"]["ok"] is False


CRASH = """
import os, sys
import numpy as np
from lerobot.datasets.lerobot_dataset import LeRobotDataset
ds = LeRobotDataset.create("test/crash", fps=10, root=sys.argv[1], use_videos=False,
                           features={"action": {"dtype": "float32", "shape": (2,), "names": None}})
for e in range(2):
    for i in range(5):
        ds.add_frame({"action": np.zeros(2, np.float32), "task": "t"})
    ds.save_episode()
os._exit(1)  # killed before finalize()
"""


def test_dataset_left_by_a_crash_is_an_error_not_a_traceback(tmp_path, capsys):
    root = tmp_path / "crashed"
    proc = subprocess.run(
        [sys.executable, "-c", CRASH, str(root)], capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 1, proc.stderr
    # LeRobot 0.6.1 keeps the data file's footer and the episode metadata (buffered, 10 episodes) until finalize()
    assert codes(root) == ["EFM-LY003", "EFM-LY004"]
    assert efm(["inspect", "validate", str(root), "--json"]) == 1
    doc = json.loads(capsys.readouterr().out)
    assert doc["summary"]["ok"] is False and all(f["severity"] == "error" for f in doc["findings"])


# -- the pipeline's writer and its sidecar ---------------------------------------------------------
def test_pipeline_written_dataset_passes_with_its_sidecar(efm_base, lerobot_base, capsys):
    fs = findings(validate(efm_base, require_sidecar=True))
    assert fs == [], fs
    assert findings(validate(lerobot_base)) == []  # a foreign dataset: no sidecar expected
    assert codes(lerobot_base, require_sidecar=True) == ["EFM-SD001"]
    assert efm(["inspect", "validate", str(efm_base), "--require-sidecar", "--fail-on", "warning"]) == 0
    assert capsys.readouterr().out.rstrip().endswith("OK")


def garbage(path):
    path.write_bytes(b"PAR1 not really")


BROKEN_SIDECAR = {
    "EFM-SD001": (lambda r: (r / "meta/efm/subsets.json").unlink(), ["EFM-SD001"]),
    "EFM-SD002": (lambda r: garbage(r / "meta/efm/episodes.parquet"), ["EFM-SD002"]),
    "EFM-SD003 missing": (
        lambda r: edit_sidecar(r, "episodes.parquet", lambda d: d[d["episode_index"] != 1]),
        ["EFM-SD003"],
    ),
    "EFM-SD003 extra": (
        lambda r: edit_sidecar(
            r, "episodes.parquet", lambda d: pd.concat([d, d.tail(1).assign(episode_index=3)])
        ),
        ["EFM-SD003"],
    ),
    "EFM-SD004": (
        lambda r: edit_sidecar(r, "episodes.parquet", lambda d: d.assign(length=d["length"] + 1)),
        ["EFM-SD004"],
    ),
    "EFM-SD005": (
        lambda r: edit_json(r, "meta/efm/subsets.json", lambda s: s["1_demo"]["episodes"].update(push=[9])),
        ["EFM-SD005"],
    ),
    "EFM-SD006": (
        lambda r: edit_json(r, "meta/efm/subsets.json", lambda s: s["1_demo"]["episodes"].update(push=[0])),
        ["EFM-SD006"],
    ),
    "EFM-SD007 episode": (
        lambda r: edit_sidecar(
            r, "segments.parquet", lambda d: d.assign(episode_index=d["episode_index"] + 1)
        ),
        ["EFM-SD007"],
    ),
    "EFM-SD007 frames": (
        lambda r: edit_sidecar(r, "segments.parquet", lambda d: d.assign(end_frame=d["end_frame"] + 1)),
        ["EFM-SD007"],
    ),
    # the sidecar's records in another order than the data's episodes (counts and lengths can still agree)
    "EFM-SD008": (
        lambda r: edit_sidecar(
            r, "episodes.parquet", lambda d: d.assign(fingerprint=d["fingerprint"].values[::-1])
        ),
        ["EFM-SD008"],
    ),
}


@pytest.mark.parametrize("case", list(BROKEN_SIDECAR))
def test_each_sidecar_break_gives_its_code(efm_base, tmp_path, case):
    root = copy(efm_base, tmp_path)
    breaker, expected = BROKEN_SIDECAR[case]
    breaker(root)
    assert codes(root) == expected


def test_sidecar_without_fingerprints_is_a_warning(efm_base, tmp_path):
    """A sidecar of an older writer (no fingerprint column): staleness is checked by counts and lengths only."""
    root = copy(efm_base, tmp_path)
    edit_sidecar(root, "episodes.parquet", lambda d: d.drop(columns="fingerprint"))
    assert codes(root) == [] and codes(root, severity="warning") == ["EFM-SD009"]


def test_dataset_edited_without_its_sidecar_is_stale(efm_base, tmp_path):
    """What LeRobot's delete-episodes does to an efm dataset (the data loses its last episode, meta/efm
    does not): the sidecar is reported stale, not silently OK."""
    root = copy(efm_base, tmp_path)
    edit_data(root, lambda d: d.drop(d.index[d["episode_index"] == 2], inplace=True))
    drop_episode_row(root, 2)
    edit_json(root, "meta/info.json", lambda i: i.update(total_episodes=2, total_frames=13))
    fs = [f for f in findings(validate(root)) if f.check == "efm sidecar (meta/efm/)"]
    assert {f.code for f in fs} == {"EFM-SD003", "EFM-SD005", "EFM-SD007"}
    assert "meta/efm/episodes.parquet lists episodes [2] that the dataset does not have" in [
        f.message for f in fs
    ]


def _set_row(column, row, value):
    def fn(d):
        d[column] = d[column].astype(object)
        d.loc[d["episode_index"] == row, column] = value
        return d

    return lambda r: edit_sidecar(r, "episodes.parquet", fn)


BROKEN_PROVENANCE = {
    "EFM-PV001 columns": (
        lambda r: edit_sidecar(r, "episodes.parquet", lambda d: d.drop(columns=["source_file"])),
        ["EFM-PV001"],
    ),
    "EFM-PV001 one episode": (_set_row("source_record", 1, None), ["EFM-PV001"]),
    "EFM-PV001 bad json": (_set_row("fidelity_max_abs_err", 2, "not json"), ["EFM-PV001"]),
    "EFM-PV002 frame count": (_set_row("fidelity_frames_source", 1, 9), ["EFM-PV002"]),
    "EFM-PV002 max error": (_set_row("fidelity_max_abs_err", 0, json.dumps({"action": 0.5})), ["EFM-PV002"]),
    "EFM-PV002 drift": (_set_row("fidelity_ts_drift_s", 2, 0.01), ["EFM-PV002"]),
}


@pytest.mark.parametrize("case", list(BROKEN_PROVENANCE))
def test_each_provenance_break_gives_its_code(efm_base, tmp_path, case):
    root = copy(efm_base, tmp_path)
    breaker, expected = BROKEN_PROVENANCE[case]
    breaker(root)
    assert codes(root) == expected
    assert codes(root, severity="warning") == []


def test_video_samples_far_from_the_source_warn(efm_base, tmp_path, capsys):
    root = copy(efm_base, tmp_path)
    _set_row("fidelity_video_sample_mean_abs_err", 1, json.dumps({"observation.images.cam": 40.0}))(root)
    assert codes(root) == [] and codes(root, severity="warning") == ["EFM-PV003"]
    assert efm(["inspect", "validate", str(root), "--fail-on", "warning"]) == 1
    assert "EFM-PV003 warning: episode 1: video 'observation.images.cam'" in capsys.readouterr().out


def test_info_summarises_provenance_and_fidelity(efm_base, lerobot_base, capsys):
    from pipelines.inspect.summary import dataset_info

    prov = dataset_info(efm_base)["provenance"]
    assert prov["episodes"] == prov["with_provenance"] == prov["with_fidelity"] == 3 and prov["units"] == [
        "row"
    ]
    assert prov["frame_count_mismatches"] == 0 and prov["worst_ts_drift_s"] < 1e-6  # float32 timestamps
    assert prov["worst_source_ts_drift_s"] is None
    assert prov["max_abs_err"] == {"action": 0.0, "observation.state": 0.0}
    assert set(prov["video_sample_max_abs_err"]) == {"observation.images.cam"}
    assert dataset_info(lerobot_base)["provenance"] is None
    assert efm(["inspect", "info", str(efm_base)]) == 0
    out = capsys.readouterr().out
    assert "provenance 3/3 episodes  (units: row)" in out
    assert "3 episodes re-read; frame count mismatches 0; worst timestamp drift" in out
    assert "observation.images.cam" in out and "(sampled frames, >= 6 per episode)" in out


def test_lerobot_merge_and_delete_episodes_outputs_pass(lerobot_base, tmp_path):
    """LeRobot's own edit tools (merge, delete-episodes) give datasets without error findings:
    concatenated data files and video segments at non-zero offsets are not misread as misalignment."""
    from lerobot.datasets.dataset_tools import delete_episodes, merge_datasets
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    src = [LeRobotDataset("test/plain", root=copy(lerobot_base, tmp_path / str(i))) for i in range(2)]
    merged = merge_datasets(src, "test/merged", output_dir=tmp_path / "merged")
    assert merged.meta.total_episodes == 4
    assert findings(validate(tmp_path / "merged")) == []
    delete_episodes(src[0], [0], output_dir=tmp_path / "deleted", repo_id="test/deleted")
    assert codes(tmp_path / "deleted") == []


def test_every_code_is_documented_and_tested():
    """The module docstring's table lists exactly the codes the checks emit, each with one severity,
    and this file breaks a dataset for each of them."""
    import re
    from pathlib import Path

    import pipelines.inspect.validate as v

    table = dict(re.findall(r"^\| (EFM-[A-Z]{2}\d{3}) \| (error|warning)\s*\|", v.__doc__, re.M))
    here = Path(v.__file__)
    src = here.read_text().replace(v.__doc__, "") + "".join(
        here.with_name(n).read_text()
        for n in ("findings.py", "integrity.py", "sidecar_checks.py", "provenance_checks.py")
    )
    assert set(re.findall(r'"(EFM-[A-Z]{2}\d{3})"', src)) == set(table)
    assert set(re.findall(r'warn\(\s*out,\s*"(EFM-[A-Z]{2}\d{3})"', src)) == {
        c for c, s in table.items() if s == "warning"
    }
    tested = set(
        re.findall(
            r"EFM-[A-Z]{2}\d{3}",
            Path(__file__).read_text() + Path(__file__).with_name("test_inspect.py").read_text(),
        )
    )
    assert set(table) <= tested, sorted(set(table) - tested)
