"""`efm inspect info` and `efm inspect stats`: what a person checks first about a dataset."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pipelines.data.demo_subsets import read_subsets
from pipelines.data.lerobot_writer import read_card
from pipelines.data.v3_layout import V3Dataset
from pipelines.inspect.provenance_checks import format_summary, summary


def dataset_info(root: str | Path) -> dict[str, Any]:
    """Episodes, frames, fps, duration, features, tasks with counts, videos, size, subsets, card, and
    the provenance/fidelity summary (None for datasets without an efm sidecar)."""
    ds = V3Dataset(root)
    tasks = ds.tasks()
    counts = ds.data.groupby("task_index").agg(
        frames=("index", "size"), episodes=("episode_index", "nunique")
    )
    task_rows = []
    for _, t in tasks.iterrows():
        ti = int(t["task_index"])
        row = counts.loc[ti] if ti in counts.index else None
        task_rows.append(
            {
                "task": t["task"],
                "task_index": ti,
                "episodes": int(row["episodes"]) if row is not None else 0,
                "frames": int(row["frames"]) if row is not None else 0,
            }
        )
    features = {
        k: {"dtype": f.get("dtype"), "shape": list(f.get("shape", [])), "names": f.get("names")}
        for k, f in ds.features.items()
    }
    videos = {}
    for k in ds.video_keys:
        vi = ds.features[k].get("info", {})
        videos[k] = {
            "codec": vi.get("video.codec"),
            "resolution": f"{vi.get('video.width')}x{vi.get('video.height')}",
            "pix_fmt": vi.get("video.pix_fmt"),
            "fps": vi.get("video.fps"),
        }
    subsets = {
        name: {
            "seed": s.get("seed"),
            "episodes": sum(len(v) for v in s["episodes"].values()),
            "tasks": len(s["episodes"]),
        }
        for name, s in read_subsets(root).items()
    }
    card = read_card(root)
    return {
        "root": str(ds.root),
        "codebase_version": ds.info.get("codebase_version"),
        "robot_type": ds.info.get("robot_type"),
        "episodes": int(ds.info.get("total_episodes", len(ds.episodes))),
        "frames": int(ds.info.get("total_frames", len(ds.data))),
        "fps": ds.fps,
        "duration_s": round(float(ds.info.get("total_frames", 0)) / ds.fps, 2) if ds.fps else None,
        "features": features,
        "tasks": task_rows,
        "videos": videos,
        "size_on_disk_mb": round(ds.size_on_disk() / 2**20, 2),
        "subsets": subsets,
        "source": card.get("source"),
        "generated": card.get("generated"),
        "provenance": summary(root),
    }


def format_info(info: dict[str, Any]) -> str:
    lines = [
        f"dataset   {info['root']}  (LeRobot {info['codebase_version']}, robot {info['robot_type']})",
        f"source    {info['source'] or 'unknown (not written by efm)'}"
        + (f"  [{info['generated']}]" if info["generated"] else ""),
        f"episodes  {info['episodes']}   frames {info['frames']}   fps {info['fps']:g}   duration {info['duration_s']} s",
        f"size      {info['size_on_disk_mb']} MiB",
        "features:",
    ]
    for k, f in info["features"].items():
        names = f["names"]
        if isinstance(names, list) and len(names) > 6:
            names = names[:6] + [f"... ({len(names)})"]
        lines.append(f"  {k:<32} {f['dtype']:<8} {str(tuple(f['shape'])):<14} {names if names else ''}")
    if info["videos"]:
        lines.append("videos:")
        lines += [
            f"  {k:<32} {v['codec']} {v['resolution']} {v['pix_fmt']} @ {v['fps']} fps"
            for k, v in info["videos"].items()
        ]
    lines.append(f"tasks ({len(info['tasks'])}):")
    lines += [
        f"  [{t['task_index']}] {t['task']!r}: {t['episodes']} episodes, {t['frames']} frames"
        for t in info["tasks"]
    ]
    if info["subsets"]:
        lines.append("subsets:")
        lines += [
            f"  {n:<10} {s['episodes']} episodes over {s['tasks']} tasks (seed {s['seed']})"
            for n, s in info["subsets"].items()
        ]
    lines += format_summary(info.get("provenance"))
    return "\n".join(lines)


def feature_stats(root: str | Path) -> dict[str, dict[str, list[float]]]:
    """Per numeric feature and dimension: count, mean, std, min, max (computed from the data files)."""
    ds = V3Dataset(root)
    out = {}
    for key, spec in ds.features.items():
        if spec.get("dtype") in ("video", "image", "string") or key not in ds.data.columns:
            continue
        arr = ds.column(key)
        out[key] = {
            "count": len(arr),
            "mean": arr.mean(0).tolist(),
            "std": arr.std(0).tolist(),
            "min": arr.min(0).tolist(),
            "max": arr.max(0).tolist(),
            "names": spec.get("names") if isinstance(spec.get("names"), list) else None,
        }
    return out


def format_stats(stats: dict[str, dict]) -> str:
    lines = []
    for key, s in stats.items():
        lines.append(f"{key}  (n={s['count']})")
        names = s["names"] or [str(i) for i in range(len(s["mean"]))]
        for i, name in enumerate(names[: len(s["mean"])]):
            lines.append(
                f"  {str(name):<22} mean {s['mean'][i]: .4g}  std {s['std'][i]: .4g}  "
                f"min {s['min'][i]: .4g}  max {s['max'][i]: .4g}"
            )
    return "\n".join(lines) if lines else "no numeric features"
