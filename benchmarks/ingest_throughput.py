"""Ingestion throughput and memory, measured on this machine.

    ./run.sh shell python benchmarks/ingest_throughput.py [--episodes 20] [--frames 100] [--size 128]

Prints, in one process and on the same frames:
  * frames/s of LeRobot's bare streaming video encoder (StreamingVideoEncoder: start_episode,
    feed_frame, finish_episode per episode; no parquet, no stats, no metadata),
  * frames/s of efm's full ingestion path (EpisodeWriter: validation, LeRobot add_frame /
    save_episode / finalize, efm metadata, atomic move),
  * the overhead of the second over the first (target: under 25%);
and, each in a fresh subprocess, the peak resident memory of writing 20 and 200 episodes
(target ratio under 1.2: memory must stay flat as episodes accumulate).
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def make_episode(rng: np.random.Generator, frames: int, size: int) -> dict[str, np.ndarray]:
    """Smooth moving images (codec work like real video) with state and action vectors."""
    yy, xx = np.mgrid[0:size, 0:size]
    phase = rng.uniform(0, 2 * np.pi)
    imgs = np.empty((frames, size, size, 3), np.uint8)
    for t in range(frames):
        base = 127 + 100 * np.sin(xx / 9.0 + t / 5.0 + phase) * np.cos(yy / 13.0 - t / 7.0)
        imgs[t] = np.stack([base, base[::-1], base.T], -1).clip(0, 255).astype(np.uint8)
    return {"observation.state": rng.normal(size=(frames, 39)).astype(np.float32),
            "action": rng.normal(size=(frames, 4)).astype(np.float32),
            "observation.images.cam": imgs}


def features(size: int) -> dict:
    from pipelines.data.lerobot_writer import vector_feature, video_feature

    return {"observation.state": vector_feature(39), "action": vector_feature(4),
            "observation.images.cam": video_feature(size, size)}


def bare_encoder_fps(episodes: list[dict], fps: int) -> float:
    from lerobot.configs.video import RGBEncoderConfig
    from lerobot.datasets.video_utils import StreamingVideoEncoder

    enc = StreamingVideoEncoder(fps=fps, rgb_encoder=RGBEncoderConfig(vcodec="h264", crf=18))
    n = 0
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        for ep in episodes:
            enc.start_episode(["observation.images.cam"], Path(tmp))
            for img in ep["observation.images.cam"]:
                while enc._frame_queues["observation.images.cam"].full():  # no drops: same backpressure as efm
                    time.sleep(0.002)
                enc.feed_frame("observation.images.cam", img)
                n += 1
            enc.finish_episode()
        elapsed = time.perf_counter() - t0
        enc.close()
    return n / elapsed


def efm_fps(episodes: list[dict], fps: int, size: int) -> float:
    from pipelines.data.lerobot_writer import EpisodeWriter

    n = sum(len(ep["action"]) for ep in episodes)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        with EpisodeWriter(Path(tmp) / "ds", fps, features(size)) as w:
            for i, ep in enumerate(episodes):
                w.add_episode(ep, "benchmark task", f"episode {i}")
        elapsed = time.perf_counter() - t0
    return n / elapsed


def memory_run(n_episodes: int, frames: int, size: int) -> None:
    """Write n episodes (generated one at a time); print peak RSS and RSS growth after episode 10, in MiB."""
    import psutil

    from pipelines.data.lerobot_writer import EpisodeWriter

    proc = psutil.Process()
    rng = np.random.default_rng(0)
    rss_at_10 = None
    with tempfile.TemporaryDirectory() as tmp:
        with EpisodeWriter(Path(tmp) / "ds", 30, features(size)) as w:
            for i in range(n_episodes):
                w.add_episode(make_episode(rng, frames, size), "benchmark task", f"episode {i}")
                if i == 9:
                    rss_at_10 = proc.memory_info().rss
            rss_end = proc.memory_info().rss
    print(json.dumps({"episodes": n_episodes, "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                      "growth_after_10_mib": (rss_end - rss_at_10) / 2**20}))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--frames", type=int, default=100)
    ap.add_argument("--size", type=int, default=128)
    ap.add_argument("--memory-frames", type=int, default=40, help="frames per episode in the memory runs")
    ap.add_argument("--memory-run", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.memory_run:
        memory_run(args.memory_run, args.memory_frames, args.size)
        return
    from pipelines.data.lerobot_writer import _quiet_libraries

    _quiet_libraries()
    rng = np.random.default_rng(0)
    episodes = [make_episode(rng, args.frames, args.size) for _ in range(args.episodes)]
    bare_encoder_fps(episodes[:2], 30)  # warm-up (codec and thread start-up)
    bare = bare_encoder_fps(episodes, 30)
    ours = efm_fps(episodes, 30, args.size)
    print(f"frames: {args.episodes} episodes x {args.frames} at {args.size}x{args.size}, h264 crf 18")
    print(f"LeRobot bare streaming encoder : {bare:8.1f} frames/s")
    print(f"efm ingestion (EpisodeWriter)  : {ours:8.1f} frames/s")
    print(f"ratio efm/bare {ours / bare:.3f}  overhead {100 * (bare / ours - 1):.1f}%  (target < 25%)")
    peaks = {}
    for n in (20, 200):
        out = subprocess.run([sys.executable, __file__, "--memory-run", str(n), "--size", str(args.size),
                              "--memory-frames", str(args.memory_frames)],
                             capture_output=True, text=True, check=True)
        rec = json.loads(out.stdout.strip().splitlines()[-1])
        peaks[n] = rec["peak_rss_mib"]
        print(f"writing {n:3d} episodes x {args.memory_frames} frames: peak RSS {peaks[n]:7.1f} MiB, "
              f"RSS growth from episode 10 to the last {rec['growth_after_10_mib']:+.1f} MiB")
    print(f"peak memory ratio 200/20 episodes: {peaks[200] / peaks[20]:.3f}  (target < 1.2)")


if __name__ == "__main__":
    main()
