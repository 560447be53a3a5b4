"""Provenance and fidelity of an efm dataset (the columns of `pipelines.data.provenance` and
`pipelines.data.fidelity` in meta/efm/episodes.parquet): the summary `efm inspect info` prints, and
the validator's check (codes EFM-PV001..PV003, table in pipelines/inspect/validate.py).

Tolerances: a numeric feature's max abs error may reach NUMERIC_RTOL x max(1, its largest |value|
in the data) (float32 rounding of float64 sources is ~6e-8 of the value); the written timestamps'
drift may reach the validator's `tolerance_s`; a video feature's mean abs pixel error over the
sampled frames may reach VIDEO_MEAN_ABS_TOL of 255 (lossy codecs give ~1; a wrong or shifted frame
gives tens), and exceeding it is a warning only.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from pipelines.data.fidelity import FIDELITY_COLUMNS
from pipelines.data.provenance import PROVENANCE_COLUMNS
from pipelines.inspect.findings import Finding, Tables, read_parquet
from pipelines.inspect.integrity import err, warn

NUMERIC_RTOL = 1e-6
VIDEO_MEAN_ABS_TOL = 8.0
JSON_COLUMNS = (
    "fidelity_max_abs_err",
    "fidelity_video_sample_max_abs_err",
    "fidelity_video_sample_mean_abs_err",
)


def _json(value) -> dict[str, Any] | None:
    """A JSON column's dict, or None when it is missing or not a JSON object."""
    if not isinstance(value, str):
        return None
    try:
        d = json.loads(value)
    except json.JSONDecodeError:
        return None
    return d if isinstance(d, dict) else None


def _missing(value) -> bool:
    return (
        value is None
        or (isinstance(value, float) and math.isnan(value))
        or (isinstance(value, str) and not value)
    )


def _worst(dicts) -> dict[str, float | None]:
    """feature -> largest value over episodes (None: some episode could not compare it)."""
    out: dict[str, float | None] = {}
    for d in dicts:
        for k, v in (d or {}).items():
            if v is None or out.get(k, 0.0) is None:
                out[k] = None
            else:
                out[k] = max(out.get(k, 0.0), float(v))
    return dict(sorted(out.items()))


def summary(root: str | Path) -> dict[str, Any] | None:
    """Per-dataset summary for `efm inspect info`, or None without meta/efm/episodes.parquet: episodes
    with provenance, units, frame-count mismatches, worst drifts, worst errors per feature."""
    import pandas as pd

    path = Path(root) / "meta" / "efm" / "episodes.parquet"
    if not path.exists():
        return None
    side = pd.read_parquet(path)
    cols = set(side.columns)
    has_prov = (
        side[list(PROVENANCE_COLUMNS)].notna().all(axis=1)
        if set(PROVENANCE_COLUMNS) <= cols
        else pd.Series(False, index=side.index)
    )
    out: dict[str, Any] = {
        "episodes": len(side),
        "with_provenance": int(has_prov.sum()),
        "units": sorted(side["source_unit"].dropna().unique().tolist()) if "source_unit" in cols else [],
        "with_fidelity": int(side["fidelity_frames_written"].notna().sum())
        if "fidelity_frames_written" in cols
        else 0,
    }
    if out["with_fidelity"]:
        wrote = side["fidelity_frames_written"]
        out["frame_count_mismatches"] = int(
            ((wrote != side["fidelity_frames_source"]) | (wrote != side["length"])).sum()
        )
        out["worst_ts_drift_s"] = float(side["fidelity_ts_drift_s"].max())
        src = side["fidelity_source_ts_drift_s"].dropna()
        out["worst_source_ts_drift_s"] = float(src.max()) if len(src) else None
        out["max_abs_err"] = _worst(map(_json, side["fidelity_max_abs_err"]))
        out["video_sample_max_abs_err"] = _worst(map(_json, side["fidelity_video_sample_max_abs_err"]))
        out["video_sample_mean_abs_err"] = _worst(map(_json, side["fidelity_video_sample_mean_abs_err"]))
        out["video_sample_frames_min"] = int(side["fidelity_video_sample_frames"].min())
    return out


