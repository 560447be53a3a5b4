"""What stage `bc_eval` writes besides metrics.json: one metrics file per policy (runs/), the
per-episode and per-task tables (per_episode.csv, per_task.csv) and the recorded episodes (videos/)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from models.core.atomic_io import atomic_file


def write_runs(results: list[dict], folder: Path) -> None:
    """runs/<protocol>/demos_<n>/<method>/<task>/seed_<s>.json (runs/expert/<task>.json): one per policy."""
    groups: dict[tuple, list[dict]] = {}
    for r in results:
        groups.setdefault((r["protocol"], r["demos"], r["method"], r["task"], r["seed"]), []).append(r)
    for (pr, n, m, t, s), rs in groups.items():
        path = folder / (f"expert/{t}.json" if m == "expert" else f"{pr}/demos_{n}/{m}/{t}/seed_{s}.json")
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(
            json.dumps(
                {
                    "task": t,
                    "protocol": pr,
                    "demos": n,
                    "method": m,
                    "seed": s,
                    "success": float(np.mean([r["success"] for r in rs])),
                    "mean_return": float(np.mean([r["return"] for r in rs])),
                    "episodes": [{k: v for k, v in r.items() if k != "video"} for r in rs],
                },
                indent=1,
            )
        )


def write_csv(results: list[dict], output: Path) -> None:
    """per_episode.csv (every episode) and per_task.csv (per protocol, demos, method, task, seed)."""
    cols = [
        "protocol",
        "demos",
        "method",
        "task",
        "seed",
        "placement",
        "success",
        "first_success_step",
        "return",
        "steps",
        "max_steps",
    ]
    with open(output / "per_episode.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols, extrasaction="ignore")
        w.writeheader()
        w.writerows(results)
    groups: dict[tuple, list[dict]] = {}
    for r in results:
        groups.setdefault((r["protocol"], r["demos"], r["method"], r["task"], r["seed"]), []).append(r)
    with open(output / "per_task.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["protocol", "demos", "method", "task", "seed", "success", "n_episodes", "mean_return"])
        for (pr, n, m, t, s), rs in sorted(groups.items()):
            w.writerow(
                [
                    pr,
                    n,
                    m,
                    t,
                    s,
                    round(float(np.mean([r["success"] for r in rs])), 4),
                    len(rs),
                    round(float(np.mean([r["return"] for r in rs])), 2),
                ]
            )


def write_videos(results: list[dict], folder: Path, fps: int) -> None:
    """The recorded episodes as mp4 (H.264); takes each result's "video" frames out of it."""
    import av

    folder.mkdir(parents=True, exist_ok=True)
    for r in results:
        frames = r.pop("video", None)
        if frames is None:
            continue
        name = "expert" if r["method"] == "expert" else f"{r['protocol']}_demos_{r['demos']}_{r['method']}"
        path = folder / f"{name}_{r['task']}_placement_{r['placement']}.mp4"
        with atomic_file(path) as tmp, av.open(str(tmp), "w", format="mp4") as out:
            stream = out.add_stream("libx264", rate=fps)
            stream.width, stream.height, stream.pix_fmt = frames.shape[2], frames.shape[1], "yuv420p"
            for img in frames:
                for packet in stream.encode(av.VideoFrame.from_ndarray(img, format="rgb24")):
                    out.mux(packet)
            for packet in stream.encode():
                out.mux(packet)
