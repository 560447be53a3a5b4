"""Training and checkpoints for Video2Skill: backbone pretraining, adapter distillation.

    backbone, hist = pretrain_backbone(cfg, train_videos, val_videos, space, epochs=8, ...)
    model = CyclicHomomorphism(backbone, AdapterConfig(state_dim=39, action_dim=4))
    hist = train_adapters(model, states, actions, epochs=10, seed=0, on_epoch=callback)
    save_cyclic(model, path, extra={"normaliser": ...}); model, meta = load_cyclic(path)
Checkpoints are self-contained: safetensors weights (the frozen backbone included) and a JSON file
next to them (configs, normalisation statistics, history); loading never unpickles code.
"""

from __future__ import annotations

import json
import logging
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch

from models.core.checkpoint_io import save_tensor_file
from models.core.train_engine import TrainConfig, fit
from models.sherlock.training import FrameSpace, make_batch
from models.video2skill.model import AdapterConfig, Backbone, BackboneConfig, CyclicHomomorphism

log = logging.getLogger(__name__)
FORMAT = "efm.video2skill/1"


def pretrain_backbone(
    cfg: BackboneConfig,
    train,
    val,
    space: FrameSpace,
    epochs: int,
    batch_size: int,
    lr: float,
    seed: int,
    desc: str = "backbone",
    curves=None,
    patience: int | None = None,
) -> tuple[Backbone, dict]:
    """L_pretrain on human videos (EventVideos); returns the best-by-validation-loss backbone, frozen,
    after at most `epochs` (fewer when the validation loss has not improved for `patience` epochs).
    `curves` (a models.core.train_curves.CurveLog): per-epoch train_loss / val_loss as DVC plot files."""
    torch.manual_seed(seed)
    model = Backbone(cfg)
    val_batch: dict = {}

    def train_epoch(epoch, net, opt, engine):
        order = np.random.default_rng([seed, epoch]).permutation(len(train))
        losses = []
        for b in range(0, len(order), batch_size):
            videos = [train[i] for i in order[b : b + batch_size]]  # the global batch, on every process
            part = engine.part(len(videos))
            loss, _ = net(engine.to_device(make_batch(videos[part.slice], space)))
            losses.append(engine.step(loss, opt, part, model.parameters(), clip=1.0))
        return {"train_loss": float(np.mean(losses))}

    def validate(model, engine):
        if not val_batch:
            val_batch.update(engine.to_device(make_batch(val, space)))
        with torch.no_grad(), engine.autocast():
            val_loss, terms = model(val_batch)
        log.info("%s: val %.4f %s", desc, float(val_loss), terms)
        return {"val_loss": float(val_loss)}

    result = fit(
        model,
        torch.optim.Adam(model.parameters(), lr=lr),
        TrainConfig(epochs, monitor="val_loss", patience=patience, desc=desc, curves=curves),
        train_epoch,
        validate,
    )  # best kept in memory
    history = {k: [h[k] for h in result.history] for k in ("train_loss", "val_loss")}
    history["best_epoch"] = result.best_epoch
    return model.cpu().freeze(), history


