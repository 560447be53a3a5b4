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
import zlib
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from models.atomic_io import partial_dir, replace_dir
from pipelines.config import ConfigError, Outputs, as_outputs
from pipelines.data import procedural_scenes as scenes
from pipelines.job_pool import spawn_pool

log = logging.getLogger(__name__)

# action -> (primitives, step sentence templates)
ACTIONS = {
    "add": (
        ("pour",),
        ["pour the {food} into the {obj}", "add the {food} to the {obj}", "put the {food} in the {obj}"],
    ),
    "stir": (
        ("stir",),
        ["stir the {food} in the {obj}", "mix the {food} in the {obj}", "give the {food} a stir"],
    ),
    "chop": (
        ("chop", "scoop"),
        [
            "chop the {food} on the {obj}",
            "cut the {food} into small pieces",
            "dice the {food} and gather it up",
        ],
    ),
    "whisk": (
        ("whisk",),
        ["whisk the {food} in the {obj}", "beat the {food} until smooth", "whisk the {food} together"],
    ),
    "spread": (
        ("scoop", "spread"),
        [
            "spread the {food} on the bread",
            "scoop some {food} and spread it on the bread",
            "cover the bread with {food}",
        ],
    ),
    "flip": (
        ("flip",),
        ["flip the {food} in the {obj}", "turn the {food} over", "flip the {food} with a spatula"],
    ),
    "season": (
        ("shake", "stir"),
        [
            "season the {food} and mix it",
            "sprinkle salt over the {food} and stir",
            "add seasoning to the {food} in the {obj}",
        ],
    ),
    "fry": (
        ("stir", "flip"),
        ["fry the {food} in the {obj}", "cook the {food} in the {obj}, turning it", "saute the {food}"],
    ),
    "mash": (
        ("chop", "stir"),
        ["mash the {food} in the {obj}", "crush the {food} until smooth", "mash the {food} with a fork"],
    ),
    "garnish": (
        ("shake",),
        ["sprinkle the {food} on top", "garnish with {food}", "top the dish with some {food}"],
    ),
    "serve": (
        ("scoop", "pour"),
        [
            "serve the {food} into the {obj}",
            "ladle the {food} into the {obj}",
            "transfer the {food} to the {obj}",
        ],
    ),
}
PRIM_SENTENCES = {
    "stir": ["stir in circles", "move the spoon around in circles", "circle the spoon through the {obj}"],
    "whisk": ["whisk quickly", "beat with quick small circles", "whisk briskly in the {obj}"],
    "spread": ["spread it side to side", "sweep the knife back and forth", "smooth it across the bread"],
    "chop": ["chop up and down", "bring the knife down again and again", "press down with short strokes"],
    "pour": ["tilt and pour", "tip the cup so it pours", "pour it in slowly"],
    "flip": ["flip it over", "lift and turn it with the spatula", "toss it up and over"],
    "shake": ["shake the shaker", "give it a quick shake", "sprinkle it over the {obj}"],
    "scoop": ["scoop it up", "scoop with the spoon", "dip in and lift out"],
}
# recipe -> "action food object" steps; a trailing "?" marks a step a video may leave out
RECIPES = {
    "tomato soup": "chop tomatoes board|add water pot|add tomatoes pot|stir soup pot|season soup pot?|serve soup bowl",
    "pancakes": "add flour bowl|whisk batter bowl|add batter pan|flip pancake pan|garnish sugar pan?",
    "scrambled eggs": "whisk eggs bowl|add oil pan?|add eggs pan|stir eggs pan|season eggs pan",
    "garden salad": "chop lettuce board|chop cucumber board?|add lettuce bowl|add dressing bowl|stir salad bowl",
    "peanut butter toast": "chop banana board|spread butter plate?|spread peanut butter plate|garnish cinnamon plate",
    "fried rice": "add oil pan|add rice pan|fry rice pan|season rice pan?|serve rice bowl",
    "mashed potatoes": "chop potatoes board|add water pot|add potatoes pot|mash potatoes pot|season potatoes pot?",
    "guacamole": "chop avocado board|chop onion board?|add avocado bowl|mash guacamole bowl|season guacamole bowl",
    "vegetable stir fry": "chop peppers board|add oil pan|add peppers pan|fry vegetables pan|season vegetables pan?",
    "oatmeal": "add milk pot|add oats pot|stir oatmeal pot|serve oatmeal bowl|garnish berries bowl?",
    "french toast": "whisk eggs bowl|add oil pan|fry bread pan|flip toast pan?|garnish cinnamon plate",
    "hummus": "add chickpeas bowl|mash chickpeas bowl|add tahini bowl|whisk hummus bowl|spread hummus plate?",
    "omelette": "chop herbs board?|whisk eggs bowl|add eggs pan|flip omelette pan|serve omelette plate",
    "chocolate cake": "add flour bowl|add cocoa bowl|add milk bowl?|whisk batter bowl|add batter pan",
    "lemonade": "chop lemons board|add lemons bowl|add sugar bowl|add water bowl?|stir lemonade bowl",
    "popcorn": "add oil pot|add corn pot|fry popcorn pot|season popcorn pot?|serve popcorn bowl",
}
# recipes beyond the 16 above: a modifier and its extra step, put before the base recipe's last step
MODIFIERS = {
    "spicy": "garnish chili",
    "creamy": "add cream",
    "herby": "garnish herbs",
    "cheesy": "garnish cheese",
    "sweet": "garnish sugar",
    "smoky": "garnish paprika",
    "zesty": "add lemon juice",
}
MAX_RECIPES = len(RECIPES) * (1 + len(MODIFIERS))
FOODS = {
    "tomatoes": (205, 45, 35),
    "water": (80, 140, 225),
    "soup": (190, 70, 40),
    "flour": (245, 240, 230),
    "batter": (235, 205, 130),
    "pancake": (205, 150, 70),
    "sugar": (250, 250, 250),
    "eggs": (245, 215, 80),
    "oil": (225, 200, 70),
    "lettuce": (95, 175, 60),
    "cucumber": (60, 140, 75),
    "dressing": (235, 225, 175),
    "salad": (110, 170, 70),
    "banana": (245, 230, 120),
    "butter": (250, 232, 140),
    "peanut butter": (170, 110, 50),
    "cinnamon": (150, 80, 40),
    "rice": (240, 240, 225),
    "potatoes": (220, 190, 120),
    "avocado": (120, 165, 50),
    "onion": (225, 210, 230),
    "guacamole": (140, 180, 70),
    "peppers": (220, 60, 40),
    "vegetables": (120, 170, 60),
    "milk": (245, 245, 240),
    "oats": (210, 180, 130),
    "oatmeal": (215, 190, 145),
    "berries": (120, 40, 110),
    "bread": (210, 160, 90),
    "toast": (180, 120, 60),
    "chickpeas": (220, 190, 120),
    "tahini": (200, 170, 120),
    "hummus": (210, 180, 130),
    "herbs": (50, 130, 50),
    "omelette": (240, 200, 90),
    "cocoa": (90, 55, 35),
    "lemons": (245, 220, 50),
    "lemonade": (245, 235, 150),
    "corn": (245, 200, 60),
    "popcorn": (250, 240, 210),
    "chili": (200, 30, 20),
    "cream": (250, 248, 235),
    "cheese": (250, 210, 90),
    "paprika": (190, 60, 30),
    "lemon juice": (250, 240, 140),
}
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