def format_summary(s: dict[str, Any] | None) -> list[str]:
    """The lines `efm inspect info` prints (none for a dataset without an efm sidecar)."""
    if s is None:
        return []
    lines = [
        f"provenance {s['with_provenance']}/{s['episodes']} episodes  (units: {', '.join(s['units']) or '-'})"
    ]
    if not s["with_fidelity"]:
        return lines + ["fidelity   not measured (written before fidelity was recorded)"]
    src = s["worst_source_ts_drift_s"]
    lines.append(
        f"fidelity   {s['with_fidelity']} episodes re-read; frame count mismatches {s['frame_count_mismatches']}; "
        f"worst timestamp drift {s['worst_ts_drift_s']:.3g} s"
        + (f"; worst drift vs source timestamps {src:.3g} s" if src is not None else "")
    )
    for k, v in s["max_abs_err"].items():
        lines.append(f"  {k:<32} max abs err {'not compared' if v is None else f'{v:.3g}'} (all frames)")
    for k, v in s["video_sample_max_abs_err"].items():
        lines.append(
            f"  {k:<32} max abs err {v:.3g}, mean {s['video_sample_mean_abs_err'].get(k, 0):.3g} of 255 "
            f"(sampled frames, >= {s['video_sample_frames_min']} per episode)"
        )
    return lines


def provenance(t: Tables, out: list[Finding]) -> None:
    """EFM-PV001..PV003 for every episode of meta/efm/episodes.parquet (nothing for foreign datasets)."""
    path = t.root / "meta" / "efm" / "episodes.parquet"
    if not path.exists():
        return  # a foreign dataset, or EFM-SD001 says so
    side = read_parquet(path, out, "EFM-SD002")
    if side is None or "episode_index" not in side.columns:
        return  # EFM-SD002 / SD003
    lacking = [c for c in PROVENANCE_COLUMNS + FIDELITY_COLUMNS if c not in side.columns]
    if lacking:
        err(
            out,
            "EFM-PV001",
            f"meta/efm/episodes.parquet lacks provenance/fidelity columns {lacking} "
            "(written before they were recorded, or by another tool): re-run the ingester",
        )
        return
    lengths = dict(
        zip(t.episodes["episode_index"].astype(int), t.episodes["length"].astype(int), strict=True)
    )
    scale = {
        k: max(1.0, float(np.abs(t.ds.column(k)).max(initial=0.0)))
        for k in t.ds.features
        if k in t.data.columns and t.ds.features[k].get("dtype") not in ("video", "string")
    }
    for _, row in side.iterrows():
        _episode(row, lengths, scale, t.tolerance_s, out)


def _episode(
    row, lengths: dict[int, int], scale: dict[str, float], tolerance_s: float, out: list[Finding]
) -> None:
    e = int(row["episode_index"])
    empty = [c for c in PROVENANCE_COLUMNS + FIDELITY_COLUMNS[:3] if _missing(row[c])]
    bad_json = [c for c in JSON_COLUMNS if _json(row[c]) is None]
    if empty or bad_json:
        err(
            out,
            "EFM-PV001",
            f"episode {e}: provenance/fidelity missing in meta/efm/episodes.parquet: "
            f"{empty + bad_json} empty or not a JSON object",
        )
        return
    src, wrote, length = (
        int(row["fidelity_frames_source"]),
        int(row["fidelity_frames_written"]),
        lengths.get(e),
    )
    if src != wrote or (length is not None and wrote != length):
        err(
            out,
            "EFM-PV002",
            f"episode {e} ({row['source_file']}: {row['source_record']}): {wrote} frames written, "
            f"{src} in the source, {length} in meta/episodes",
        )
    if float(row["fidelity_ts_drift_s"]) > tolerance_s:
        err(
            out,
            "EFM-PV002",
            f"episode {e}: written timestamps drift {float(row['fidelity_ts_drift_s']):.3g} s "
            f"from frame_index / fps (tolerance {tolerance_s} s)",
        )
    for k, v in _json(row["fidelity_max_abs_err"]).items():
        tol = NUMERIC_RTOL * scale.get(k, 1.0)
        if v is None or float(v) > tol:
            err(
                out,
                "EFM-PV002",
                f"episode {e}: feature {k!r} differs from the source by "
                f"{'an incomparable shape' if v is None else f'{float(v):.3g}'} (tolerance {tol:.3g})",
            )
    for k, v in _json(row["fidelity_video_sample_mean_abs_err"]).items():
        if float(v) > VIDEO_MEAN_ABS_TOL:
            warn(
                out,
                "EFM-PV003",
                f"episode {e}: video {k!r} sampled frames differ from the source by "
                f"{float(v):.3g} of 255 on average (tolerance {VIDEO_MEAN_ABS_TOL}): wrong or shifted frames?",
            )
