"""`EventVideo`: one video as an event-learning sample (what SHERLock, the segmentation baselines
and Video2Skill train and are scored on); `pipelines.data.event_data` builds them from a dataset.

  frames      (T, D) float32 frame embeddings, in frame order
  words       (L, 384) float32 word (token) embeddings of the level-0 sentences in temporal order
  gt_ends     {level: [end frame (exclusive), ...]} the true events' end frames per level
  subset      "training" / "validation" (YouCook2 subsets) or None
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class EventVideo:
    episode_index: int
    frames: np.ndarray
    words: np.ndarray
    gt_ends: dict[int, list[int]]
    subset: str | None
    label: str = ""
    meta: dict = field(default_factory=dict)

    @property
    def length(self) -> int:
        return len(self.frames)
