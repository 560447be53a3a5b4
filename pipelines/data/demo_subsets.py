"""Named, seeded demonstration subsets: lists of episode indices per task, not copies of data.

Stored as `meta/efm/subsets.json` beside a dataset:
    {"3_demos": {"seed": 0, "episodes": {"drawer-open-v3": [4, 1, 2], ...}}, "1_demo": ..., "held_out": ...}
"k demos" subsets are nested: the 1-demo subset is the first episode of the 3-demo one. "held_out"
is every recorded episode of a task not in the largest demo subset.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np

SUBSETS_FILE = Path("meta") / "efm" / "subsets.json"


def subset_name(k: int) -> str:
    return f"{k}_demo" if k == 1 else f"{k}_demos"


def make_demo_subsets(episodes_by_task: Mapping[str, Iterable[int]], demos: Iterable[int], seed: int) -> dict:
    """Seeded nested selections of `k` episodes per task for each k in `demos`, plus "held_out".

    Raises ValueError naming the task when a task has too few episodes to leave one held out.
    """
    demos = sorted(set(int(k) for k in demos))
    largest = demos[-1]
    rng = np.random.default_rng(seed)
    order: dict[str, list[int]] = {}
    for task in sorted(episodes_by_task):
        eps = sorted(int(e) for e in episodes_by_task[task])
        if len(eps) < largest + 1:
            raise ValueError(
                f"task {task}: {len(eps)} usable episodes, need {largest} demos + at least 1 held out; "
                "record more episodes per task"
            )
        order[task] = [eps[i] for i in rng.permutation(len(eps))]
    subsets = {
        subset_name(k): {"seed": seed, "episodes": {t: o[:k] for t, o in order.items()}} for k in demos
    }
    subsets["held_out"] = {"seed": seed, "episodes": {t: sorted(o[largest:]) for t, o in order.items()}}
    return subsets


def read_subsets(root: str | Path) -> dict:
    path = Path(root) / SUBSETS_FILE
    if not path.exists():
        return {}
    return json.loads(path.read_text())


def load_subset(root: str | Path, name: str, tasks: Iterable[str] | None = None) -> list[int]:
    """Episode indices of subset `name` (optionally only for `tasks`), sorted.

    Raises KeyError naming the dataset and the available subsets when `name` is unknown.
    """
    subsets = read_subsets(root)
    if name not in subsets:
        raise KeyError(f"{root}: no subset {name!r}; available: {sorted(subsets)}")
    by_task = subsets[name]["episodes"]
    wanted = by_task if tasks is None else {t: by_task[t] for t in tasks}
    return sorted(e for eps in wanted.values() for e in eps)
