# Tiny sizes: every stage end to end in a few minutes; exercised by the test suite.
metaworld_demos:
  tasks: [reach-v3, drawer-open-v3]
  episodes_per_task: 4
  cameras: [corner, topview]
  image_size: [48, 48]
  max_steps: 150
  workers: 2
embeddings:
  image_encoder:
    input_size: 64
    batch_size: 32
  text_encoder:
    max_length: 16
procedural_corpus:
  n_videos: 6
  n_recipes: 3
  frames_per_video: [40, 60]
  image_size: [64, 64]
  workers: 2
human_corpus:
  n_frames: 40
  image_size: [64, 64]
chess_openings:
  max_lines: 20
  image_size: 32
sherlock:
  gru_epochs: 2
  methods: [sherlock_with_comment, sherlock_without_comment]
sherlock_ablations:
  seeds: 1
  ablations: [sherlock_without_cross_decoding, sherlock_three_levels]
  frame_ablation: [16]
sherlock_setup:
  seeds: 2
  epochs: 2
  lows_per_high: 2
  ks: [2, 4]
  bootstrap: 50
soft_dtw_bench:
  cases: [[4, 50, 40, 8]]
  threads: [1]
  repeat: 1
metaworld_videos:
  tasks: [drawer-close-v3, button-press-v3]
  episodes_per_task: 2
  image_size: [48, 48]
  max_steps: 150
  workers: 2
robogpt:
  epochs: 2
  steps_per_epoch: 3
  batch_size: 4
  val_windows: 4
  threads: 1
robogpt_model:
  image_size: 32
  emb_dim: 32
  width: 8
  d_model: 32
  n_layers: 1
representation_probe:
  imagenet_input: 32
  bootstrap: 100
bc:
  steps:
    frozen: {max: 6, block: 2, patience: 1}
    finetuned: {max: 4, block: 2, patience: 1}
  batch_size: 4
  workers: 2
bc_tasks:
  tasks_1_demo: [drawer-open-v3]
  tasks_3_demos: [drawer-open-v3]
bc_grid:
  seeds: [0]
  image_size: 32
  efficientnet_input: 32
  head_hidden: 32
  demos_methods:
    frozen: {demos_1: [robogpt_2to18, proprio_only], demos_3: null}
    finetuned: {demos_1: [], demos_3: null}
  aug_copies: 2
bc_eval:
  episodes: 2
  lockstep: 2
  max_steps: 20
  time_limit_factor: null
  bootstrap: 50
  methods: {frozen: null}     # every trained method (robogpt_2to1 frozen too)
  comparisons: {frozen: {demos_1: [[robogpt_2to18, proprio_only]]}}   # the two methods trained at 1 demo
bc_gate:
  threads: 1
bc_features:
  threads: 1
eval_bench:
  demos: 1
  lockstep: 2
  max_steps: 10
  bare_steps: 20
  grid_jobs: 2
video2skill:
  pretrain: {epochs: 1}
  backbone: {d_model: 32, n_events: 4, frames_per_event: 4}
  robot: {window: 16, stride: 8, fit_windows: [4, all]}
  min_updates_per_epoch: 1
  validation_stride: 2
  adapters: {hidden: 32}
  epochs: 2
  eval_epochs: [1, 2]
  equal_updates: 2
  seeds: 1
  probe: {n_boot: 50}
  perturbed: {per_episode: 1}
  baselines: {hidden: 32, n_layers: 2}
  analogies: {tsne_points: 200}
  zero_shot: {n_samples: 2, videos: 1, image_size: [48, 48]}
report: {}
