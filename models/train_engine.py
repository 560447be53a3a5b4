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
from contextlib import nullcontext
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import torch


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
    return Accelerator(mixed_precision=_mixed_precision(), kwargs_handlers=[ddp], cpu=not torch.cuda.is_available())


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

    def step(self, loss: torch.Tensor, optimizer: torch.optim.Optimizer, part: Part | None = None,
             params=None, clip: float | None = None) -> float:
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
