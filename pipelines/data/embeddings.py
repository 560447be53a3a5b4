"""Frozen-encoder embeddings of one LeRobot dataset's frames and sentences (stage `embeddings`):
the typed settings (`EmbeddingConfig`, conf/embeddings.yaml) and `embed_dataset`, which writes
frames.safetensors, text.safetensors, sentences.parquet and manifest.json (the stage's docstring
describes them).

Resumable: frame embeddings are written in chunks of episodes into a hidden partial folder; a
rerun with the same dataset and config keeps finished chunks; anything else starts clean.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import torch
from tqdm import tqdm

from models.core.atomic_io import atomic_file, partial_dir, replace_dir
from models.encoders import ImageEncoder, ImageEncoderConfig, TextEncoder, TextEncoderConfig
from pipelines.config import ConfigSection, StageConfig, portable_path
from pipelines.data.lerobot_writer import read_segments
from pipelines.data.v3_layout import V3Dataset

log = logging.getLogger(__name__)


class ImageEncoderSettings(ConfigSection):
    """models.encoders.ImageEncoderConfig's fields."""

    name: str
    weights: str | None
    input_size: int
    batch_size: int
    device: str


class TextEncoderSettings(ConfigSection):
    """models.encoders.TextEncoderConfig's fields."""

    name: str
    max_length: int
    batch_size: int
    device: str


class EmbeddingConfig(StageConfig):
    """conf/embeddings.yaml."""

    datasets: list[str]  # the datasets DVC embeds (dvc.yaml's foreach)
    camera: str | None
    chunk_episodes: int
    image_encoder: ImageEncoderSettings
    text_encoder: TextEncoderSettings


def dataset_fingerprint(root: Path) -> str:
    """Hash of the dataset's metadata and data files (changes whenever its content does)."""
    h = hashlib.sha256()
    for p in sorted((root / "meta").rglob("*")) + sorted((root / "data").rglob("*.parquet")):
        if p.is_file():
            h.update(p.relative_to(root).as_posix().encode())
            h.update(p.read_bytes())
    return h.hexdigest()


def _sentences(ds: V3Dataset) -> tuple[list[str], np.ndarray]:
    """Unique sentences (tasks first, then segment sentences) and each task_index's sentence id."""
    tasks = ds.tasks().sort_values("task_index")
    sentences = list(dict.fromkeys(tasks["task"].astype(str)))
    seg = read_segments(ds.root)
    if seg is not None and "sentence" in seg:
        sentences = list(dict.fromkeys(sentences + seg["sentence"].astype(str).tolist()))
    ids = {s: i for i, s in enumerate(sentences)}
    return sentences, np.asarray([ids[str(t)] for t in tasks["task"]], dtype=np.int64)


def _open_partial(out: Path, job: dict[str, Any]) -> Path:
    """The partial folder of `out`, kept only when an earlier run made it with the same `job`."""
    partial = partial_dir(out)
    job_file = partial / "job.json"
    if partial.exists() and (not job_file.exists() or json.loads(job_file.read_text()) != job):
        log.info("discarding a partial embedding run made with other inputs: %s", partial)
        shutil.rmtree(partial)
    (partial / "chunks").mkdir(parents=True, exist_ok=True)
    job_file.write_text(json.dumps(job, indent=2))
    return partial


def _embed_chunk(ds: V3Dataset, camera: str, img_enc: ImageEncoder, chunk, path: Path, bar) -> None:
    """Pooled frame embeddings (float16) of one chunk of episodes, saved to `path` atomically."""
    from safetensors.numpy import save_file

    pooled, ep_idx, fr_idx = [], [], []
    for e, length in zip(chunk["episode_index"], chunk["length"], strict=True):
        frames = np.stack(list(ds.episode_frames(camera, int(e))))  # (T, H, W, 3)
        if len(frames) != length:
            raise ValueError(f"{ds.root}: episode {e}: decoded {len(frames)} frames, metadata says {length}")
        pooled.append(img_enc.encode(frames)["pooled"].numpy().astype(np.float16))
        ep_idx.append(np.full(length, e, np.int64))
        fr_idx.append(np.arange(length, dtype=np.int64))
        bar.update(int(length))
    with atomic_file(path) as tmp:
        save_file(
            {
                "pooled": np.concatenate(pooled),
                "episode_index": np.concatenate(ep_idx),
                "frame_index": np.concatenate(fr_idx),
            },
            str(tmp),
        )


