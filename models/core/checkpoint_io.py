"""Self-contained checkpoints: a folder with `weights.safetensors` and `meta.json`, written aside
and renamed into place, loaded without unpickling code. Optimiser state for resuming goes in
`optimizer.pt`, read back with `torch.load(weights_only=True)`."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import torch

from models.core.atomic_io import atomic_file, building, write_atomic


def save_checkpoint(
    folder: str | Path, tensors: dict[str, torch.Tensor], meta: dict[str, Any], optimizer: dict | None = None
) -> Path:
    """Write the checkpoint folder atomically (a reader sees the old one or the new one, whole)."""
    from safetensors.torch import save_file

    folder = Path(folder)
    with building(folder) as tmp:
        save_file(_cpu(tensors), str(tmp / "weights.safetensors"))
        (tmp / "meta.json").write_text(json.dumps(meta, indent=2, sort_keys=True))
        if optimizer is not None:
            torch.save(optimizer, tmp / "optimizer.pt")
    return folder


def _cpu(tensors: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    return {k: v.detach().contiguous().cpu() for k, v in tensors.items()}


def save_tensor_file(path: str | Path, tensors: dict[str, torch.Tensor], meta: dict[str, Any]) -> None:
    """One safetensors file (written aside, then renamed) and `meta` as JSON beside it (`.json`)."""
    from safetensors.torch import save_file

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_file(path) as tmp:
        save_file(_cpu(tensors), str(tmp))
    write_atomic(path.with_suffix(".json"), json.dumps(meta, indent=2))


def load_checkpoint(
    folder: str | Path, with_optimizer: bool = False
) -> tuple[dict[str, torch.Tensor], dict, dict | None]:
    """(tensors, meta, optimizer state or None). Raises FileNotFoundError naming what is missing."""
    from safetensors.torch import load_file

    folder = Path(folder)
    for name in ("weights.safetensors", "meta.json"):
        if not (folder / name).exists():
            raise FileNotFoundError(f"{folder}: not a checkpoint (no {name})")
    tensors = load_file(str(folder / "weights.safetensors"))
    meta = json.loads((folder / "meta.json").read_text())
    opt = None
    if with_optimizer and (folder / "optimizer.pt").exists():
        opt = torch.load(folder / "optimizer.pt", map_location="cpu", weights_only=True)
    return tensors, meta, opt


def prefixed(prefix: str, state: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    return {f"{prefix}.{k}": v for k, v in state.items()}


def unprefixed(prefix: str, tensors: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    p = prefix + "."
    return {k[len(p) :]: v for k, v in tensors.items() if k.startswith(p)}
