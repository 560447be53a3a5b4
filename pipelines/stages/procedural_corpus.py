"""DVC stage `procedural_corpus`: the embedded default "human" corpus, generated cooking-tutorial videos.

Needs: conf/procedural_corpus.yaml (+ the active profile); numpy, opencv, PyAV. Writes:
datasets/procedural_corpus (videos/<id>.mp4, annotations.json in the YouCook2 format, dataset_card.md).
    efm stage procedural_corpus
    efm stage procedural_corpus --profile smoke --output /tmp/proc

Nothing here is human video: every frame is drawn by code (pipelines/data/procedural_scenes.py) from the
seed. A video follows one recipe's steps (an optional step is sometimes left out) with random step
durations and short idle gaps; each step is 1-3 motion primitives (stir, whisk, spread, chop, pour,
flip, shake, scoop) done by a drawn hand and utensil on an object, filmed as a close-up of that object
with the step's ingredient beside it (camera_plan). `annotations` are the steps,
`low_level_annotations` the primitives, which tile their step exactly. Video i depends only on the
seed, its index and its recipe (i mod n_recipes), never on n_videos or the number of workers.

The generator is `pipelines.data.procedural_corpus.generate_corpus`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pipelines.config import Outputs, as_outputs
from pipelines.data.procedural_corpus import generate_corpus
from pipelines.data.procedural_videos import CorpusConfig


class Config(CorpusConfig):
    """conf/procedural_corpus.yaml."""


def run(cfg: Config, outputs: Outputs | str | Path) -> dict[str, Any]:
    """Generate the corpus at `outputs.main` (atomically, replacing it whole); returns a summary."""
    return generate_corpus(cfg, as_outputs(outputs).main)