def _embed_frames(
    ds: V3Dataset, camera: str, img_enc: ImageEncoder, chunk_episodes: int, partial: Path, item: str
) -> dict[str, np.ndarray]:
    """Every frame's pooled embedding with its episode, frame and global index, chunk by chunk
    (finished chunks of an interrupted run are kept)."""
    from safetensors.numpy import load_file

    episodes = ds.episodes.sort_values("episode_index")
    chunks = [episodes.iloc[i : i + chunk_episodes] for i in range(0, len(episodes), chunk_episodes)]
    bar = tqdm(total=int(episodes["length"].sum()), desc=f"embed {item} frames", unit="frame")
    for c, chunk in enumerate(chunks):
        path = partial / "chunks" / f"frames_{c:05d}.safetensors"
        if path.exists():
            bar.update(int(chunk["length"].sum()))
            continue
        _embed_chunk(ds, camera, img_enc, chunk, path, bar)
    bar.close()
    parts = [load_file(str(partial / "chunks" / f"frames_{c:05d}.safetensors")) for c in range(len(chunks))]
    frames = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    starts = episodes.set_index("episode_index")["dataset_from_index"]
    frames["index"] = starts.loc[frames["episode_index"]].to_numpy().astype(np.int64) + frames["frame_index"]
    return frames


def _write_final(
    final: Path, frames: dict[str, np.ndarray], text: dict, task_sentence: np.ndarray, sentences: list[str]
) -> None:
    from safetensors.numpy import save_file

    shutil.rmtree(final, ignore_errors=True)
    final.mkdir()
    save_file(frames, str(final / "frames.safetensors"))
    save_file(
        {
            "pooled": text["pooled"].numpy(),
            "tokens": text["tokens"].numpy().astype(np.float16),
            "mask": text["mask"].numpy(),
            "task_sentence": task_sentence,
        },
        str(final / "text.safetensors"),
    )
    pd.DataFrame({"sentence_id": np.arange(len(sentences)), "sentence": sentences}).to_parquet(
        final / "sentences.parquet", index=False
    )


def embed_dataset(cfg: EmbeddingConfig, root: str | Path, output: str | Path, item: str) -> dict[str, Any]:
    """Embed the dataset at `root` into the folder `output` (atomically; resuming an interrupted run
    of the same job); returns a summary with its timings."""
    root, out = Path(root), Path(output)
    ds = V3Dataset(root)
    camera = cfg.camera or (ds.video_keys[0] if ds.video_keys else None)
    if camera is None:
        raise ValueError(f"{root}: no video feature to embed")
    torch.set_num_threads(max(1, len(os.sched_getaffinity(0))))
    torch.manual_seed(0)
    img_enc = ImageEncoder(ImageEncoderConfig(**cfg.image_encoder.model_dump()))
    txt_enc = TextEncoder(TextEncoderConfig(**cfg.text_encoder.model_dump()))
    fingerprint = dataset_fingerprint(root)
    job = {
        "dataset": str(root),
        "fingerprint": fingerprint,
        "camera": camera,
        "image_encoder": cfg.image_encoder.model_dump(),
        "text_encoder": cfg.text_encoder.model_dump(),
        "chunk_episodes": cfg.chunk_episodes,
    }
    partial = _open_partial(out, job)
    t0 = time.time()
    frames = _embed_frames(ds, camera, img_enc, cfg.chunk_episodes, partial, item)
    sentences, task_sentence = _sentences(ds)
    log.info("embedding %d sentences with %s", len(sentences), txt_enc.card.name)
    final = partial / "final"
    _write_final(final, frames, txt_enc.encode(sentences), task_sentence, sentences)
    summary = {"frames": int(len(frames["pooled"])), "sentences": len(sentences)}
    timings = {
        "seconds": round(time.time() - t0, 1),
        "frames_per_s": round(len(frames["pooled"]) / max(time.time() - t0, 1e-9), 1),
    }
    manifest = {
        "dataset": portable_path(root),
        "dataset_fingerprint": fingerprint,
        "camera": camera,
        "image_encoder": vars(img_enc.card),
        "text_encoder": vars(txt_enc.card),
        "frame_dtype": "float16",
        "summary": summary,
    }
    (final / "manifest.json").write_text(json.dumps(manifest, indent=2))
    replace_dir(final, out)
    shutil.rmtree(partial, ignore_errors=True)
    log.info("embeddings %s: %s %s", item, summary, timings)
    return {**summary, "timings": timings}
