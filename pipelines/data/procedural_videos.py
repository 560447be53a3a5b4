"""Rendering the generated tutorial videos: their settings (`CorpusConfig`, conf/procedural_corpus.yaml),
the camera plan (a close-up per step), composing the frames of one planned video
(pipelines/data/procedural_scenes.py draws them) and encoding it to MP4."""

from __future__ import annotations

import os
from functools import cache
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import pydantic

from pipelines.config import StageConfig
from pipelines.data import procedural_scenes as scenes
from pipelines.data.heap_zeroing import zeroed_allocations
from pipelines.data.procedural_recipes import (
    ACTIONS,
    MAX_RECIPES,
    PRIM_SENTENCES,
    food_colour,
    plan_video,
    recipe_book,
    video_id,
)

# Integers and numbers as the YAML gives them (no "10" for 10, no true for 1; an int stays an int in
# the card's settings).
Int = Annotated[int, pydantic.Field(strict=True)]
Number = Annotated[int, pydantic.Field(strict=True)] | Annotated[float, pydantic.Field(strict=True)]


@cache
def min_frames() -> int:
    """The shortest video any recipe fits in: two frames per primitive of its longest recipe."""
    return 2 * max(sum(len(ACTIONS[s["action"]][0]) for s in steps) for _, steps in recipe_book(MAX_RECIPES))


class CorpusConfig(StageConfig):
    """The generator's settings (conf/procedural_corpus.yaml), checked when loaded."""

    seed: Annotated[Int, pydantic.Field(ge=0)]
    n_videos: Annotated[Int, pydantic.Field(ge=1, le=1_000_000)]
    n_recipes: Annotated[Int, pydantic.Field(ge=1, le=MAX_RECIPES)]
    fps: Annotated[Int, pydantic.Field(ge=1, le=240)]
    frames_per_video: tuple[Int, Int]  # [min, max] frames, inclusive
    image_size: tuple[Int, Int]  # [height, width], even (h264 yuv420p)
    validation_fraction: Number
    crf: Annotated[Int, pydantic.Field(ge=0, le=51)]
    workers: Annotated[Int, pydantic.Field(ge=0)]
    close_up_zoom: tuple[Number, Number]
    reframe_inside_step: Number

    @pydantic.field_validator("frames_per_video")
    @classmethod
    def _frames(cls, v: tuple[int, int]) -> tuple[int, int]:
        if min(v) < min_frames():
            raise ValueError(f"expected a list of two integers >= {min_frames()}, got {list(v)}")
        if v[0] > v[1]:
            raise ValueError(f"[min, max] with min <= max, got {list(v)}")
        return v

    @pydantic.field_validator("image_size")
    @classmethod
    def _size(cls, v: tuple[int, int]) -> tuple[int, int]:
        if min(v) < 16:
            raise ValueError(f"expected a list of two integers >= 16, got {list(v)}")
        if v[0] % 2 or v[1] % 2:
            raise ValueError(f"h264 yuv420p needs an even height and width, got {list(v)}")
        return v

    @pydantic.field_validator("validation_fraction")
    @classmethod
    def _fraction(cls, v: float) -> float:
        if not 0 <= v < 1:
            raise ValueError(f"expected a number in [0, 1), got {v!r}")
        return v

    @pydantic.field_validator("close_up_zoom")
    @classmethod
    def _zoom(cls, v: tuple[float, float]) -> tuple[float, float]:
        if not 0.5 <= v[0] <= v[1] <= 4:
            raise ValueError(f"expected [min, max] with 0.5 <= min <= max <= 4, got {list(v)}")
        return v

    @pydantic.field_validator("reframe_inside_step")
    @classmethod
    def _probability(cls, v: float) -> float:
        if not 0 <= v <= 1:
            raise ValueError(f"expected a probability in [0, 1], got {v!r}")
        return v

    def settings(self) -> dict[str, Any]:
        """What determines the corpus, as the card records it (the worker count does not)."""
        return self.model_dump(mode="json", exclude={"profile", "workers"})


def encode_video(frames, path: str | Path, fps: int, crf: int, width: int, height: int) -> int:
    """Write RGB frames to an h264 yuv420p mp4 whose bytes depend on the frames alone (one encoder
    thread; heap blocks zero-filled while it runs: pipelines/data/heap_zeroing.py); returns the count."""
    import av

    n = 0
    with zeroed_allocations(), av.open(str(path), mode="w", format="mp4") as box:
        stream = box.add_stream(
            "libx264", rate=fps, options={"crf": str(crf), "preset": "veryfast", "threads": "1"}
        )
        stream.width, stream.height, stream.pix_fmt = width, height, "yuv420p"
        for img in frames:
            box.mux(stream.encode(av.VideoFrame.from_ndarray(img, format="rgb24")))
            n += 1
        box.mux(stream.encode(None))
    return n


