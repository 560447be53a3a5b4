"""DVC stage `embeddings`: frozen-encoder embeddings of a dataset's frames and sentences.

Needs: a LeRobot dataset (conf/paths.yaml) and conf/embeddings.yaml. Writes
`datasets/embeddings/<name>/`:
    frames.safetensors   pooled (N, D) float16 frame embeddings in global frame order, plus
                         index / episode_index / frame_index (N,) int64 keys
    text.safetensors     pooled (S, 384) float32 sentence embeddings, tokens (S, L, 384) float16
                         per-token (word) embeddings, mask (S, L) bool, task_sentence (T,) int64
                         (the sentence id of each LeRobot task_index)
    sentences.parquet    sentence_id, sentence (every task string and segment sentence)
    manifest.json        encoders (name, weights sha256, preprocessing), dataset fingerprint, counts
    efm stage embeddings --item human_corpus    # what dvc repro runs (one stage per dataset)

Resumable: frame embeddings are written in chunks of episodes into a hidden partial folder; a
rerun with the same dataset and config keeps finished chunks; anything else starts clean. The
embedding itself is `pipelines.data.embeddings.embed_dataset`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pipelines.config import Outputs, UserError, as_outputs, stage_output
from pipelines.data.embeddings import EmbeddingConfig, embed_dataset


class Config(EmbeddingConfig):
    """conf/embeddings.yaml."""


def run(
    cfg: Config,
    outputs: Outputs | str | Path,
    item: str | None = None,
    dataset_root: str | Path | None = None,
) -> dict[str, Any]:
    """Embed dataset `item` (a name in conf/paths.yaml, or the dataset at `dataset_root`) into
    the folder `outputs.main`; returns a summary."""
    if item is None and dataset_root is None:
        raise UserError("embeddings: name the dataset to embed (--item), one of " + ", ".join(cfg.datasets))
    root = Path(dataset_root) if dataset_root is not None else stage_output(item)
    return embed_dataset(cfg, root, as_outputs(outputs).main, item or root.name)
