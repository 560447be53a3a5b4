"""Soft-DTW forward and backward timed on the CPU against public implementations (the measuring
half of the `soft_dtw_bench` stage, pipelines/stages/soft_dtw_bench.py, and of benchmarks/soft_dtw_bench.py).

Cases (conf/soft_dtw_bench.yaml): float32 inputs x (B, N, d), y (B, M, d), squared-L2 cost,
gamma = 1, the gradient to x. Every implementation runs in this one process, its runs interleaved
with the others' (so a load on the machine hits all alike), at each thread count in `threads`
(torch's and numba's pools both set). Peers, where they import (the `bench` extra): pysdtw
(`SoftDTW(use_cuda=False)`) and tslearn (`SoftDTWLossPyTorch`); torchdtw is checked for a soft-DTW
function (its releases up to 0.4.2 implement exact DTW only, so it is reported as lacking one).

Written per case `b{B}_n{N}_m{M}_d{d}`, at the largest thread count: `<impl>.{fwd_s, bwd_s,
total_s, peak_mb}` (medians over `repeat` runs after a warm-up; total_s is the median of
forward + backward per run) and `speedup_vs_fastest_peer` (the fastest peer's total_s over ours);
each smaller thread count under `threads_<k>`. peak_mb is the resident-set high-water mark of one
forward + backward above the process's resident size before it (Linux `clear_refs`), measured in
a child process whose allocator returns every large block to the system, so one implementation's
freed memory cannot hide another's.
"""

from __future__ import annotations

import gc
import multiprocessing as mp
import os
import statistics
import time
from collections.abc import Callable
from pathlib import Path

import numba
import torch

from models.core.soft_dtw import soft_dtw
from pipelines.config import StageConfig
from pipelines.run_timings import cpu_model

Impl = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]


class BenchConfig(StageConfig):
    """What to time (conf/soft_dtw_bench.yaml): the cases, thread counts, repeats, and whether to
    measure peak memory."""

    cases: list[tuple[int, int, int, int]]  # [batch, n, m, dim]
    threads: list[int]
    repeat: int
    measure_memory: bool


def peers() -> tuple[dict[str, Impl], dict[str, str]]:
    """The installed public implementations, and why each missing one is missing."""
    found: dict[str, Impl] = {}
    missing: dict[str, str] = {}
    try:
        import pysdtw

        sd = pysdtw.SoftDTW(gamma=1.0, use_cuda=False)
        found["pysdtw"] = lambda x, y: sd(x, y)
    except ImportError:
        missing["pysdtw"] = "not installed (pip install -e '.[bench]')"
    try:
        from tslearn.metrics import SoftDTWLossPyTorch

        loss = SoftDTWLossPyTorch(gamma=1.0)
        found["tslearn"] = lambda x, y: loss(x, y)
    except ImportError:
        missing["tslearn"] = "not installed (pip install -e '.[bench]')"
    try:
        import torchdtw

        soft = getattr(torchdtw, "soft_dtw", None)
        if soft is None:
            missing["torchdtw"] = f"torchdtw {getattr(torchdtw, '__version__', '?')} has exact DTW only"
        else:
            found["torchdtw"] = lambda x, y: soft(x, y)
    except ImportError:
        missing["torchdtw"] = "not installed; its releases up to 0.4.2 have exact DTW only"
    return found, missing


def implementations() -> tuple[dict[str, Impl], dict[str, str]]:
    found, missing = peers()
    return {"efm": lambda x, y: soft_dtw(x, y, 1.0), **found}, missing


def case_name(B: int, N: int, M: int, d: int) -> str:
    return f"b{B}_n{N}_m{M}_d{d}"