def camera_plan(
    plan: list[dict], scene: dict, c: CorpusConfig, rng: np.random.Generator
) -> tuple[list, list]:
    """(shots, ingredients) of a video: each step is filmed as its own close-up of its work object
    (a new focus, zoom and angle, as tutorials cut to a new shot per step; the cut comes where the
    previous step ends, so the idle gap before a step is filmed with it), a step is reframed once
    more at one of its primitive changes with probability `reframe_inside_step`, and the step's
    ingredient stands beside its object while the step lasts."""
    lo, hi = c.close_up_zoom
    shots, ingredients = [], []

    def shot(f0: int, obj: str) -> dict:
        centre = scene["objects"][obj]["c"]
        return dict(
            f0=f0,
            focus=centre + rng.uniform(-0.05, 0.05, 2),
            zoom=rng.uniform(lo, hi),
            th=rng.uniform(-0.35, 0.35),
        )

    for k, s in enumerate(plan):
        shots.append(shot(plan[k - 1]["f1"] if k else 0, s["obj"]))  # the cut at the previous step's end
        inner = [p["f0"] for p in s["prims"][1:]]
        if inner and rng.random() < c.reframe_inside_step:
            shots.append(shot(int(rng.choice(inner)), s["obj"]))
        ingredients.append(
            dict(f0=s["f0"], f1=s["f1"], obj=s["obj"], food=s["food"], style=int(rng.integers(3)))
        )
    return shots, ingredients


def compose_video(c: CorpusConfig, i: int, recipe: tuple[str, list[dict]]) -> dict:
    """Everything about video i that rendering needs, drawn from the seed: its frame count, plan
    (steps with their primitives), YouCook2 entry (without its subset), scene, food colours, shots
    and ingredients. render_video draws it; the same c, i and recipe give the same dict."""
    name, steps = recipe
    rng = np.random.default_rng([c.seed, i])
    lo, hi = c.frames_per_video
    n_frames, fps, (h, w) = int(rng.integers(lo, hi + 1)), c.fps, c.image_size
    plan = plan_video(steps, n_frames, fps, rng)
    high, low = [], []
    for s in plan:
        sentence = ACTIONS[s["action"]][1][int(rng.integers(3))].format(food=s["food"], obj=s["obj"])
        high.append({"id": len(high), "segment": [s["f0"] / fps, s["f1"] / fps], "sentence": sentence})
        for p in s["prims"]:
            sentence = PRIM_SENTENCES[p["prim"]][int(rng.integers(3))].format(obj=s["obj"])
            low.append(
                {
                    "id": len(low),
                    "segment": [p["f0"] / fps, p["f1"] / fps],
                    "sentence": sentence,
                    "motion": p["prim"],
                }
            )
    foods = {s["food"]: food_colour(s["food"]) + rng.uniform(-15, 15, 3) for s in steps}
    scene = scenes.make_scene(rng, h, w, list(dict.fromkeys(s["obj"] for s in steps)))
    shots, ingredients = camera_plan(plan, scene, c, np.random.default_rng([c.seed, i, 2]))
    entry = {
        "duration": n_frames / fps,
        "subset": "training",
        "recipe_type": name,
        "video_url": f"generated://{video_id(i)}",
        "annotations": high,
        "low_level_annotations": low,
    }
    return dict(
        n_frames=n_frames,
        fps=fps,
        plan=plan,
        entry=entry,
        scene=scene,
        foods=foods,
        shots=shots,
        ingredients=ingredients,
        rng=rng,
    )


def frames_of(v: dict):
    """The RGB frames (H, W, 3) uint8 of a composed video (compose_video), in order; call once per
    composed video (drawing consumes its generator)."""
    prims = [p for s in v["plan"] for p in s["prims"]]
    return scenes.render(
        v["scene"], prims, v["n_frames"], v["fps"], v["foods"], v["rng"], v["shots"], v["ingredients"]
    )


def render_video(job: dict) -> dict:
    """Generate video job['index'] into job['path']; returns its id, YouCook2 entry, frame count and bytes."""
    c, i = job["cfg"], job["index"]
    v = compose_video(c, i, job["recipe"])
    h, w = c.image_size
    written = encode_video(frames_of(v), job["path"], c.fps, c.crf, w, h)
    return dict(id=video_id(i), entry=v["entry"], n_frames=written, bytes=os.path.getsize(job["path"]))
