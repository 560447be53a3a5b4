# Soft-DTW benchmark (pipelines/stages/soft_dtw_bench.py): [batch, n, m, dim] per case, float32, CPU.
cases:
  - [32, 200, 200, 64]
  - [8, 1000, 1000, 32]
  - [64, 64, 48, 128]
threads: [1, 2]       # torch and numba threads; the headline figures are at the largest
repeat: 7             # median of this many timed runs after one warm-up, implementations interleaved
measure_memory: true  # peak resident MB per implementation, in a child process (Linux)