def inputs(B: int, N: int, M: int, d: int) -> tuple[torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(0)
    return torch.randn(B, N, d, generator=g), torch.randn(B, M, d, generator=g)


def set_threads(k: int) -> None:
    torch.set_num_threads(k)
    numba.set_num_threads(min(k, numba.config.NUMBA_NUM_THREADS))


def _once(fn: Impl, x: torch.Tensor, y: torch.Tensor) -> tuple[float, float]:
    xx = x.clone().requires_grad_(True)
    t0 = time.perf_counter()
    v = fn(xx, y).sum()
    t1 = time.perf_counter()
    v.backward()
    t2 = time.perf_counter()
    return t1 - t0, t2 - t1


def time_case(impls: dict[str, Impl], x: torch.Tensor, y: torch.Tensor, repeat: int) -> dict[str, dict]:
    """Median forward, backward and total seconds per implementation, runs interleaved."""
    runs: dict[str, list[tuple[float, float]]] = {k: [] for k in impls}
    for r in range(repeat + 1):
        for name, fn in impls.items():
            f, b = _once(fn, x, y)
            if r:  # run 0 warms up (numba compiles or loads its cache, torch sizes its pools)
                runs[name].append((f, b))
    return {
        name: {
            "fwd_s": statistics.median(f for f, _ in rs),
            "bwd_s": statistics.median(b for _, b in rs),
            "total_s": statistics.median(f + b for f, b in rs),
        }
        for name, rs in runs.items()
    }


def _status_kb(field: str) -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1])
    raise RuntimeError(f"/proc/self/status has no {field}")


def _peak_child(case: list[int], threads: int, queue) -> None:
    try:
        set_threads(threads)
        impls, _ = implementations()
        x, y = inputs(*case)
        out = {}
        for name, fn in impls.items():
            _once(fn, x, y)  # compile / warm up outside the measurement
            gc.collect()
            before = _status_kb("VmRSS")
            Path("/proc/self/clear_refs").write_text("5")  # reset the high-water mark to the current RSS
            _once(fn, x, y)
            out[name] = (_status_kb("VmHWM") - before) / 1024.0
            gc.collect()
        queue.put(out)
    except Exception as e:  # reported by the parent, with the case
        queue.put({"error": repr(e)})


def peak_memory(case: list[int], threads: int) -> dict[str, float]:
    """Peak resident MB of one forward + backward per implementation, in a fresh child process."""
    if not Path("/proc/self/clear_refs").exists():
        return {}
    os.environ["MALLOC_MMAP_THRESHOLD_"] = "65536"  # the child's large blocks are mmapped, freed to the OS
    try:
        ctx = mp.get_context("spawn")
        queue = ctx.Queue()
        proc = ctx.Process(target=_peak_child, args=(case, threads, queue))
        proc.start()
        out = queue.get(timeout=1800)
        proc.join()
    finally:
        os.environ.pop("MALLOC_MMAP_THRESHOLD_", None)
    if "error" in out:
        raise RuntimeError(f"soft_dtw_bench: peak-memory child for case {case} failed: {out['error']}")
    return out


def _speedup(results: dict[str, dict]) -> float | None:
    others = [v["total_s"] for k, v in results.items() if k != "efm"]
    return min(others) / results["efm"]["total_s"] if others else None


def measure(cfg: BenchConfig) -> dict:
    """Every case at every thread count (conf/soft_dtw_bench.yaml): the figures described above."""
    impls, missing = implementations()
    threads = sorted(cfg.threads)
    top = threads[-1]
    out: dict = {
        "threads": threads,
        "peers_installed": sorted(k for k in impls if k != "efm"),
        "peers_missing": missing,
        "repeat": cfg.repeat,
        "cpu": cpu_model(),
        "torch_version": torch.__version__,
        "numba_version": numba.__version__,
    }
    for case in cfg.cases:
        B, N, M, d = case
        name = case_name(B, N, M, d)
        x, y = inputs(B, N, M, d)
        entry: dict = {}
        for k in threads:
            set_threads(k)
            res = time_case(impls, x, y, cfg.repeat)
            if k == top:
                entry.update(res)
                entry["speedup_vs_fastest_peer"] = _speedup(res)
            else:
                entry[f"threads_{k}"] = {**res, "speedup_vs_fastest_peer": _speedup(res)}
            line = ", ".join(f"{i} {v['fwd_s']:.4f}+{v['bwd_s']:.4f} s" for i, v in res.items())
            print(
                f"soft_dtw_bench {name} threads={k}: {line}; speed-up vs fastest peer {_speedup(res) or 0:.2f}x",
                flush=True,
            )
        if cfg.measure_memory:
            for impl, mb in peak_memory([B, N, M, d], top).items():
                entry[impl]["peak_mb"] = mb
            print(
                f"soft_dtw_bench {name} peak MB: "
                + ", ".join(f"{i} {entry[i].get('peak_mb', float('nan')):.1f}" for i in impls),
                flush=True,
            )
        out[name] = entry
    set_threads(top)
    return out