def _parse(step: str) -> dict:
    words = step.split()
    return dict(
        action=words[0], food=" ".join(words[1:-1]), obj=words[-1].rstrip("?"), optional=step.endswith("?")
    )


def recipe_book(n: int) -> list[tuple[str, list[dict]]]:
    """The first n recipes as (name, steps); recipe r is the same whatever n is."""
    bases, out = list(RECIPES.items()), []
    for r in range(n):
        name, text = bases[r % len(bases)]
        steps = [_parse(s) for s in text.split("|")]
        if r >= len(bases):
            mod, extra = list(MODIFIERS.items())[r // len(bases) - 1]
            name, new = f"{mod} {name}", _parse(f"{extra} {steps[-2]['obj']}")
            steps = steps[:-2] + [new, steps[-1]] if len(steps) == 6 else steps[:-1] + [new, steps[-1]]
        out.append((name, steps))
    return out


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
    if not isinstance(z, list | tuple) or len(z) != 2 or not all(isinstance(x, int | float) and not isinstance(x, bool) for x in z) or not 0.5 <= z[0] <= z[1] <= 4:
        raise ConfigError(f"conf/procedural_corpus.yaml: close_up_zoom: expected [min, max] with 0.5 <= min <= max <= 4, got {z!r}")
    p = cfg["reframe_inside_step"]
    if isinstance(p, bool) or not isinstance(p, int | float) or not 0 <= p <= 1:
        raise ConfigError(f"conf/procedural_corpus.yaml: reframe_inside_step: expected a probability in [0, 1], got {p!r}")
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


def split_int(total: int, weights, minimum) -> list[int]:
    """Integers >= minimum (a number or one per weight) summing to total; what the minimums leave is shared
    in proportion to weights (largest remainder, ties to the earlier)."""
    w = np.asarray(weights, dtype=np.float64)
    mins = np.broadcast_to(np.asarray(minimum, dtype=int), w.shape)
    rest = total - int(mins.sum())
    share = rest * w / w.sum()
    out = np.floor(share).astype(int)
    for k in np.argsort(-(share - out), kind="stable")[: rest - int(out.sum())]:
        out[k] += 1
    return [int(x) for x in mins + out]


def plan_video(steps: list[dict], n_frames: int, fps: int, rng: np.random.Generator) -> list[dict]:
    """The timeline of one video: kept steps, each with frame range [f0, f1) and its primitives tiling it;
    idle frames before, between and after steps."""
    kept = [s for s in steps if not (s["optional"] and rng.random() < 0.25)]
    prims = [ACTIONS[s["action"]][0] for s in kept]
    n_prims = sum(len(p) for p in prims)
    idle = min(int(n_frames * rng.uniform(0.06, 0.25)), n_frames - n_prims)
    min_prim = max(1, min(round(0.4 * fps), (n_frames - idle) // n_prims))
    gaps = split_int(idle, rng.dirichlet([2.0] + [0.7] * (len(kept) - 1) + [2.0]), 0)
    lengths = split_int(
        n_frames - idle, [len(p) * rng.lognormal(0, 0.7) for p in prims], [len(p) * min_prim for p in prims]
    )
    f, plan = gaps[0], []
    for s, p, n, gap in zip(kept, prims, lengths, gaps[1:], strict=True):
        plan.append(dict(s, f0=f, f1=f + n, prims=[]))
        for prim, m in zip(p, split_int(n, rng.lognormal(0, 0.5, len(p)), min_prim), strict=True):
            plan[-1]["prims"].append(dict(prim=prim, obj=s["obj"], food=s["food"], f0=f, f1=f + m))
            f += m
        f += gap
    return plan


def video_id(i: int) -> str:
    return f"proc_{i:06d}"


def food_colour(food: str) -> np.ndarray:
    """The RGB colour of a food; foods not in FOODS get a fixed colour from their name."""
    if food in FOODS:
        return np.array(FOODS[food], dtype=np.float64)
    return np.frombuffer(zlib.crc32(food.encode()).to_bytes(4, "little"), dtype=np.uint8)[:3].astype(
        np.float64
    )


def encode_video(frames, path: str | Path, fps: int, crf: int, width: int, height: int) -> int:
    """Write RGB frames to an h264 yuv420p mp4 (one encoder thread, so output is reproducible); returns the count."""
    import av

    n = 0
    with av.open(str(path), mode="w", format="mp4") as box:
        stream = box.add_stream(
            "libx264", rate=fps, options={"crf": str(crf), "preset": "veryfast", "threads": "1"}
        )
        stream.width, stream.height, stream.pix_fmt = width, height, "yuv420p"
        for img in frames:
            box.mux(stream.encode(av.VideoFrame.from_ndarray(img, format="rgb24")))
            n += 1
        box.mux(stream.encode(None))
    return n


def camera_plan(plan: list[dict], scene: dict, c: dict, rng: np.random.Generator) -> tuple[list, list]:
    """(shots, ingredients) of a video: each step is filmed as its own close-up of its work object
    (a new focus, zoom and angle, as tutorials cut to a new shot per step; the cut comes where the
    previous step ends, so the idle gap before a step is filmed with it), a step is reframed once
    more at one of its primitive changes with probability `reframe_inside_step`, and the step's
    ingredient stands beside its object while the step lasts."""
    lo, hi = c["close_up_zoom"]
    shots, ingredients = [], []

    def shot(f0: int, obj: str) -> dict:
        centre = scene["objects"][obj]["c"]
        return dict(f0=f0, focus=centre + rng.uniform(-0.05, 0.05, 2), zoom=rng.uniform(lo, hi), th=rng.uniform(-0.35, 0.35))

    for k, s in enumerate(plan):
        shots.append(shot(plan[k - 1]["f1"] if k else 0, s["obj"]))  # the cut at the previous step's end
        inner = [p["f0"] for p in s["prims"][1:]]
        if inner and rng.random() < c["reframe_inside_step"]:
            shots.append(shot(int(rng.choice(inner)), s["obj"]))
        ingredients.append(dict(f0=s["f0"], f1=s["f1"], obj=s["obj"], food=s["food"], style=int(rng.integers(3))))
    return shots, ingredients


def compose_video(c: dict, i: int, recipe: tuple[str, list[dict]]) -> dict:
    """Everything about video i that rendering needs, drawn from the seed: its frame count, plan
    (steps with their primitives), YouCook2 entry (without its subset), scene, food colours, shots
    and ingredients. render_video draws it; the same c, i and recipe give the same dict."""
    name, steps = recipe
    rng = np.random.default_rng([c["seed"], i])
    n_frames, fps, (h, w) = int(rng.integers(c["frames"][0], c["frames"][1] + 1)), c["fps"], c["size"]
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
    shots, ingredients = camera_plan(plan, scene, c, np.random.default_rng([c["seed"], i, 2]))
    entry = {
        "duration": n_frames / fps,
        "subset": "training",
        "recipe_type": name,
        "video_url": f"generated://{video_id(i)}",
        "annotations": high,
        "low_level_annotations": low,
    }
    return dict(n_frames=n_frames, fps=fps, plan=plan, entry=entry, scene=scene, foods=foods, shots=shots,
                ingredients=ingredients, rng=rng)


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
    h, w = c["size"]
    written = encode_video(frames_of(v), job["path"], c["fps"], c["crf"], w, h)
    return dict(id=video_id(i), entry=v["entry"], n_frames=written, bytes=os.path.getsize(job["path"]))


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
