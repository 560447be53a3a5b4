"""`efm inspect validate`: check a LeRobot v3.0 dataset's integrity, with a readable report."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pipelines.data.v3_layout import LayoutError, V3Dataset

REQUIRED_INFO = ("codebase_version", "fps", "features", "total_episodes", "total_frames", "data_path")
DEFAULT_COLUMNS = ("timestamp", "frame_index", "episode_index", "index", "task_index")


@dataclass
class Check:
    name: str
    problems: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems


def _schema(ds: V3Dataset) -> Check:
    c = Check("schema")
    missing = [k for k in REQUIRED_INFO if k not in ds.info]
    if missing:
        c.problems.append(f"meta/info.json lacks {missing}")
    if ds.info.get("codebase_version") != "v3.0":
        c.problems.append(f"codebase_version is {ds.info.get('codebase_version')!r}, expected 'v3.0'")
    cols = set(ds.data.columns)
    for key, spec in ds.features.items():
        if spec.get("dtype") == "video":
            if "video_path" not in ds.info:
                c.problems.append("video features but no video_path in meta/info.json")
            continue
        if key not in cols:
            c.problems.append(f"feature {key!r} declared in info.json but missing from data parquet")
            continue
        shape = tuple(spec.get("shape", ()))
        if spec.get("dtype") in ("float32", "float64", "int64", "int32", "bool") and len(ds.data):
            width = ds.column(key, ds.data.iloc[:1]).shape[1]
            if int(np.prod(shape, dtype=int)) != width:
                c.problems.append(f"feature {key!r}: declared shape {shape}, data has {width} values per frame")
    for key in DEFAULT_COLUMNS:
        if key not in cols:
            c.problems.append(f"data parquet lacks column {key!r}")
    if ds.info.get("total_frames") != len(ds.data):
        c.problems.append(f"info.json total_frames={ds.info.get('total_frames')} but data has {len(ds.data)} rows")
    if ds.info.get("total_episodes") != len(ds.episodes):
        c.problems.append(f"info.json total_episodes={ds.info.get('total_episodes')} but meta/episodes has {len(ds.episodes)}")
    return c


def _indices(ds: V3Dataset) -> Check:
    c = Check("contiguous indices")
    d = ds.data.sort_values("index")
    idx = d["index"].to_numpy()
    if not np.array_equal(idx, np.arange(len(d))):
        c.problems.append(f"global index is not 0..{len(d) - 1} (first mismatch at position {int(np.argmax(idx != np.arange(len(d))))})")
    eps = np.sort(ds.episodes["episode_index"].to_numpy())
    if not np.array_equal(eps, np.arange(len(eps))):
        c.problems.append("episode_index in meta/episodes is not 0..E-1")
    for ep, rows in d.groupby("episode_index"):
        fi = rows["frame_index"].to_numpy()
        if not np.array_equal(fi, np.arange(len(fi))):
            c.problems.append(f"episode {ep}: frame_index is not 0..{len(fi) - 1}")
    return c


def _timestamps(ds: V3Dataset, tolerance_s: float) -> Check:
    c = Check("timestamps (monotonic, on the fps grid)")
    for ep, rows in ds.data.sort_values("index").groupby("episode_index"):
        ts = rows["timestamp"].to_numpy(dtype=np.float64)
        if (np.diff(ts) <= 0).any():
            k = int(np.argmax(np.diff(ts) <= 0))
            c.problems.append(f"episode {ep}: timestamp not increasing at frame {k + 1} ({ts[k]:.4f} -> {ts[k + 1]:.4f})")
            continue
        err = np.abs(ts - rows["frame_index"].to_numpy() / ds.fps)
        if (err > tolerance_s).any():
            k = int(np.argmax(err > tolerance_s))
            c.problems.append(f"episode {ep}: frame {k} timestamp {ts[k]:.4f} s is {err[k]:.4f} s off the {ds.fps:g} fps grid")
    return c


def _finite(ds: V3Dataset) -> Check:
    c = Check("finite numeric features (no NaN/Inf)")
    for key, spec in ds.features.items():
        if spec.get("dtype") not in ("float32", "float64") or key not in ds.data.columns:
            continue
        arr = ds.column(key)
        bad = ~np.isfinite(arr)
        if bad.any():
            row = int(np.argmax(bad.any(axis=1)))
            r = ds.data.iloc[row]
            c.problems.append(f"feature {key!r}: {int(bad.sum())} non-finite value(s); first in episode "
                              f"{int(r['episode_index'])} frame {int(r['frame_index'])} (dim {int(np.argmax(bad[row]))})")
    return c


def _frame_counts(ds: V3Dataset) -> Check:
    c = Check("frame counts (meta vs parquet vs decoded video)")
    rows_per_ep = ds.data.groupby("episode_index").size()
    decoded_times: dict[str, object] = {}
    for _, ep in ds.episodes.iterrows():
        e = int(ep["episode_index"])
        n_meta, n_rows = int(ep["length"]), int(rows_per_ep.get(e, 0))
        if n_meta != n_rows:
            c.problems.append(f"episode {e}: meta says {n_meta} frames, data parquet has {n_rows}")
        for key in ds.video_keys:
            path, start, stop = ds.video_file(key, e)
            if not path.exists():
                c.problems.append(f"episode {e}: {key}: video file {path.relative_to(ds.root)} is missing")
                continue
            if path not in decoded_times:
                decoded_times[path] = ds.frame_times(path)
            t = decoded_times[path]
            tol = 0.5 / ds.fps
            n_video = int(((t >= start - tol) & (t < stop - tol)).sum())
            if n_video != n_rows:
                c.problems.append(f"episode {e}: {key}: {n_video} decoded video frames in "
                                  f"[{start:.3f}, {stop:.3f}) s, data parquet has {n_rows}")
    return c


def validate(root, tolerance_s: float = 1e-4) -> list[Check]:
    """Run every check; a folder that cannot be read at all gives a single failed 'layout' check."""
    try:
        ds = V3Dataset(root)
        checks = [_schema(ds)]
        checks += [_indices(ds), _timestamps(ds, tolerance_s), _finite(ds), _frame_counts(ds)]
    except (LayoutError, OSError, KeyError) as e:
        return [Check("layout", [str(e)])]
    return checks


def report(root, checks: list[Check]) -> str:
    lines = [f"validate {root}"]
    for c in checks:
        lines.append(f"  [{'PASS' if c.ok else 'FAIL'}] {c.name}")
        lines += [f"         - {p}" for p in c.problems[:20]]
        if len(c.problems) > 20:
            lines.append(f"         ... and {len(c.problems) - 20} more")
    n_fail = sum(not c.ok for c in checks)
    lines.append("OK" if n_fail == 0 else f"FAILED: {n_fail} check(s)")
    return "\n".join(lines)