def train_adapters(
    model: CyclicHomomorphism,
    states: np.ndarray,
    actions: np.ndarray,
    epochs: int,
    seed: int,
    batch_size: int = 32,
    lr: float = 1e-3,
    on_epoch=None,
    desc: str = "adapters",
    curves=None,
    validate=None,
    on_update=None,
    prefixes: bool = False,
    passes: int = 1,
) -> list[float]:
    """L_distil on normalised windows states (N, T, ds), actions (N, T-1, da), the backbone frozen.
    `on_epoch(epoch, model)` runs after each epoch (1-based); `curves` (a CurveLog) gets the
    per-epoch train_loss. `validate(model) -> float` (lower is better) runs after each epoch and the
    model ends with its best validation epoch's weights; `on_update(n, model)` runs after the n-th
    optimiser update. `prefixes`: each batch is cut to a random prefix of 1..T-1 actions (seeded), so
    the model learns to predict from the actions so far (the causal variant). An epoch is `passes`
    passes over the windows (small robot-data sizes: enough updates between validations). Returns the
    training loss per epoch."""
    torch.manual_seed(seed)
    g = np.random.default_rng(seed)
    S, A = torch.from_numpy(np.asarray(states, np.float32)), torch.from_numpy(np.asarray(actions, np.float32))
    updates = [0]

    def train_epoch(epoch, net, opt, engine):
        losses = []
        n_batches = max(1, int(np.ceil(len(S) / batch_size)))
        batches = [b for _ in range(passes) for b in np.array_split(g.permutation(len(S)), n_batches)]
        for idx in batches:
            part = engine.part(len(idx))  # idx: the global batch; this process trains on its slice
            i = idx[part.slice]
            h = int(g.integers(1, A.shape[1] + 1)) if prefixes else A.shape[1]  # actions kept
            loss, _ = net(engine.to_device({"states": S[i, : h + 1], "actions": A[i, :h]}))
            losses.append(engine.step(loss, opt, part, list(model.adapter_parameters()), clip=1.0))
            updates[0] += 1
            if on_update is not None:
                on_update(updates[0], model)
        return {"train_loss": float(np.mean(losses))}

    result = fit(
        model,
        torch.optim.Adam(model.param_groups(lr)),
        TrainConfig(epochs, monitor="val" if validate else None, desc=desc, curves=curves),
        train_epoch,
        (lambda m, _engine: {"val": float(validate(m))}) if validate else None,
        on_epoch=on_epoch if on_epoch is not None else lambda *_: None,
    )
    model.cpu()
    return [h["train_loss"] for h in result.history]


def _write(tensors: dict[str, torch.Tensor], path: Path, meta: dict) -> None:
    save_tensor_file(path, tensors, {"format": FORMAT, **meta})


def save_backbone(model: Backbone, space: FrameSpace, path: str | Path, extra: dict | None = None) -> None:
    """Weights + the frame space (PCA, standardisation) in one safetensors file; config in JSON."""
    fs = {
        f"frame_space.{k}": torch.from_numpy(np.asarray(getattr(space, k), np.float32))
        for k in ("mean", "components", "std", "word_mean", "word_std")
    }
    _write({**model.state_dict(), **fs}, Path(path), {"backbone": asdict(model.cfg), **(extra or {})})


def load_backbone(path: str | Path) -> tuple[Backbone, FrameSpace, dict]:
    from safetensors.torch import load_file

    path = Path(path)
    meta = json.loads(path.with_suffix(".json").read_text())
    tensors = load_file(str(path))
    space = FrameSpace.__new__(FrameSpace)  # the arrays only; no refit
    for k in ("mean", "components", "std", "word_mean", "word_std"):
        setattr(space, k, tensors.pop(f"frame_space.{k}").numpy().astype(np.float64))
    model = Backbone(BackboneConfig(**meta["backbone"]))
    model.load_state_dict(tensors)
    return model.freeze(), space, meta


def save_cyclic(model: CyclicHomomorphism, path: str | Path, extra: dict | None = None) -> None:
    """The whole model (frozen backbone + adapters) with both configs; `extra` (JSON-able) adds
    e.g. the state/action normalisation and the window length."""
    bb = model.backbone
    dims = {"frame_dim": model.f_s[-1].out_features, "word_dim": model.f_a[-1].out_features}
    _write(
        model.state_dict(),
        Path(path),
        {
            "backbone": asdict(bb.cfg) if bb is not None else None,
            **dims,
            "adapters": asdict(model.cfg),
            **(extra or {}),
        },
    )


def load_cyclic(path: str | Path) -> tuple[CyclicHomomorphism, dict]:
    from safetensors.torch import load_file

    path = Path(path)
    meta = json.loads(path.with_suffix(".json").read_text())
    if meta.get("format") != FORMAT:
        raise ValueError(f"{path}: not a {FORMAT} checkpoint (format {meta.get('format')!r})")
    bb = Backbone(BackboneConfig(**meta["backbone"])) if meta["backbone"] is not None else None
    model = CyclicHomomorphism(
        bb, AdapterConfig(**meta["adapters"]), meta.get("frame_dim", 64), meta.get("word_dim", 384)
    )
    model.load_state_dict(load_file(str(path)))
    return model.eval(), meta
