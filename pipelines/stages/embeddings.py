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
    efm stage embeddings --item procedural      # what dvc repro runs (one stage per dataset)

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
import torch
from tqdm import tqdm

from models.atomic_io import atomic_file, partial_dir, replace_dir
from models.encoders import ImageEncoder, ImageEncoderConfig, TextEncoder, TextEncoderConfig
from pipelines.config import Outputs, as_outputs, portable_path, stage_output
from pipelines.data.lerobot_writer import read_segments
from pipelines.data.v3_layout import V3Dataset

log = logging.getLogger(__name__)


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


def run(
    cfg: dict[str, Any],
    outputs: Outputs | str | Path,
    item: str | None = None,
    dataset_root: str | Path | None = None,
) -> dict[str, Any]:
    """Embed dataset `item` (a name in conf/paths.yaml, or the dataset at `dataset_root`) into
    the folder `output`; returns a summary."""
    outputs = as_outputs(outputs)
    output = outputs.main
    from safetensors.numpy import load_file, save_file

    if item is None and dataset_root is None:
        raise ValueError(
            "embeddings: name the dataset to embed (--item), one of " + ", ".join(cfg["datasets"])
        )
    root = Path(dataset_root) if dataset_root is not None else stage_output(item)
    item = item or root.name
    out = Path(output)
    ds = V3Dataset(root)
    camera = cfg.get("camera") or (ds.video_keys[0] if ds.video_keys else None)
    if camera is None:
        raise ValueError(f"{root}: no video feature to embed")
    torch.set_num_threads(max(1, len(os.sched_getaffinity(0))))
    torch.manual_seed(0)
    img_enc = ImageEncoder(ImageEncoderConfig(**cfg["image_encoder"]))
    txt_enc = TextEncoder(TextEncoderConfig(**cfg["text_encoder"]))
    fingerprint = dataset_fingerprint(root)
    job = {
        "dataset": str(root),
        "fingerprint": fingerprint,
        "camera": camera,
        "image_encoder": cfg["image_encoder"],
        "text_encoder": cfg["text_encoder"],
        "chunk_episodes": cfg["chunk_episodes"],
    }
    partial = partial_dir(out)
    job_file = partial / "job.json"
    if partial.exists() and (not job_file.exists() or json.loads(job_file.read_text()) != job):
        log.info("discarding a partial embedding run made with other inputs: %s", partial)
        shutil.rmtree(partial)
    (partial / "chunks").mkdir(parents=True, exist_ok=True)
    job_file.write_text(json.dumps(job, indent=2))

    t0 = time.time()
    episodes = ds.episodes.sort_values("episode_index")
    chunks = [
        episodes.iloc[i : i + cfg["chunk_episodes"]] for i in range(0, len(episodes), cfg["chunk_episodes"])
    ]
    bar = tqdm(total=int(episodes["length"].sum()), desc=f"embed {item} frames", unit="frame")
    for c, chunk in enumerate(chunks):
        path = partial / "chunks" / f"frames_{c:05d}.safetensors"
        n_chunk = int(chunk["length"].sum())
        if path.exists():
            bar.update(n_chunk)
            continue
        pooled, ep_idx, fr_idx = [], [], []
        for e, length in zip(chunk["episode_index"], chunk["length"], strict=True):
            frames = np.stack(list(ds.episode_frames(camera, int(e))))  # (T, H, W, 3)
            if len(frames) != length:
                raise ValueError(f"{root}: episode {e}: decoded {len(frames)} frames, metadata says {length}")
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
    bar.close()
    parts = [load_file(str(partial / "chunks" / f"frames_{c:05d}.safetensors")) for c in range(len(chunks))]
    frames = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    starts = episodes.set_index("episode_index")["dataset_from_index"]
    frames["index"] = starts.loc[frames["episode_index"]].to_numpy().astype(np.int64) + frames["frame_index"]

    sentences, task_sentence = _sentences(ds)
    log.info("embedding %d sentences with %s", len(sentences), txt_enc.card.name)
    text = txt_enc.encode(sentences)
    final = partial / "final"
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
    import pandas as pd

    pd.DataFrame({"sentence_id": np.arange(len(sentences)), "sentence": sentences}).to_parquet(
        final / "sentences.parquet", index=False
    )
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
