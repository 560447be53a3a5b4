# SHERLock, its baselines and ablations (pipelines/stages/sherlock.py); TW-IoU on the held-out videos.
corpora:                      # dataset (conf/paths.yaml) -> which true level to score, and options
  human_corpus:
    level: 0                  # level 0 = recipe steps (YouCook2 `annotations`), the high-level events
    ablations: true           # Table 5.2's ablations run on this corpus
  chess_openings:
    level: 1                  # level 1 = variations (level 0 = families)
    frame_key: observation.board_planes   # exact piece-plane encoding as the frame embedding
    ablations: false
methods:                      # SHERLock variants of Table 5.1 (baselines always run)
  - sherlock_with_comment
  - sherlock_without_comment
  - sherlock_gru_without_comment
  - non_hierarchical
  - non_hierarchical_with_comment
workers: 0                    # processes for the stage's independent jobs (0 = one per core)
seeds: 3                      # training seeds of the methods and baselines (mean +- std reported)
ablation_seeds: 1             # training seeds of the ablations (2 cores: 3 would triple the stage's time)
epochs: 6                     # (2 cores: the stage's jobs run in 2 processes; 6 epochs keep it under 25 min)
batch_size: 8
lr: 0.003
pca_dim: 64                   # frames are PCA-reduced (fitted on training frames) and standardised
n_events: 4                   # high-level events of SHERLock = K of uniform / k-means (the paper's K = 4)
kmeans_time_weight: 1.0
gru_epochs: 10                # epochs of the supervised GRU baselines (best by validation loss)
frame_ablation: [64, 32]      # Table 5.2's frame-count ablation (200 is the main run)
model:                        # SherlockConfig (models/sherlock.py)
  d_model: 64
  n_heads: 4
  n_layers: 1
  n_low: 16
  n_high: 4
  frames_per_event: 12
  beta: 1.0
  gamma: 1.0
  dropout: 0.1
