"""Videos as event-learning samples: frame embeddings, commentary word embeddings, true events.

`load_event_videos(dataset_root, embeddings_dir)` joins a LeRobot dataset (episodes, per-episode
metadata, segment table) with its embedding stage output into `EventVideo`s:
  frames      (T, D) float32 frame embeddings, in frame order
  words       (L, 384) float32 word (token) embeddings of the episode's level-0 sentences in
              temporal order, padding tokens dropped, capped at `max_words`
  gt_ends     {level: [end frame (exclusive), ...]} the true events' end frames per level,
              sorted and unique (a segment starts where the previous ends, as TW-IoU assumes)
  subset      "training" / "validation" (YouCook2 subsets) or None
  meta        the episode's metadata row, plus n_sentences (the commentary sentences read into words)
  sentence_lengths  the words of each sentence (those the `max_words` cap keeps), in order
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from models.sherlock.event_video import EventVideo
from pipelines.data.lerobot_writer import read_efm_episodes, read_segments


def load_event_videos(
    dataset_root: str | Path, embeddings_dir: str | Path, max_words: int = 96, frame_key: str | None = None
) -> list[EventVideo]:
    """Every episode of the dataset as an EventVideo (frame_key: a numeric dataset feature to use
    as frame embedding instead of the image encoder's, e.g. chess `observation.board_planes`)."""
    import pandas as pd
    from safetensors.numpy import load_file

    root, emb = Path(dataset_root), Path(embeddings_dir)
    frames_st = load_file(str(emb / "frames.safetensors"))
    text = load_file(str(emb / "text.safetensors"))
    sentences = pd.read_parquet(emb / "sentences.parquet")["sentence"].tolist()
    sid = {s: i for i, s in enumerate(sentences)}
    if frame_key is not None:
        from pipelines.data.v3_layout import V3Dataset

        ds = V3Dataset(root)
        pooled = ds.column(frame_key).astype(np.float32)
        ep_of = ds.data["episode_index"].to_numpy()
        fr_of = ds.data["frame_index"].to_numpy()
    else:
        pooled = frames_st["pooled"].astype(np.float32)
        ep_of, fr_of = frames_st["episode_index"], frames_st["frame_index"]
    order = np.lexsort((fr_of, ep_of))
    pooled, ep_sorted = pooled[order], ep_of[order]
    starts = np.searchsorted(ep_sorted, np.arange(ep_sorted.max() + 2))
    meta = read_efm_episodes(root)
    meta = meta.set_index("episode_index") if meta is not None else None
    seg = read_segments(root)
    videos = []
    for e in range(ep_sorted.max() + 1):
        fr = pooled[starts[e] : starts[e + 1]]
        T = len(fr)
        s = seg[seg["episode_index"] == e] if seg is not None else None
        gt: dict[int, list[int]] = {}
        words = []
        if s is not None and len(s):
            for level, rows in s.groupby("level"):
                ends = sorted({int(min(max(v, 1), T)) for v in rows["end_frame"]})
                gt[int(level)] = ends
            top = s[s["level"] == s["level"].min()].sort_values("start_s")
            for sentence in top["sentence"]:
                i = sid[str(sentence)]
                words.append(text["tokens"][i][text["mask"][i]].astype(np.float32))
        w = (
            np.concatenate(words)[:max_words]
            if words
            else np.zeros((1, text["tokens"].shape[-1]), np.float32)
        )
        kept = np.minimum(np.cumsum([len(x) for x in words]), len(w)) if words else np.zeros(0, int)
        sentence_lengths = tuple(int(n) for n in np.diff(np.concatenate([[0], kept])) if n > 0)
        row = meta.loc[e].to_dict() if meta is not None and e in meta.index else {}
        row["n_sentences"] = len(words)  # commentary sentences (top level), in temporal order
        label = str(row.get("recipe_type", row.get("family", row.get("task", ""))))
        videos.append(
            EventVideo(
                e,
                fr,
                w,
                gt,
                row.get("subset"),
                label,
                {k: v for k, v in row.items() if isinstance(v, str | int | float)},
                sentence_lengths,
            )
        )
    return videos


def split_videos(videos: list[EventVideo], seed: int, val_fraction: float = 0.15):
    """(train, val, test): YouCook2's "validation" subset is the test split; a seeded share of
    the training subset is held out for model selection (no tuning on the test split). Without
    subsets, a seeded 20% is the test split."""
    rng = np.random.default_rng(seed)
    if any(v.subset for v in videos):
        test = [v for v in videos if v.subset == "validation"]
        pool = [v for v in videos if v.subset != "validation"]
    else:
        perm = rng.permutation(len(videos))
        n_test = max(1, int(round(0.2 * len(videos))))
        test = [videos[i] for i in sorted(perm[:n_test])]
        pool = [videos[i] for i in sorted(perm[n_test:])]
    perm = rng.permutation(len(pool))
    n_val = max(1, int(round(val_fraction * len(pool))))
    val = [pool[i] for i in sorted(perm[:n_val])]
    train = [pool[i] for i in sorted(perm[n_val:])]
    return train, val, test


def manifest_of(embeddings_dir: str | Path) -> dict:
    return json.loads((Path(embeddings_dir) / "manifest.json").read_text())
