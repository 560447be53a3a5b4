# SHERLock and its baselines under three K protocols, with the corpus's data gate
# (pipelines/stages/sherlock.py; metrics and protocols: pipelines/evaluation/segmentation_eval.py).
# The headline is protocol (c): K = the video's number of commentary sentences, for every method.
# The corpora, seeds, K candidates, SHERLock's training and model and the bootstrap are conf/shared.yaml's
# sherlock_setup (stage sherlock_ablations trains with them too).
methods:                      # SHERLock variants of Table 5.1 (pipelines/evaluation/segmentation_methods.py);
  - sherlock_with_comment     # the paper profile adds the GRU and non-hierarchical ones
  - sherlock_without_comment
gru_baselines: [gru_supervised_segments, gru_change_point]   # supervised references, early-stopped
workers: 0                    # processes for the stage's independent jobs (0 = one per core)
kmeans_time_weight: 1.0
change_point_min_len: 2       # shortest segment of the least-squares change-point baseline (frames)
gru_epochs: 60                # at most, for the supervised GRUs (PCA-reduced frames and their change)
gru_patience: 6               # early stopping on the validation loss
gru_lr: 0.003
comparisons:                  # paired differences a - b written to <metric>_diff (protocols a and b)
  - [sherlock_with_comment, best_unsupervised]
  - [sherlock_with_comment, sherlock_without_comment]
  - [sherlock_without_comment, best_unsupervised]
  - [gru_supervised_segments, best_unsupervised]
  - [sherlock_with_comment, family_median]
