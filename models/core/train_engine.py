"""Data-parallel training through Hugging Face `accelerate`, shared by every training loop.

    engine = TrainEngine()                     # the launcher's world (1 process when not launched)
    model, opt = engine.prepare(model, opt)    # DDP when world > 1; the device; bf16 autocast on CUDA
    part = engine.part(len(global_idx))        # this process's share of a global batch
    loss, _ = model(engine.to_device(batch_of(global_idx[part.slice])))
    global_loss = engine.step(loss, opt, part, clip=1.0)   # backward, all-reduce, clip, step
    if engine.is_main: save(...)               # only the main process writes

Promises:
- Every process draws the same *global* batch (the loops seed their samplers identically on every
  rank) and takes a contiguous slice of it; the slice's loss is weighted by its share so that the
  all-reduced gradient equals the gradient of the global batch's mean loss. One process and N
  processes with the same global batch therefore follow the same loss curve (float tolerance),
  provided the loss is a mean over samples and the model has no per-batch randomness (dropout
  draws its masks per process, so with dropout > 0 the curves agree in distribution only).
- The effective batch size is the configured (global) batch whatever the world size, so the
  learning rate needs no scaling when the process count changes (to use more processes for a
  bigger batch, raise the configured batch and learning rate together).
- One process without a launcher is the plain loop: the same arithmetic as `loss.backward();
  clip; opt.step()`.
- Trained models come back on the CPU (callers evaluate and save there); per-epoch callbacks get
  a CPU view of the model (`on_cpu`).
- Mixed precision: bf16 autocast when a CUDA device supports it (EFM_MIXED_PRECISION=no|bf16|fp16
  overrides); fp32 on the CPU.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from contextlib import nullcontext
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import torch

from models.core.train_curves import CurveLog


@dataclass(frozen=True)
class Part:
    """This process's contiguous share [start, stop) of a global batch of `n` samples."""

    start: int
    stop: int
    n: int
    world: int

    @property
    def slice(self) -> slice:
        """The samples this process computes. An empty share (a global batch smaller than the world)
        computes sample 0 with weight 0, so that every process joins the gradient all-reduce."""
        return slice(self.start, self.stop) if self.stop > self.start else slice(0, 1)

    @property
    def size(self) -> int:
        return self.stop - self.start

    @property
    def weight(self) -> float:
        """Scales the local mean loss so that DDP's gradient average is the global mean's gradient."""
        return self.size * self.world / self.n


def _mixed_precision() -> str:
    want = os.environ.get("EFM_MIXED_PRECISION", "auto")
    if want != "auto":
        return want
    return "bf16" if torch.cuda.is_available() and torch.cuda.is_bf16_supported() else "no"


def launched() -> bool:
    """True under `accelerate launch` / torchrun with more than one process."""
    return int(os.environ.get("WORLD_SIZE", "1")) > 1


def is_main_process() -> bool:
    """The process that writes outputs (rank 0, or the only process); no Accelerator is created."""
    return int(os.environ.get("RANK", "0")) == 0


@lru_cache(maxsize=1)
def _accelerator():
    from accelerate import Accelerator
    from accelerate.utils import DistributedDataParallelKwargs

    # find_unused_parameters: the ablations leave whole decoders out of the loss
    ddp = DistributedDataParallelKwargs(find_unused_parameters=True)
    return Accelerator(
        mixed_precision=_mixed_precision(), kwargs_handlers=[ddp], cpu=not torch.cuda.is_available()
    )


