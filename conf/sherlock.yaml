# SHERLock and its baselines under three K protocols, with the corpus's data gate
# (pipelines/stages/sherlock.py; metrics and protocols: pipelines/evaluation/segmentation_eval.py).
# The headline is protocol (c): K = the video's number of commentary sentences, for every method.
corpora:                      # dataset (conf/paths.yaml) -> which true level to score, and options
  human_corpus:
    level: 0                  # level 0 = recipe steps (YouCook2 `annotations`), the high-level events
  chess_openings:
    level: 1                  # level 1 = variations (level 0 = families): 2 segments per line
    frame_key: observation.board_planes   # exact piece-plane encoding as the frame embedding
    batch_size: 64            # short sequences (median 13 plies): larger batches
    family_median: true       # reported-only reference: the family's median boundary (training lines)
methods:                      # SHERLock variants of Table 5.1 (pipelines/evaluation/segmentation_jobs.py);
  - sherlock_with_comment     # the paper profile adds the GRU and non-hierarchical ones
  - sherlock_without_comment
gru_baselines: [gru_supervised_segments, gru_change_point]   # supervised references, early-stopped
workers: 0                    # processes for the stage's independent jobs (0 = one per core)
seeds: 5                      # training seeds of every learned method (the test videos are the same)
# ks: the K candidates of protocol (b) for every method alike (one SHERLock model serves every K:
# the least-squares grouping of its low-level events); protocol (a) uses 4, the paper's K
ks: [2, 3, 4, 5, 6, 8]
lows_per_high: 4              # low-level events per high-level event (per sentence with commentary)
epochs: 80                    # at most; training stops when the validation frame loss has not improved
patience: 6                   # for `patience` epochs, and the best epoch's weights are kept
batch_size: 16                # videos per step (chess: its own, below)
lr: 0.01                      # Adam
pca_dim: 64                   # frames are PCA-reduced (fitted on training frames) and standardised
centre_frames: true           # remove each video's mean frame embedding first (for every method alike)
kmeans_time_weight: 1.0
change_point_min_len: 2       # shortest segment of the least-squares change-point baseline (frames)
gru_epochs: 60                # at most, for the supervised GRUs (PCA-reduced frames and their change)
gru_patience: 6               # early stopping on the validation loss
gru_lr: 0.003
bootstrap: 2000               # paired bootstrap draws (seeds, then test videos)
bootstrap_seed: 0
comparisons:                  # paired differences a - b written to <metric>_diff (protocols a and b)
  - [sherlock_with_comment, best_unsupervised]
  - [sherlock_with_comment, sherlock_without_comment]
  - [sherlock_without_comment, best_unsupervised]
  - [gru_supervised_segments, best_unsupervised]
  - [sherlock_with_comment, family_median]
model:                        # SherlockConfig (models/sherlock.py); n_low and n_high are set per run
  d_model: 64                 # (n_low = n_high * lows_per_high); these equal SherlockConfig's and
  n_heads: 4                  # SherlockSegmentation's defaults (tests/test_sherlock_defaults.py)
  disc_weight: 0.0            # D3TW's own-vs-negatives term (an ablation turns it on)
  sentence_context: 0         # self-attention layers over a transcript's sentence events
  sentence_children: 1        # templates per sentence (chosen on validation videos: 1 beat 4)
  viterbi_weight: 0.0         # NN-Viterbi's pseudo-label term (an ablation turns it on)
  viterbi_prior: 2.0
  n_layers: 1
  beta: 1.0
  gamma: 0.1                  # soft-DTW smoothing against costs of ~2 between unrelated standardised
  dropout: 0.0                # frames (squared distance / feature size): a near-hard soft-min
  position_scale: 64.0        # relative places of frames, words and event slots in the sinusoids
