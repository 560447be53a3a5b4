# The frozen backbones' gate before any rollout (pipelines/stages/bc_gate.py): stage bc's frozen heads
# scored on each task's held-out demonstrations, and a placement probe of the features.
demos: 3                  # the demo subset whose heads are scored (conf/shared.yaml bc_grid.demos_methods.frozen)
targets:                  # probe targets: [start, stop) slices of Metaworld's 39-D observation.state
  object: [4, 7]          # the first object's position
  goal: [36, 39]          # the goal position
comparisons:              # paired held-out MSE differences a - b (below 0: a's features serve the head better)
  - [robogpt_2to18, random]
  - [robogpt_2to18, imagenet]
  - [robogpt_2to18, proprio_only]
  - [random, proprio_only]
  - [imagenet, random]
bootstrap: 2000
bootstrap_seed: 0
threads: 2
