"""Embedding and video-decoding throughput, measured on this machine in one process.

    ./run.sh shell python benchmarks/embedding_throughput.py [--size 112] [--batch 64]

Prints:
  * images/s of `ImageEncoder.encode` (uint8 frames -> preprocessing -> EfficientNet-Lite0 ->
    pooled features) against the bare network forward on the same, already-normalised batch
    (ratio; the difference is the cost of preprocessing and batching);
  * frames/s of the ingester's streaming decode + resample + resize (`resampled_frames`) against
    a bare PyAV decode of the same file (ratio).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
import torch


def _timeit(fn, repeat: int = 3) -> float:
    fn()  # warm-up
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def bench_encoder(size: int, batch: int) -> None:
    from models.encoders import ImageEncoder, ImageEncoderConfig

    enc = ImageEncoder(ImageEncoderConfig(input_size=size, batch_size=batch))
    frames = np.random.default_rng(0).integers(0, 255, (batch, 128, 128, 3), dtype=np.uint8)
    x = enc.preprocess(frames)

    def bare():
        with torch.inference_mode():
            enc.net.extract_features(x).mean((2, 3))

    t_bare = _timeit(bare)
    t_ours = _timeit(lambda: enc.encode(frames))
    print(f"encoder  {size}x{size}, batch {batch}, {torch.get_num_threads()} threads")
    print(f"  bare EfficientNet-Lite0 forward : {batch / t_bare:7.1f} images/s")
    print(f"  ImageEncoder.encode (uint8 in)  : {batch / t_ours:7.1f} images/s   ratio {t_bare / t_ours:.3f}")


def _write_video(path: Path, n: int, fps: int = 30, size: int = 256) -> None:
    import av

    yy, xx = np.mgrid[0:size, 0:size]
    with av.open(str(path), "w") as out:
        s = out.add_stream("libx264", rate=fps)
        s.width = s.height = size
        s.pix_fmt = "yuv420p"
        for t in range(n):
            img = (127 + 100 * np.sin(xx / 11 + t / 4) * np.cos(yy / 7 - t / 9)).astype(np.uint8)
            for p in s.encode(av.VideoFrame.from_ndarray(np.stack([img] * 3, -1), format="rgb24")):
                out.mux(p)
        for p in s.encode():
            out.mux(p)


def bench_decode(n_frames: int = 900) -> None:
    import av

    from pipelines.ingest.video_frames import probe_duration, resampled_frames, target_times

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "clip.mp4"
        _write_video(path, n_frames)
        duration = probe_duration(path)

        def bare():
            with av.open(str(path)) as c:
                s = c.streams.video[0]
                s.thread_type = "AUTO"
                for f in c.decode(s):
                    f.to_ndarray(format="rgb24")

        times = target_times(duration, n_frames=200)
        t_bare = _timeit(bare, 2)
        t_ours = _timeit(lambda: sum(1 for _ in resampled_frames(path, times, (128, 128))), 2)
        print(f"decode   {n_frames} frames 256x256 h264 -> 200 frames at 128x128")
        print(f"  bare PyAV decode (all frames)    : {n_frames / t_bare:7.1f} source frames/s")
        print(f"  resampled_frames (decode+resize) : {n_frames / t_ours:7.1f} source frames/s   ratio {t_bare / t_ours:.3f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--size", type=int, default=112)
    ap.add_argument("--batch", type=int, default=64)
    args = ap.parse_args()
    bench_encoder(args.size, args.batch)
    bench_decode()


if __name__ == "__main__":
    main()
