"""The validator's checks of LeRobot's own files: schema, indices, lengths, timestamps, tasks, values,
statistics, videos. Each `check(t, out)` appends `Finding`s (codes: pipelines/inspect/validate.py)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from pipelines.inspect.findings import Finding, Tables

REQUIRED_INFO = ("codebase_version", "fps", "features", "total_episodes", "total_frames", "data_path")
DEFAULT_COLUMNS = ("timestamp", "frame_index", "episode_index", "index", "task_index")
NUMERIC = ("float32", "float64", "int64", "int32", "int16", "int8", "uint8", "bool")
STATS_RTOL = 1e-4  # relative to the feature's range per dimension; stats are float64 of float32 data


def err(out: list[Finding], code: str, message: str) -> None:
    out.append(Finding(code, "error", "", message))


def warn(out: list[Finding], code: str, message: str) -> None:
    out.append(Finding(code, "warning", "", message))


def _numeric_keys(t: Tables) -> list[str]:
    return [k for k, f in t.ds.features.items() if f.get("dtype") in NUMERIC and k in t.data.columns]


def schema(t: Tables, out: list[Finding]) -> None:
    info, cols = t.ds.info, set(t.data.columns)
    missing = [k for k in REQUIRED_INFO if k not in info]
    if missing:
        err(out, "EFM-SC001", f"meta/info.json lacks {missing}")
    if info.get("codebase_version") != "v3.0":
        err(
            out,
            "EFM-SC001",
            f"meta/info.json: codebase_version is {info.get('codebase_version')!r}, expected 'v3.0'",
        )
    for key, spec in t.ds.features.items():
        if spec.get("dtype") == "video":
            if "video_path" not in info:
                err(out, "EFM-SC001", f"meta/info.json: video feature {key!r} but no video_path")
            continue
        if key not in cols:
            err(
                out,
                "EFM-SC002",
                f"feature {key!r} declared in meta/info.json but missing from the data parquet",
            )
            continue
        shape = tuple(spec.get("shape", ()))
        if spec.get("dtype") in NUMERIC and len(t.data):
            width = t.ds.column(key, t.data.iloc[:1]).shape[1]
            if int(np.prod(shape, dtype=int)) != width:
                err(
                    out,
                    "EFM-SC003",
                    f"feature {key!r}: declared shape {shape}, data has {width} values per frame",
                )
    for key in DEFAULT_COLUMNS:
        if key not in cols:
            err(out, "EFM-SC002", f"data parquet lacks column {key!r}")
    for key in sorted(cols - set(t.ds.features)):
        warn(out, "EFM-SC005", f"data column {key!r} is not declared in meta/info.json features")
    totals = [
        ("total_frames", len(t.data), "data rows"),
        ("total_episodes", len(t.episodes), "meta/episodes rows"),
        ("total_tasks", len(t.tasks), "meta/tasks.parquet rows"),
    ]
    for key, n, what in totals:
        if key in info and info[key] != n:
            err(out, "EFM-SC004", f"meta/info.json {key}={info[key]} but there are {n} {what}")


def indices(t: Tables, out: list[Finding]) -> None:
    if any(k not in t.data.columns for k in ("index", "episode_index", "frame_index")):
        return  # EFM-SC002 says so
    idx = np.sort(t.data["index"].to_numpy())
    if not np.array_equal(idx, np.arange(len(idx))):
        k = int(np.argmax(idx != np.arange(len(idx))))
        err(
            out,
            "EFM-IX001",
            f"global index is not 0..{len(idx) - 1}: at sorted position {k} found {idx[k]} "
            f"({len(idx) - len(np.unique(idx))} duplicate(s))",
        )
    eps = np.sort(t.episodes["episode_index"].to_numpy())
    if not np.array_equal(eps, np.arange(len(eps))):
        k = int(np.argmax(eps != np.arange(len(eps))))
        err(
            out,
            "EFM-IX002",
            f"meta/episodes episode_index is not 0..{len(eps) - 1}: at position {k} found {eps[k]}",
        )
    known = set(eps.tolist())
    for ep, rows in t.data.sort_values("index").groupby("episode_index"):
        if int(ep) not in known:
            err(
                out,
                "EFM-IX004",
                f"data has {len(rows)} frames of episode {ep}, which meta/episodes does not list",
            )
        fi = rows["frame_index"].to_numpy()
        if not np.array_equal(fi, np.arange(len(fi))):
            k = int(np.argmax(fi != np.arange(len(fi))))
            err(
                out,
                "EFM-IX003",
                f"episode {ep}: frame_index is not 0..{len(fi) - 1} "
                f"(row {k} of the episode has frame_index {fi[k]})",
            )


def _file_rows(t: Tables) -> dict[str, set]:
    """Which episodes each data file holds (relative path -> set of episode indices)."""
    out = {}
    for f in sorted(t.root.glob("data/chunk-*/file-*.parquet")):
        out[t.rel(f)] = set(pd.read_parquet(f, columns=["episode_index"])["episode_index"].tolist())
    return out


def episode_lengths(t: Tables, out: list[Finding]) -> None:
    rows = t.data.groupby("episode_index")
    sizes = rows.size()
    lo, hi = (rows["index"].min(), rows["index"].max()) if "index" in t.data.columns else ({}, {})
    held = _file_rows(t) if "data/chunk_index" in t.episodes.columns else {}
    for _, ep in t.episodes.iterrows():
        e, n_meta = int(ep["episode_index"]), int(ep["length"])
        n = int(sizes.get(e, 0))
        if n_meta != n:
            err(out, "EFM-EP001", f"episode {e}: meta/episodes length is {n_meta}, the data has {n} frames")
        if (
            n
            and "dataset_from_index" in ep
            and (int(ep["dataset_from_index"]), int(ep["dataset_to_index"])) != (int(lo[e]), int(hi[e]) + 1)
        ):
            err(
                out,
                "EFM-IX005",
                f"episode {e}: meta/episodes dataset_from_index..to_index is "
                f"{int(ep['dataset_from_index'])}..{int(ep['dataset_to_index'])}, "
                f"its frames have index {int(lo[e])}..{int(hi[e]) + 1}",
            )
        if "data/chunk_index" in ep and "data_path" in t.ds.info:
            rel = t.ds.info["data_path"].format(
                chunk_index=int(ep["data/chunk_index"]), file_index=int(ep["data/file_index"])
            )
            if rel not in held:
                err(
                    out,
                    "EFM-LY005",
                    f"episode {e}: meta/episodes names data file {rel}, which does not exist",
                )
            elif n and e not in held[rel]:
                err(
                    out,
                    "EFM-IX006",
                    f"episode {e}: meta/episodes names data file {rel}, which holds none of its frames",
                )


def timestamps(t: Tables, out: list[Finding]) -> None:
    if "timestamp" not in t.data.columns or not t.ds.fps:
        return
    tol = t.tolerance_s
    for ep, rows in t.data.sort_values("index").groupby("episode_index"):
        ts = rows["timestamp"].to_numpy(dtype=np.float64)
        step = np.diff(ts)
        bad = ~(step > 0)
        if bad.any() or not np.isfinite(ts).all():
            k = int(np.argmax(bad)) if bad.any() else int(np.argmax(~np.isfinite(ts))) - 1
            err(
                out,
                "EFM-TS002",
                f"episode {ep}: timestamp not increasing at frame {k + 1} ({ts[k]:.4f} -> {ts[k + 1]:.4f} s)",
            )
            continue
        dev = np.abs(ts - np.arange(len(ts)) / t.ds.fps)  # the k-th frame by index (frame_index: IX003)
        if (dev > tol).any():
            k = int(np.argmax(dev > tol))
            err(
                out,
                "EFM-TS001",
                f"episode {ep}: frame {k} timestamp {ts[k]:.4f} s is {dev[k]:.4f} s off the "
                f"{t.ds.fps:g} fps grid (tolerance {tol:g} s; {int((dev > tol).sum())} frame(s) off)",
            )


def tasks(t: Tables, out: list[Finding]) -> None:
    tt = t.tasks
    if "task_index" not in tt.columns or "task" not in tt.columns:
        err(
            out,
            "EFM-TK002",
            f"meta/tasks.parquet has columns {list(tt.columns)}, expected task and task_index",
        )
        return
    for col in ("task_index", "task"):
        dup = tt[col][tt[col].duplicated()].tolist()
        if dup:
            err(out, "EFM-TK002", f"meta/tasks.parquet: duplicate {col} {dup[:5]}")
    by_index = dict(zip(tt["task_index"].astype(int), tt["task"], strict=True))
    if "task_index" not in t.data.columns:
        return
    used = set(t.data["task_index"].astype(int).unique().tolist())
    for ti in sorted(used - set(by_index)):
        r = t.data[t.data["task_index"] == ti].iloc[0]
        n = int((t.data["task_index"] == ti).sum())
        err(
            out,
            "EFM-TK001",
            f"task_index {ti} ({n} frames; first: episode {int(r['episode_index'])} frame "
            f"{int(r['frame_index'])}) is not in meta/tasks.parquet",
        )
    for ti in sorted(set(by_index) - used):
        warn(
            out,
            "EFM-TK004",
            f"task {by_index[ti]!r} (task_index {ti}) in meta/tasks.parquet is used by no frame",
        )
    if "tasks" not in t.episodes.columns:
        return
    frame_tasks = t.data.groupby("episode_index")["task_index"].unique()
    for _, ep in t.episodes.iterrows():
        e = int(ep["episode_index"])
        listed = {str(s) for s in ep["tasks"]}
        unknown = sorted(listed - set(by_index.values()))
        if unknown:
            err(out, "EFM-TK003", f"episode {e}: meta/episodes tasks {unknown} are not in meta/tasks.parquet")
        if e in frame_tasks.index:
            actual = {by_index[int(i)] for i in frame_tasks[e] if int(i) in by_index}
            if actual and actual != listed:
                err(
                    out,
                    "EFM-TK003",
                    f"episode {e}: meta/episodes lists tasks {sorted(listed)}, "
                    f"its frames have {sorted(actual)}",
                )


def finite(t: Tables, out: list[Finding]) -> None:
    for key in _numeric_keys(t):
        if t.ds.features[key].get("dtype") not in ("float32", "float64"):
            continue
        arr = t.ds.column(key, t.data)
        bad = ~np.isfinite(arr)
        if bad.any():
            row = int(np.argmax(bad.any(axis=1)))
            r = t.data.iloc[row]
            err(
                out,
                "EFM-NF001",
                f"feature {key!r}: {int(bad.sum())} non-finite value(s); first in episode "
                f"{int(r['episode_index'])} frame {int(r['frame_index'])} (dim {int(np.argmax(bad[row]))})",
            )


def _close(stored, computed: np.ndarray, scale: np.ndarray) -> np.ndarray:
    stored = np.asarray(stored, dtype=np.float64).reshape(-1)
    if stored.shape != computed.shape:
        return np.zeros(computed.shape, bool)
    return np.abs(stored - computed) <= STATS_RTOL * scale + 1e-6


def _compare(where: str, key: str, stats: dict, arr: np.ndarray, out: list[Finding], code: str) -> None:
    if not len(arr) or not np.isfinite(arr).all():
        return  # NaN/Inf: EFM-NF001 says so; statistics of broken values cannot be judged
    lo, hi = arr.min(0), arr.max(0)
    scale = np.maximum(np.maximum(np.abs(lo), np.abs(hi)), hi - lo)
    for name, value in (("min", lo), ("max", hi), ("mean", arr.mean(0))):
        if name not in stats:
            continue
        ok = _close(stats[name], value, scale)
        if not ok.all():
            d = int(np.argmax(~ok))
            got = np.asarray(stats[name], dtype=np.float64).reshape(-1)
            shown = (
                f"{got[d]:.6g}" if got.shape == value.shape else f"{got.size} values for {value.size} dims"
            )
            err(
                out,
                code,
                f"{where}: {key!r} {name} is {shown}, the data gives {value[d]:.6g} (dim {d}; "
                f"{int((~ok).sum())} dim(s) differ)",
            )


def stats(t: Tables, out: list[Finding]) -> None:
    """User features only: the bookkeeping columns' stats (index, timestamp, ...) follow from the checks above."""
    keys = [k for k in _numeric_keys(t) if k not in DEFAULT_COLUMNS]
    if t.stats_missing:
        warn(out, "EFM-ST001", "meta/stats.json is missing")
    elif t.stats is not None:
        for key in keys:
            s = t.stats.get(key)
            if not isinstance(s, dict) or not {"min", "max", "mean"} <= set(s):
                err(out, "EFM-ST002", f"meta/stats.json has no min/max/mean for numeric feature {key!r}")
                continue
            arr = t.ds.column(key, t.data)
            _compare("meta/stats.json", key, s, arr, out, "EFM-ST003")
            count = np.asarray(s.get("count", [len(arr)])).reshape(-1)
            if count.size and int(count[0]) != len(arr):
                warn(
                    out,
                    "EFM-ST004",
                    f"meta/stats.json: {key!r} count is {int(count[0])}, the data has {len(arr)} frames",
                )
    by_ep = dict(tuple(t.data.groupby("episode_index")))
    for key in keys:
        cols = {n: f"stats/{key}/{n}" for n in ("min", "max", "mean")}
        if not all(c in t.episodes.columns for c in cols.values()):
            continue
        for _, ep in t.episodes.iterrows():
            e = int(ep["episode_index"])
            if e not in by_ep:
                continue  # EFM-EP001
            arr = t.ds.column(key, by_ep[e])
            _compare(
                f"episode {e} (meta/episodes stats)",
                key,
                {n: ep[c] for n, c in cols.items()},
                arr,
                out,
                "EFM-ST005",
            )