class TrainEngine:
    """See the module docstring. Cheap to create: all engines of a process share one Accelerator."""

    def __init__(self):
        self.acc = _accelerator()
        self.world = self.acc.num_processes
        self.rank = self.acc.process_index
        self.device = self.acc.device
        self.is_main = self.acc.is_main_process
        self._models: list[torch.nn.Module] = []

    def prepare(self, model: torch.nn.Module, optimizer: torch.optim.Optimizer | None = None):
        """The model on the device (wrapped for data parallelism when world > 1) and the optimizer."""
        self._models.append(model)
        if optimizer is None:
            return self.acc.prepare(model)
        return self.acc.prepare(model, optimizer)

    def agree(self, value: Any, what: str) -> Any:
        """`value` (e.g. the epoch a run resumes from), checked equal on every process: ranks that
        read different checkpoints (a folder not shared between nodes) would otherwise hang."""
        if self.world == 1:
            return value
        from accelerate.utils import gather_object

        values = gather_object([value])
        if any(v != values[0] for v in values):
            raise RuntimeError(f"processes disagree on {what}: {values} (is the checkpoint folder shared?)")
        return value

    def part(self, n: int) -> Part:
        """Contiguous split of n samples over the processes (the first n % world get one more)."""
        if n < 1:
            raise ValueError("an empty global batch")
        base, extra = divmod(n, self.world)
        start = self.rank * base + min(self.rank, extra)
        return Part(start, start + base + (1 if self.rank < extra else 0), n, self.world)

    def to_device(self, batch: Any) -> Any:
        if isinstance(batch, torch.Tensor):
            return batch.to(self.device, non_blocking=True)
        if isinstance(batch, dict):
            return {k: self.to_device(v) for k, v in batch.items()}
        if isinstance(batch, (list, tuple)):
            return type(batch)(self.to_device(v) for v in batch)
        return batch

    def autocast(self):
        """Autocast for forward passes outside the prepared model (evaluation, frozen encoders)."""
        return self.acc.autocast() if self.acc.mixed_precision != "no" else nullcontext()

    def step(
        self,
        loss: torch.Tensor,
        optimizer: torch.optim.Optimizer,
        part: Part | None = None,
        params=None,
        clip: float | None = None,
    ) -> float:
        """Backward (weighted by the part's share), gradient all-reduce, optional clipping, step,
        zero_grad; returns the global batch's mean loss."""
        w = 1.0 if part is None or self.world == 1 else part.weight
        self.acc.backward(loss * w if w != 1.0 else loss)  # DDP averages: sum_r n_r grad L_r / n
        if clip is not None:
            self.acc.clip_grad_norm_(params, clip)
        optimizer.step()
        optimizer.zero_grad(set_to_none=True)
        return self.mean(loss.detach(), part)

    def mean(self, value: torch.Tensor | float, part: Part | None = None) -> float:
        """The sample-weighted mean over processes of a per-process mean."""
        if self.world == 1:
            return float(value)
        n_local = part.size if part is not None else 1
        t = torch.tensor([float(value) * n_local, float(n_local)], device=self.device, dtype=torch.float64)
        t = self.acc.reduce(t, "sum")
        return float(t[0] / t[1])

    def wait(self) -> None:
        self.acc.wait_for_everyone()

    def on_cpu(self, model: torch.nn.Module) -> torch.nn.Module:
        """The model itself when training on the CPU, else a CPU copy (for callers' CPU-side
        evaluation during training; the trained model stays where it is)."""
        if self.device.type == "cpu":
            return model
        import copy

        return copy.deepcopy(model).cpu()

    def release(self) -> None:
        """Drops the Accelerator's references to this run's model and optimizer (a process may train
        many small models one after another), and the autocast wrapper `prepare` put on the model."""
        for m in self._models:
            self.acc.unwrap_model(m, keep_fp32_wrapper=False)
        self._models.clear()
        self.acc.free_memory()


# ---- the one epoch loop ------------------------------------------------------------------------


@dataclass
class TrainConfig:
    """How `fit` runs a model's epochs (the model, optimiser and batching stay with the caller)."""

    epochs: int  # epochs in total; a resumed run continues up to this number
    monitor: str | None = None  # the validation metric kept lowest ("val_loss"); None: no validation
    patience: int | None = None  # early stopping: stop after this many epochs without a lower `monitor`
    ckpt_dir: str | Path | None = (
        None  # <ckpt_dir>/last (resume) and <ckpt_dir>/best; None: best kept in memory
    )
    keep_best: bool = True  # in memory: load the best epoch's weights back at the end
    desc: str = "train"  # progress-bar label
    progress: bool = True  # one bar over the epochs (off for loops with many cheap "epochs")
    curves: CurveLog | None = (
        None  # per-epoch metrics as DVC plot files (models.core.train_curves); None: none
    )


@dataclass
class FitResult:
    history: list[
        dict[str, float]
    ]  # one row per epoch: {"epoch": k (1-based), **train, **validation, "seconds"}
    #                                      ("seconds" only for epochs run by this call: checkpoints do not keep it)
    best: float  # the lowest `monitor` value (inf without validation)
    best_epoch: int | None  # its epoch (1-based)
    start_epoch: int  # epochs already done when this call began (0 = a fresh run)
    stopped_early: bool


def _jsonable(obj: Any) -> Any:
    import json

    return json.loads(json.dumps(obj, sort_keys=True, default=str))


