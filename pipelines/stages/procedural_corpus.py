"""DVC stage `procedural_corpus`: the embedded default "human" corpus, generated cooking-tutorial videos.

Needs: conf/procedural_corpus.yaml (+ the active profile); numpy, opencv, PyAV. Writes:
datasets/procedural_corpus (videos/<id>.mp4, annotations.json in the YouCook2 format, dataset_card.md).
    efm stage procedural_corpus
    python -c "from pipelines.stages.procedural_corpus import run; run({'seed': 0, ...}, '/tmp/proc')"

Nothing here is human video: every frame is drawn by code (pipelines/procedural_scenes.py) from the
seed. A video follows one recipe's steps (an optional step is sometimes left out) with random step
durations and short idle gaps; each step is 1-3 motion primitives (stir, whisk, spread, chop, pour,
flip, shake, scoop) done by a drawn hand and utensil on an object, filmed as a close-up of that object
with the step's ingredient beside it (camera_plan). `annotations` are the steps,
`low_level_annotations` the primitives, which tile their step exactly. Video i depends only on the
seed, its index and its recipe (i mod n_recipes), never on n_videos or the number of workers.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from models.atomic_io import partial_dir, replace_dir
from pipelines.config import ConfigError, Outputs, as_outputs
from pipelines.data.procedural_recipes import ACTIONS, MAX_RECIPES, recipe_book, video_id
from pipelines.data.procedural_videos import render_video
from pipelines.job_pool import spawn_pool

log = logging.getLogger(__name__)


CONFIG_KEYS = (
    "seed",
    "n_videos",
    "n_recipes",
    "fps",
    "frames_per_video",
    "image_size",
    "validation_fraction",
    "crf",
    "close_up_zoom",
    "reframe_inside_step",
)


def _int(cfg: dict, key: str, lo: int, hi: int | None = None) -> int:
    v = cfg.get(key)
    if isinstance(v, bool) or not isinstance(v, int) or v < lo or (hi is not None and v > hi):
        raise ConfigError(
            f"conf/procedural_corpus.yaml: {key}: expected an integer in [{lo}, {hi if hi is not None else 'inf'}], got {v!r}"
        )
    return v


def _pair(cfg: dict, key: str, lo: int) -> tuple[int, int]:
    v = cfg.get(key)
    if not isinstance(v, list | tuple) or len(v) != 2 or not all(isinstance(x, int) and x >= lo for x in v):
        raise ConfigError(
            f"conf/procedural_corpus.yaml: {key}: expected a list of two integers >= {lo}, got {v!r}"
        )
    return int(v[0]), int(v[1])


def check_config(cfg: dict) -> dict:
    """The validated settings; raises ValueError naming the first missing or bad key."""
    for key in CONFIG_KEYS:
        if key not in cfg:
            raise ConfigError(
                f"conf/procedural_corpus.yaml: {key}: missing from the procedural_corpus config"
            )
    min_frames = 2 * max(
        sum(len(ACTIONS[s["action"]][0]) for s in steps) for _, steps in recipe_book(MAX_RECIPES)
    )
    c = dict(
        seed=_int(cfg, "seed", 0),
        n_videos=_int(cfg, "n_videos", 1, 1_000_000),
        n_recipes=_int(cfg, "n_recipes", 1, MAX_RECIPES),
        fps=_int(cfg, "fps", 1, 240),
        frames=_pair(cfg, "frames_per_video", min_frames),
        size=_pair(cfg, "image_size", 16),
        crf=_int(cfg, "crf", 0, 51),
        workers=_int({"workers": cfg.get("workers", 0)}, "workers", 0),
    )
    z = cfg["close_up_zoom"]
    if (
        not isinstance(z, list | tuple)
        or len(z) != 2
        or not all(isinstance(x, int | float) and not isinstance(x, bool) for x in z)
        or not 0.5 <= z[0] <= z[1] <= 4
    ):
        raise ConfigError(
            f"conf/procedural_corpus.yaml: close_up_zoom: expected [min, max] with 0.5 <= min <= max <= 4, got {z!r}"
        )
    p = cfg["reframe_inside_step"]
    if isinstance(p, bool) or not isinstance(p, int | float) or not 0 <= p <= 1:
        raise ConfigError(
            f"conf/procedural_corpus.yaml: reframe_inside_step: expected a probability in [0, 1], got {p!r}"
        )
    c["close_up_zoom"], c["reframe_inside_step"] = (float(z[0]), float(z[1])), float(p)
    if c["frames"][0] > c["frames"][1]:
        raise ConfigError(
            f"conf/procedural_corpus.yaml: frames_per_video: [min, max] with min <= max, got {list(c['frames'])}"
        )
    if c["size"][0] % 2 or c["size"][1] % 2:
        raise ConfigError(
            f"conf/procedural_corpus.yaml: image_size: h264 yuv420p needs an even height and width, got {list(c['size'])}"
        )
    f = cfg["validation_fraction"]
    if isinstance(f, bool) or not isinstance(f, int | float) or not 0 <= f < 1:
        raise ConfigError(
            f"conf/procedural_corpus.yaml: validation_fraction: expected a number in [0, 1), got {f!r}"
        )
    return c | {"validation_fraction": float(f)}


def assign_subsets(recipe_of: list[int], fraction: float, seed: int) -> list[str]:
    """'validation' for round(fraction * m) of each recipe's m videos (at least one when m >= 2 and
    fraction > 0, never all), chosen by a seeded permutation; 'training' for the rest."""
    out = ["training"] * len(recipe_of)
    for r in sorted(set(recipe_of)):
        members = [i for i, x in enumerate(recipe_of) if x == r]
        m = len(members)
        n_val = min(max(round(m * fraction), 1), m - 1) if fraction > 0 and m >= 2 else 0
        for k in np.random.default_rng([seed, r, 1]).permutation(m)[:n_val]:
            out[members[k]] = "validation"
    return out


def _worker_init() -> None:
    import cv2

    # One OpenCV thread wherever frames are drawn: with its thread pool, drawing gave frames that
    # differed slightly between runs under load (seen in CI), breaking byte-for-byte determinism.
    cv2.setNumThreads(1)


def _generate(jobs: list[dict], workers: int):
    """render_video over jobs in order (in this process, or in `workers` spawned processes)."""
    if workers <= 1:
        import cv2

        before = cv2.getNumThreads()
        _worker_init()
        try:
            yield from map(render_video, jobs)
        finally:
            cv2.setNumThreads(before)
        return
    with spawn_pool(workers, initializer=_worker_init) as pool:
        yield from pool.imap(render_video, jobs)


def dataset_card(settings: dict, book: list, db: dict, n_frames: int, n_bytes: int) -> str:
    """The markdown card: what generated the corpus, its settings, recipes and counts."""
    lines = [
        "# procedural_corpus: generated cooking-tutorial videos",
        "",
        "**This corpus is GENERATED by code, not recorded: there is no human video in it.** Every frame is drawn",
        "by `pipelines/procedural_corpus.py` (scenes in `pipelines/procedural_scenes.py`) from the seed below;",
        "the same settings give the same annotations and the same decoded frames.",
        "A drawn hand and utensil perform motion primitives (stir, whisk, spread, chop, pour, flip, shake, scoop)",
        "on drawn objects, with random viewpoint, colours, textures, speeds, durations, distractors and noise.",
        "Each recipe step is filmed as its own close-up of its work object (a new focus, zoom and angle: a cut",
        "where the previous step ends) with the step's ingredient beside the object; inside a step the motion",
        "and the utensil change at each primitive, and a step is sometimes reframed at one of them, so visual",
        "change points alone are ambiguous. The commentary is one sentence per step, as YouCook2's.",
        "",
        "The generator's settings were fixed from the data gate alone (`corpus_gate` in the `sherlock` stage's",
        "metrics: a change-point segmentation given the true number of steps, and a supervised GRU, each against",
        "uniform), before any SHERLock result on this corpus was looked at.",
        "",
        f"- settings: `{json.dumps(settings)}` (generator: `pipelines/procedural_corpus.py`)",
        f"- videos: {len(db)} ({sum(e['subset'] == 'training' for e in db.values())} training, "
        f"{sum(e['subset'] == 'validation' for e in db.values())} validation), frames: {n_frames}, "
        f"hours: {n_frames / settings['fps'] / 3600:.3f}, size: {n_bytes / 1e6:.2f} MB ({n_bytes} bytes of mp4)",
        "- files: `videos/<video_id>.mp4` (h264, yuv420p), `annotations.json` (YouCook2 format: `annotations` are",
        "  recipe steps, `low_level_annotations` the motion primitives tiling each step, times in seconds)",
        "- primitives: "
        + ", ".join(
            f"{m} {n}"
            for m, n in sorted(
                Counter(a["motion"] for e in db.values() for a in e["low_level_annotations"]).items()
            )
        ),
        "",
        "| recipe | steps (? = sometimes left out) | training | validation |",
        "|---|---|---|---|",
    ]
    for name, steps in book:
        vids = [e for e in db.values() if e["recipe_type"] == name]
        text = "; ".join(
            f"{s['action']} {s['food']} ({s['obj']}){'?' if s['optional'] else ''}" for s in steps
        )
        lines.append(
            f"| {name} | {text} | {sum(e['subset'] == 'training' for e in vids)} | "
            f"{sum(e['subset'] == 'validation' for e in vids)} |"
        )
    return "\n".join(lines) + "\n"


def run(cfg: dict[str, Any], outputs: Outputs | str | Path) -> dict[str, Any]:
    """Generate the corpus at `output` (atomically, replacing it whole); returns a summary."""
    outputs = as_outputs(outputs)
    output = outputs.main
    c = check_config(cfg)
    output = Path(output)
    if output.exists() and (
        not output.is_dir() or (any(output.iterdir()) and not (output / "annotations.json").exists())
    ):
        raise ValueError(f"{output}: exists and is not a procedural corpus; refusing to replace it")
    partial = partial_dir(output)
    shutil.rmtree(partial, ignore_errors=True)
    (partial / "videos").mkdir(parents=True)
    book = recipe_book(c["n_recipes"])
    jobs = [
        dict(
            index=i,
            cfg=c,
            recipe=book[i % c["n_recipes"]],
            path=str(partial / "videos" / f"{video_id(i)}.mp4"),
        )
        for i in range(c["n_videos"])
    ]
    available = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    workers = min(c["workers"] or available, len(jobs))
    log.info(
        "generating %d videos (%d recipes, %s frames, %s px, %d fps) with %d worker(s) into %s",
        len(jobs),
        min(c["n_recipes"], len(jobs)),
        list(c["frames"]),
        list(c["size"]),
        c["fps"],
        workers,
        output,
    )
    t0 = time.time()
    try:
        db, n_frames, n_bytes = {}, 0, 0
        for res in tqdm(_generate(jobs, workers), total=len(jobs), desc="procedural videos", unit="video"):
            db[res["id"]] = res["entry"]
            n_frames, n_bytes = n_frames + res["n_frames"], n_bytes + res["bytes"]
        subsets = assign_subsets(
            [i % c["n_recipes"] for i in range(len(jobs))], c["validation_fraction"], c["seed"]
        )
        for entry, subset in zip(db.values(), subsets, strict=True):
            entry["subset"] = subset
        (partial / "annotations.json").write_text(json.dumps({"database": db}, indent=1) + "\n")
        (partial / "dataset_card.md").write_text(
            dataset_card({k: cfg[k] for k in CONFIG_KEYS}, book, db, n_frames, n_bytes)
        )
        replace_dir(partial, output)
    except BaseException:
        shutil.rmtree(partial, ignore_errors=True)
        raise
    summary = dict(
        n_videos=len(db),
        n_frames=n_frames,
        n_recipes=len({e["recipe_type"] for e in db.values()}),
        seconds=round(time.time() - t0, 1),
        bytes=n_bytes,
    )
    log.info("procedural_corpus: %s", summary)
    return summary
