"""`EventVideo`: one video as an event-learning sample (what SHERLock, the segmentation baselines
and Video2Skill train and are scored on); `pipelines.data.event_data` builds them from a dataset.

  frames      (T, D) float32 frame embeddings, in frame order
  words       (L, 384) float32 word (token) embeddings of the level-0 sentences in temporal order
  gt_ends     {level: [end frame (exclusive), ...]} the true events' end frames per level
  subset      "training" / "validation" (YouCook2 subsets) or None
  sentence_lengths  how many of `words` each commentary sentence has, in order (sums to len(words));
              empty: the words are read as one sentence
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
    sentence_lengths: tuple[int, ...] = ()

    @property
    def length(self) -> int:
        return len(self.frames)

    def sentence_ids(self) -> np.ndarray:
        """(L,) the sentence index of every word (0 .. n_sentences - 1), in order."""
        lengths = self.sentence_lengths or (len(self.words),)
        if sum(lengths) != len(self.words) or min(lengths) < 1:
            raise ValueError(
                f"episode {self.episode_index}: sentence lengths {list(lengths)} do not cut its "
                f"{len(self.words)} words into non-empty sentences"
            )
        return np.repeat(np.arange(len(lengths)), lengths)

    @property
    def n_sentences(self) -> int:
        return len(self.sentence_lengths) or 1
