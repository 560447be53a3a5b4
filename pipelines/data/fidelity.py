"""Fidelity of a written dataset: re-read every episode after `finalize()` and compare it with what the
writer was handed (the source values), per episode.

Columns added to `meta/efm/episodes.parquet` (JSON columns are objects feature -> number, sorted keys):

| column                               | meaning |
|--------------------------------------|---------|
| `fidelity_frames_source`             | frames the source gives (provenance `frames`; else the frames handed to the writer) |
| `fidelity_frames_written`            | frames of the episode re-read from the data parquet files |
| `fidelity_ts_drift_s`                | max over frames of abs(timestamp - frame_index / fps) in the written data |
| `fidelity_source_ts_drift_s`         | for sources with their own timestamps (MCAP log times, video pts): max abs(source sample time - the time the frame stands for); NaN otherwise |
| `fidelity_max_abs_err`               | JSON: per numeric feature, max abs(written - source) over every frame and dimension |
| `fidelity_video_sample_max_abs_err`  | JSON: per video feature, max abs pixel error (0..255) over the *sampled* frames only |
| `fidelity_video_sample_mean_abs_err` | JSON: per video feature, mean abs pixel error over the sampled frames (lossy codecs make the max large; the mean shows wrong frames) |
| `fidelity_video_sample_frames`       | how many frames per video feature were compared |

Memory stays bounded for long video episodes: of each video feature only frames at multiples of
a power-of-two stride are kept (between VIDEO_SAMPLES and 2 * VIDEO_SAMPLES - 1 of them, evenly
spaced, once the episode has that many), and every episode's reference is spilled to a temporary
folder (outside the output) as soon as the episode is saved. Numeric features are compared whole.
A sampled frame that cannot be decoded counts as error 255.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

VIDEO_SAMPLES = 8
SOURCE_DRIFT_KEY = "efm.source_ts_drift_s"  # optional per-frame key of a stream: |source time - frame time|
FIDELITY_COLUMNS = (
    "fidelity_frames_source",
    "fidelity_frames_written",
    "fidelity_ts_drift_s",
    "fidelity_source_ts_drift_s",
    "fidelity_max_abs_err",
    "fidelity_video_sample_max_abs_err",
    "fidelity_video_sample_mean_abs_err",
    "fidelity_video_sample_frames",
)


def _r(x: float) -> float:
    """Rounded to 6 significant digits, so the written tables do not carry float noise."""
    return float(f"{float(x):.6g}")


class EpisodeReference:
    """The source values of one episode as its frames go past (see the module docstring)."""

    def __init__(self, features: Mapping[str, dict]):
        self.numeric: dict[str, list[np.ndarray]] = {
            k: [] for k, f in features.items() if f["dtype"] not in ("video", "image", "string")
        }
        self.video_keys = [k for k, f in features.items() if f["dtype"] == "video"]
        self.samples: dict[int, dict[str, np.ndarray]] = {}  # frame index -> video key -> (H, W, 3) uint8
        self.stride, self.n, self.source_drift = 1, 0, None

    def add(self, frame: Mapping[str, Any]) -> None:
        for k, values in self.numeric.items():
            values.append(np.array(frame[k], dtype=np.float64).reshape(-1))
        if self.video_keys and self.n % self.stride == 0:
            self.samples[self.n] = {k: np.array(frame[k], dtype=np.uint8) for k in self.video_keys}
            if len(self.samples) >= 2 * VIDEO_SAMPLES:  # keep every other one: the stride doubles
                self.stride *= 2
                self.samples = {i: s for i, s in self.samples.items() if i % self.stride == 0}
        if SOURCE_DRIFT_KEY in frame:
            d = float(frame[SOURCE_DRIFT_KEY])
            self.source_drift = d if self.source_drift is None else max(self.source_drift, d)
        self.n += 1

    def save(self, path: Path) -> None:
        idx = sorted(self.samples)
        arrays = {f"num/{k}": np.stack(v) if v else np.zeros((0, 0)) for k, v in self.numeric.items()}
        arrays |= {f"vid/{k}": np.stack([self.samples[i][k] for i in idx]) for k in self.video_keys}
        np.savez(path, sample_indices=np.asarray(idx, dtype=np.int64), **arrays)


def _decoded(ds, key: str, episode: int, wanted: list[int]) -> dict[int, np.ndarray]:
    """Frame index -> decoded frame, for the wanted frames of one episode's video segment."""
    return dict(ds.indexed_frames(key, episode, wanted))


