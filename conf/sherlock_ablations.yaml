# Table 5.2's ablations of SHERLock with comment (pipelines/stages/sherlock_ablations.py). Training
# settings (epochs, patience, model, ...) are conf/shared.yaml's sherlock_setup; each ablation is scored at
# K = the video's commentary sentences (protocol c, the headline) against the full model's runs of the
# same seeds, read from the sherlock stage's per-video scores (reports/sherlock/per_video.csv).
corpus: human_corpus          # one of sherlock_setup's corpora
seeds: 3                      # training seeds (0 .. seeds-1; the full model's are the sherlock stage's)
ablations:                    # pipelines/evaluation/segmentation_methods.py ABLATIONS
  - sherlock_transcript_only  # the transcript's templates alone; the next three vary it
  - sherlock_hierarchical_transcript
  - sherlock_with_discriminative
  - sherlock_viterbi_training
  - sherlock_without_cross_decoding   # the public code's readout: the text in training only
  - sherlock_three_levels     # both experts with three levels
frame_ablation: [64, 32]      # frames per video of the frame-count ablation (200 is the full model)
workers: 0                    # processes (0 = one per core)
