"""The generated tutorial corpus's vocabulary and plans: motion primitives and their sentences, the
recipes (steps, optional steps, ingredients), foods and their colours, and `plan_video` (which steps,
primitives and durations video i gets, from the seed alone). Rendering: pipelines/data/procedural_videos.py;
the stage: pipelines/stages/procedural_corpus.py."""

from __future__ import annotations

import zlib

import numpy as np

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