def fit(
    model: torch.nn.Module,
    optimizer: torch.optim.Optimizer,
    cfg: TrainConfig,
    train_epoch: Callable[[int, torch.nn.Module, torch.optim.Optimizer, TrainEngine], dict[str, float]],
    validate: Callable[[torch.nn.Module, TrainEngine], dict[str, float]] | None = None,
    run_key: dict | None = None,
    meta: dict | None = None,
    on_epoch: Callable[[int, torch.nn.Module], None] | None = None,
    engine: TrainEngine | None = None,
) -> FitResult:
    """Run `cfg.epochs` epochs of `train_epoch(epoch, net, opt, engine) -> train metrics` (epoch is
    0-based; it draws its own seeded order from (seed, epoch), so a resumed run sees the same batches),
    then `validate(model, engine) -> metrics` and `on_epoch(epoch (1-based), model on the CPU)`.

    Checkpoints (`cfg.ckpt_dir`): after every epoch the main process writes `last/` (weights, meta,
    optimiser and torch RNG state) and, when `monitor` improved, `best/` (checkpoint_io format; meta =
    `meta` + run_key, epoch, history, best_epoch, best_<monitor>). A call whose `run_key` (the model,
    data and optimiser settings: never the epoch budget) matches `last/` resumes from it, so a
    finished run can be extended by raising `epochs`. Without `ckpt_dir` the best epoch's weights
    are kept in memory and loaded back at the end (`keep_best`).

    Curves (`cfg.curves`): the main process writes every epoch's metrics (all but `epoch` and the
    wall-clock `seconds`) to the CurveLog's TSV files, rewritten from the resumed history first."""
    import copy
    import time

    from models.core.checkpoint_io import load_checkpoint, save_checkpoint

    ckpt_dir = Path(cfg.ckpt_dir) if cfg.ckpt_dir is not None else None
    key = _jsonable(run_key or {})
    history: list[dict[str, float]] = []
    if ckpt_dir is not None and (ckpt_dir / "last" / "meta.json").exists():
        tensors, last_meta, state = load_checkpoint(ckpt_dir / "last", with_optimizer=True)
        if last_meta.get("run_key") == key and state is not None:
            model.load_state_dict(tensors)
            optimizer.load_state_dict(state["optimizer"])
            torch.set_rng_state(state["torch_rng"])
            history = last_meta["history"]
    engine = engine or TrainEngine()  # data-parallel under `accelerate launch`; only the main process writes
    start = engine.agree(len(history), "the epoch to resume from")
    net, optimizer = engine.prepare(model, optimizer)
    values = [h[cfg.monitor] for h in history] if cfg.monitor else []
    best = min(values) if values else float("inf")
    best_epoch = values.index(best) + 1 if values else None
    best_state = None

    def stale() -> bool:
        return (
            cfg.patience is not None and best_epoch is not None and len(history) - best_epoch >= cfg.patience
        )

    stopped = stale()
    if cfg.curves is not None and engine.is_main:
        cfg.curves.start(history)
    epochs = range(start, cfg.epochs) if not stopped else range(0)
    if cfg.progress:
        from tqdm import tqdm

        epochs = tqdm(epochs, desc=cfg.desc, unit="epoch", leave=False, disable=not engine.is_main)
    for epoch in epochs:
        t0 = time.time()
        model.train()
        row = {"epoch": epoch + 1, **train_epoch(epoch, net, optimizer, engine)}
        if validate is not None or on_epoch is not None:
            model.eval()
        if validate is not None:
            row.update(validate(model, engine))
        row["seconds"] = round(time.time() - t0, 2)
        history.append(row)
        if cfg.curves is not None and engine.is_main:
            cfg.curves.log(row)
        improved = cfg.monitor is not None and row[cfg.monitor] < best
        if improved:
            best, best_epoch = row[cfg.monitor], epoch + 1
        if ckpt_dir is not None:
            # the checkpoint keeps what the seed determines (the same bytes on a rerun): no run times
            kept = [{k: v for k, v in h.items() if k != "seconds"} for h in history]
            m = {
                **(meta or {}),
                "run_key": key,
                "epoch": epoch + 1,
                "history": kept,
                "best_epoch": best_epoch,
                **({f"best_{cfg.monitor}": best} if cfg.monitor else {}),
            }
            if engine.is_main:
                if improved:
                    save_checkpoint(ckpt_dir / "best", model.state_dict(), m)
                save_checkpoint(
                    ckpt_dir / "last",
                    model.state_dict(),
                    m,
                    optimizer={"optimizer": optimizer.state_dict(), "torch_rng": torch.get_rng_state()},
                )
            engine.wait()
        elif improved and cfg.keep_best:
            best_state = copy.deepcopy(model.state_dict())
        if cfg.progress:
            epochs.set_postfix({k: f"{v:.4g}" for k, v in row.items() if k not in ("epoch", "seconds")})
        if on_epoch is not None:
            on_epoch(epoch + 1, engine.on_cpu(model))
        if stale():
            stopped = True
            break
    engine.release()
    if best_state is not None:
        model.load_state_dict(best_state)
    return FitResult(history, best, best_epoch, start, stopped)