def _load(path: Path, prefix: str) -> dict[str, np.ndarray]:
    with np.load(path) as z:
        return {k[len(prefix) :]: z[k] for k in z.files if k.startswith(prefix)}


def _numeric_errors(ds, rows, ref: dict[str, np.ndarray], err: dict[str, float]) -> None:
    """Update `err` (feature -> max abs error so far) with one episode's rows of one data file."""
    fi = rows["frame_index"].to_numpy()
    for k, src in ref.items():
        if k not in rows.columns:
            err[k] = float("inf")
            continue
        got = ds.column(k, rows)
        ok = fi < len(src)
        e_k = (
            float("inf")
            if got.shape[1] != src.shape[1]
            else float(np.max(np.abs(got[ok] - src[fi[ok]]), initial=0.0))
        )
        err[k] = max(err.get(k, 0.0), e_k)


def _video_errors(ds, episode: int, ref_path: Path) -> tuple[dict[str, float], dict[str, float], int]:
    """(max, mean) abs pixel error per video feature over the sampled frames, and how many."""
    with np.load(ref_path) as z:
        idx = [int(i) for i in z["sample_indices"]]
    vmax, vmean = {}, {}
    for k, samples in _load(ref_path, "vid/").items():
        got = _decoded(ds, k, episode, idx) if idx else {}
        diffs = [
            np.abs(got[i].astype(np.int16) - s.astype(np.int16))
            if i in got and got[i].shape == s.shape
            else np.full(s.shape, 255, np.int16)
            for i, s in zip(idx, samples, strict=True)
        ]
        vmax[k] = _r(max((float(d.max()) for d in diffs), default=0.0))
        vmean[k] = _r(float(np.mean([d.mean() for d in diffs])) if diffs else 0.0)
    return vmax, vmean, len(idx) if vmax else 0


def measure(root: Path, ref_dir: Path, sources: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The fidelity columns (FIDELITY_COLUMNS) of every episode of the finalized dataset at `root`,
    against the references saved in `ref_dir` (`<episode_index>.npz`, by `EpisodeReference.save`).
    `sources[e]` holds episode e's `frames` (the source's frame count) and `ts_drift_s` (or None).
    Reads one data file at a time and decodes only the sampled frames."""
    import pandas as pd

    from pipelines.data.v3_layout import V3Dataset

    ds = V3Dataset(root)
    n = len(sources)
    written, drift = [0] * n, [0.0] * n
    err: list[dict[str, float]] = [{} for _ in range(n)]
    for f in ds.data_files():
        df = pd.read_parquet(f)
        for e, rows in df.groupby("episode_index", sort=True):
            e = int(e)
            if not 0 <= e < n:
                raise ValueError(f"{f}: frames of episode {e}, but {n} episodes were written")
            written[e] += len(rows)
            fi = rows["frame_index"].to_numpy()
            drift[e] = max(
                drift[e], float(np.max(np.abs(rows["timestamp"].to_numpy(np.float64) - fi / ds.fps)))
            )
            _numeric_errors(ds, rows, _load(ref_dir / f"{e}.npz", "num/"), err[e])
    out = []
    for e, src in enumerate(sources):
        vmax, vmean, n_sampled = _video_errors(ds, e, ref_dir / f"{e}.npz")
        drift_src = src.get("ts_drift_s")
        out.append(
            {
                "fidelity_frames_source": int(src["frames"]),
                "fidelity_frames_written": int(written[e]),
                "fidelity_ts_drift_s": _r(drift[e]),
                "fidelity_source_ts_drift_s": float("nan") if drift_src is None else _r(drift_src),
                "fidelity_max_abs_err": json.dumps(
                    {k: _r(v) if np.isfinite(v) else None for k, v in err[e].items()}, sort_keys=True
                ),
                "fidelity_video_sample_max_abs_err": json.dumps(vmax, sort_keys=True),
                "fidelity_video_sample_mean_abs_err": json.dumps(vmean, sort_keys=True),
                "fidelity_video_sample_frames": n_sampled,
            }
        )
    return out