def videos(t: Tables, out: list[Finding]) -> None:
    import av

    sizes = t.data.groupby("episode_index").size()
    decoded: dict = {}
    spans: dict = {}
    for key in t.ds.video_keys:
        need = [f"videos/{key}/{c}" for c in ("chunk_index", "file_index", "from_timestamp", "to_timestamp")]
        if not all(c in t.episodes.columns for c in need) or "video_path" not in t.ds.info:
            err(out, "EFM-VD001", f"{key}: meta/episodes lacks the video location columns {need}")
            continue
        for _, ep in t.episodes.iterrows():
            e, n_rows = int(ep["episode_index"]), int(sizes.get(int(ep["episode_index"]), 0))
            rel = t.ds.info["video_path"].format(
                video_key=key, chunk_index=int(ep[need[0]]), file_index=int(ep[need[1]])
            )
            start, stop = float(ep[need[2]]), float(ep[need[3]])
            path = t.root / rel
            if n_rows and abs((stop - start) - n_rows / t.ds.fps) > max(t.tolerance_s, 1e-3):
                err(
                    out,
                    "EFM-VD004",
                    f"episode {e}: {key}: segment [{start:.4f}, {stop:.4f}) s of {rel} spans "
                    f"{stop - start:.4f} s, its {n_rows} frames need {n_rows / t.ds.fps:.4f} s",
                )
            spans.setdefault(rel, []).append((start, stop, e))
            if not path.exists():
                err(out, "EFM-VD001", f"episode {e}: {key}: video file {rel} is missing")
                continue
            if rel not in decoded:
                try:
                    decoded[rel] = t.ds.frame_times(path)
                except (av.error.FFmpegError, OSError, IndexError) as exc:
                    decoded[rel] = exc
            if isinstance(decoded[rel], Exception):
                err(
                    out,
                    "EFM-VD002",
                    f"episode {e}: {key}: video file {rel} cannot be decoded ({decoded[rel]})",
                )
                continue
            ft = decoded[rel]
            tol = 0.5 / t.ds.fps
            n_video = int(((ft >= start - tol) & (ft < stop - tol)).sum())
            if n_video != n_rows:
                err(
                    out,
                    "EFM-VD003",
                    f"episode {e}: {key}: {n_video} decoded video frames in "
                    f"[{start:.3f}, {stop:.3f}) s of {rel}, data parquet has {n_rows}",
                )
    for rel, segs in spans.items():
        segs.sort()
        for (s0, e0, a), (s1, _, b) in zip(segs, segs[1:], strict=False):
            if s1 < e0 - 0.5 / t.ds.fps:
                err(
                    out,
                    "EFM-VD004",
                    f"{rel}: episode {b}'s segment starts at {s1:.4f} s, inside episode {a}'s "
                    f"[{s0:.4f}, {e0:.4f}) s",
                )
