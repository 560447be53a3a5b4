# Video2Skill (pipelines/stages/video2skill.py, chapter 6): backbone on the human corpus, cyclic MDP
# homomorphism adapters on robot windows, Table 6.1's dynamics evaluation, analogies, zero-shot skills.
human:
  dataset: human_corpus       # a LeRobot dataset (conf/paths.yaml name or a path) with its embeddings
  pca_dim: 64                 # frames: PCA (fitted on the training videos) + standardisation
  split_seed: 0               # split_videos seed: training videos pretrain, validation picks the epoch
robot:
  dataset: metaworld_demos    # any robot LeRobot dataset (conf/paths.yaml name or a path)
  state_key: observation.state
  action_key: action
  window: 32                  # T states (and T-1 actions) per window; "full" horizon = T-1 steps
  stride: 8                   # frames between window starts (overlapping windows)
  test_fraction: 0.1          # share of EPISODES held out (seeded per training seed); 90/10 as the paper
  val_fraction: 0.15          # share of the remaining episodes held out for every choice (the epoch kept)
  fit_windows: [16, 64, all]   # robot-data sweep: fitting windows per size (nested, seeded per seed;
                              #   "all" = every fitting window); every method trains on the same windows
backbone:                     # models/video2skill/model.py BackboneConfig
  d_model: 64                 # event size (paper: 768; 2 CPU cores here)
  n_heads: 4
  n_layers: 1
  n_events: 8                 # K events per sequence (paper: 17)
  frames_per_event: 25        # steps each event decodes: K * F = 200 = the human videos' length (180-220),
                              #   so a decoded frame is matched to about one input frame (resampled for robots)
  relative_places: true       # items and event slots placed at t / T (SHERLock's event model), so a 32-step
                              #   robot window spans the events as a 200-frame video does; false: absolute
                              #   positions 0..T-1
pretrain:
  epochs: 30                  # at most; the best validation epoch is kept, stopping after `patience`
  patience: 4                 #   epochs without improvement; one backbone for all seeds
  batch_size: 8
  lr: 0.003
  seed: 0
  gamma_relative: 5.0         # soft-DTW gamma of L_pretrain = this x the frame cost scale (the mean cost
                              #   of matching two frames of one training video; written to metrics.json).
                              #   Chosen by the probe on the VALIDATION human videos (mean of step and
                              #   primitive accuracy) over 0.1 / 0.5 / 1.5 / 5 / 10 / 20
                              #   (scripts/video2skill_gamma_sweep.py); the test videos were not looked at
adapters:                     # AdapterConfig + training of f_s, f_a, g_s, g_a (backbone frozen)
  hidden: 64                  # adapter MLP / GRU width
  gamma: 0.1                  # soft-DTW smoothing of L_distil
  band: 0                     # Sakoe-Chiba half-width in steps (< 1: the diagonal only, i.e. squared error);
                              #   0 = unconstrained soft-DTW, as the paper
  skip: false                 # g_s / g_a also read f_a(A) / f_s(S) beside the decoded sequence: a side path
                              #   that learns the dynamics without the backbone (excludes pointwise)
  pointwise: false            # true: g_s / g_a map each decoded step with s_0 alone (no recurrence); false:
                              #   a GRU over the decoded sequence only (it never reads the actions)
  decoder_lr_scale: 0.0       # > 0: the backbone's decoders train too, at this x lr (encoders stay frozen)
                              # These three were chosen on the VALIDATION windows (causal, seeds 0-1, best
                              #   epoch; 16 / 64 / all fitting windows): the GRU over the decoded sequence
                              #   against pointwise, and pointwise with decoders at 0.1 x lr
  batch_size: 32
  lr: 0.006
epochs: 20                    # at most, for every dynamics model; `converged` = its best validation epoch
min_updates_per_epoch: 10     # an epoch repeats passes over small fitting sets until this many updates
validation_stride: 4          # validation RMSE (the epoch kept) reads every 4th predicted state and the last
eval_epochs: [1, 5, 10]       # also score after these epochs (Table 6.1's budget)
equal_updates: 200            # and after exactly this many optimiser updates, for every model alike
horizons: {step_2: 2, step_5: 5, full: 0}   # RMSE over the first h predicted states; 0 = whole window
seeds: 10                     # training seeds (episode splits, init, batches); differences paired by seed
workers: 0                    # processes the seeds run over (0 = one per core); results do not depend on it
probe:                        # the backbone gate (pipelines/evaluation/video2skill_probe.py)
  n_boot: 2000                # bootstrap resamples of the test videos
  seed: 0
perturbed:                    # non-expert test windows: expert actions + noise, replayed in Metaworld
  enabled: true               #   (needs Metaworld episode metadata: task, env_seed, placement)
  noise: 0.5                  # Gaussian noise sd added to each action (actions lie in [-1, 1]), clipped
  per_episode: 2              # windows per episode (evenly spaced starts)
  seed: 0
baselines:                    # models/video2skill/dynamics_baselines.py (PETS-style, autoregressive rollouts)
  methods: [pnn, dnn, de, pe]
  hidden: 200
  n_layers: 3
  batch_size: 256
  lr: 0.001
analogies:
  center: true                # subtract each domain's mean event before nearest neighbours (hubness)
  per_task: 5                 # rows of analogies.csv per robot task (closest pairs)
  tsne_points: 1200           # points in the t-SNE (half human events, half robot skills)
zero_shot:
  enabled: true               # needs a Metaworld robot dataset (tasks are Metaworld env names)
  n_samples: 24               # sampled human event sequences -> skills (tasks in rotation)
  env_seed: 0
  placement: 10               # first placement used (the demonstrations use 0-5)
  videos: 3                   # rendered mp4s (corner camera)
  image_size: [128, 128]
# The paper's settings are conf/profiles/paper.yaml's `video2skill` (robot states 180x60, actions 179x9:
#   D4RL Franka Kitchen, first ingested with
#   efm ingest d4rl kitchen-partial-v0.hdf5 datasets/kitchen --fps 12 --task "complete the kitchen tasks").
