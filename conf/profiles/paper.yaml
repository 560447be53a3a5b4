# Paper scale, for a GPU machine: the 31 one-demo tasks of chapter 7 and 224x224 frames.
metaworld_demos:
  tasks: [assembly-v3, basketball-v3, bin-picking-v3, box-close-v3, button-press-topdown-v3,
          button-press-v3, coffee-button-v3, coffee-pull-v3, coffee-push-v3, dial-turn-v3,
          door-close-v3, door-lock-v3, door-open-v3, door-unlock-v3, drawer-close-v3,
          drawer-open-v3, faucet-close-v3, faucet-open-v3, hammer-v3, handle-press-side-v3,
          handle-press-v3, handle-pull-v3, lever-pull-v3, pick-place-v3, plate-slide-v3,
          plate-slide-side-v3, push-v3, reach-v3, stick-push-v3, window-close-v3, window-open-v3]
  episodes_per_task: 25
  image_size: [224, 224]
  cameras: [corner, gripperPOV]
embeddings:
  image_encoder:
    input_size: 224
    batch_size: 256
    device: cuda
  text_encoder:
    max_length: 64
    device: cuda
procedural_corpus:
  n_videos: 2000
  n_recipes: 89            # YouCook2 has 89 recipes
  image_size: [224, 224]
human_corpus:
  image_size: [224, 224]
  shards: 16               # YouCook2's 2,000 videos in 16 shards over one process per core, merged by LeRobot
chess_openings:
  max_lines: null          # the full table: 3,535 lichess-named lines
  image_size: 224
sherlock:
  methods: [sherlock_with_comment, sherlock_without_comment, sherlock_gru_without_comment,
            non_hierarchical, non_hierarchical_with_comment]   # every Table 5.1 variant
sherlock_ablations:
  seeds: 5
sherlock_setup:
  seeds: 5
  epochs: 100
  patience: 10
  batch_size: 200
  lr: 0.00001             # the public code: Adam 1e-5, batch 200, 100 epochs
  pca_dim: 512
  model:
    d_model: 768
    n_heads: 8
    n_layers: 3
metaworld_videos:             # RoboGPT pretraining video: the 19 tasks that are not BC tasks
  tasks: [button-press-topdown-wall-v3, button-press-wall-v3, disassemble-v3, hand-insert-v3,
          handle-pull-side-v3, peg-insert-side-v3, peg-unplug-side-v3, pick-out-of-hole-v3,
          pick-place-wall-v3, plate-slide-back-side-v3, plate-slide-back-v3, push-back-v3,
          push-wall-v3, reach-wall-v3, shelf-place-v3, soccer-v3, stick-pull-v3, sweep-into-v3, sweep-v3]
  episodes_per_task: 50
  image_size: [224, 224]
robogpt:                      # the paper pretrains on Something-Something-v2: set dataset to an ingested ssv2
  epochs: 200
  steps_per_epoch: 200
  batch_size: 64
  max_decoded_frames: null
  frame_stride: 1          # the inverse-dynamics policy (bc.idm) pairs consecutive frames
  variants:                # (merged into conf/robogpt.yaml's) the earlier pixel objective, on the gate
    robogpt_2to18_pixel: {n_future: 18, loss: pixel}
  threads: 0
  workers: 1               # one variant after another, each on the whole GPU (or data-parallel under
                           # `accelerate launch`); a process per variant would copy the decoded video
robogpt_model:
  image_size: 128
  emb_dim: 512
  width: 64
  d_model: 512
  n_heads: 8
  n_layers: 4
representation_probe:          # EfficientNet at the paper's BC input size
  imagenet_input: 224
bc:
  steps:
    frozen: {max: 20000, block: 500}
    finetuned: {max: 20000, block: 500}
bc_tasks:                     # 1 demo on 31 tasks, 3 demos on 6 tasks (bc_grid: 10 training seeds)
  tasks_1_demo: [assembly-v3, basketball-v3, bin-picking-v3, box-close-v3, button-press-topdown-v3,
                 button-press-v3, coffee-button-v3, coffee-pull-v3, coffee-push-v3, dial-turn-v3,
                 door-close-v3, door-lock-v3, door-open-v3, door-unlock-v3, drawer-close-v3,
                 drawer-open-v3, faucet-close-v3, faucet-open-v3, hammer-v3, handle-press-side-v3,
                 handle-press-v3, handle-pull-v3, lever-pull-v3, pick-place-v3, plate-slide-v3,
                 plate-slide-side-v3, push-v3, reach-v3, stick-push-v3, window-close-v3, window-open-v3]
  tasks_3_demos: [assembly-v3, bin-picking-v3, button-press-topdown-v3, drawer-open-v3, hammer-v3, door-open-v3]
bc_grid:
  seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]   # 6 tasks x 10 seeds x 25 placements = 1500 paired episodes
  image_size: 128
  efficientnet_input: 224
  protocols:                   # (merged into conf/shared.yaml bc_grid's)
    frozen:
      robogpt_2to18_pixel: {backbone: robogpt_cnn, init: robogpt_2to18_pixel}
    finetuned:
      imagenet_finetuned: {backbone: efficientnet, finetune_from_block: 0}
      robogpt_2to1:       {backbone: robogpt_cnn, init: robogpt_2to1}
      scratch_noproprio:  {backbone: robogpt_cnn, init: null, proprio: false}
  demos_methods:               # every method at both demo counts
    frozen: {demos_1: null, demos_3: null}
    finetuned: {demos_1: null, demos_3: null}
  idm: {enabled: true}
  cnn_frozen_stages: 0         # every conv stage trained
  aug_copies: 1
bc_features: {}
bc_gate: {}
bc_eval:                      # 25 evaluation placements (25-49; the demos use 0-24), 500 steps
  first_placement: 25
  episodes: 25
  time_limit_factor: null
  methods: {frozen: null}     # every trained method, robogpt_2to1 frozen too
  power: {target_half_width: 0.04}   # 1.96 * 0.68 / sqrt(1500) = 0.034
  comparisons:
    frozen:
      demos_1:
        - [robogpt_2to18, imagenet]
        - [robogpt_2to18, random]
        - [robogpt_2to18, proprio_only]
        - [random, proprio_only]
      demos_3:
        - [robogpt_2to18, imagenet]
        - [robogpt_2to18, random]
        - [robogpt_2to1, random]
        - [robogpt_2to18, robogpt_2to1]
        - [robogpt_2to18, proprio_only]
        - [random, proprio_only]
video2skill:                  # untested here: ingest Franka Kitchen first (efm ingest d4rl kitchen-partial-v0.hdf5 datasets/kitchen)
  robot: {dataset: kitchen, window: 180, stride: 10, test_fraction: 0.1}
  backbone: {d_model: 768, n_heads: 8, n_layers: 2, n_events: 17, frames_per_event: 12}
  pretrain: {epochs: 50}
  adapters: {hidden: 256}
  seeds: 10
  zero_shot: {enabled: false}   # Franka Kitchen has no simulator here
  perturbed: {enabled: false}   # (nor for the perturbed-action test windows)
# (no soft_dtw_bench, eval_bench or report overrides at paper scale: the sections are tracked by dvc.yaml)
soft_dtw_bench: {}
eval_bench: {}
report: {}
