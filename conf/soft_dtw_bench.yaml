# Soft-DTW benchmark (pipelines/soft_dtw_bench.py): [batch, n, m, dim] per case, float32, CPU.
cases:
  - [32, 200, 200, 64]
  - [8, 1000, 1000, 32]
repeat: 5          # median of this many timed runs after one warm-up
