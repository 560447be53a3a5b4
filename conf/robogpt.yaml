# RoboGPT pretraining (pipelines/stages/robogpt.py): language-conditioned future prediction on video.
dataset: metaworld_videos   # any video dataset in conf/paths.yaml (e.g. an ingested ssv2 dataset)
camera: null                # video feature; null = the dataset's first camera
text_encoder: minilm        # instruction embeddings (models/encoders.py)
variants:                   # name -> RoboGPTConfig overrides; names are the BC backbones' init
  robogpt_2to1: {n_future: 1}
  robogpt_2to18: {n_future: 18}
                            # (the paper profile adds robogpt_2to18_pixel, the earlier pixel objective)
model:                      # RoboGPTConfig (models/robogpt.py)
  image_size: 64            # frames are resized to this square (the BC policies use the same)
  emb_dim: 256              # h(x): the representation behaviour cloning starts from
  width: 32
  n_past: 2                 # K = 2 input frames
  d_model: 256
  n_heads: 4
  n_layers: 2
  dropout: 0.0
  loss: latent              # latent: eq. 7.1's embedding targets from an EMA copy of h (stop-gradient),
                            # cosine loss, and a variance/covariance floor on the h the policy reads, so
                            # h cannot collapse onto the arm | pixel (the thesis's experiments; variant
                            # robogpt_2to18_pixel) | embedding (eq. 7.1 with h itself as the target)
  ema: 0.99                 # latent: target <- ema * target + (1 - ema) * h after every step
  var_weight: 1.0           # latent: weight of mean(relu(1 - std of each dimension of h)) over a batch
  cov_weight: 0.04          # latent: weight of the squared off-diagonal covariance of h / emb_dim
  target: residual          # the pixel decoder (the loss of `pixel`; under `latent` a monitor trained on
                            # the detached predictions): residual = the change from the last input frame
                            # (zero at init, so it starts at copy-last-frame) | frame: the frame itself
random_shift: 4             # pixels of random-shift augmentation of every training frame (each its own;
                            # the BC policies train with the same 4)
frame_stride: 2             # frames between the K inputs and between the H targets (30 fps videos: 2 =
                            # 15 fps, so consecutive targets differ by more than sub-pixel motion)
horizon_weighting: copy_last  # each horizon's loss divided by copy-last-frame's MSE there (mean weight
                            # 1): the near horizons, where copying is hard to beat, are not outweighed by
                            # the far ones, whose raw errors are ~10x larger | null: plain MSE
epochs: 25                  # latent: every epoch, the last weights kept (the count chosen on stage bc_gate);
patience: 4                 # pixel: at most, stopping after `patience` epochs without a lower val MSE
steps_per_epoch: 40         # windows are drawn at random, uniformly over all valid starts
batch_size: 32
lr: 0.0005
weight_decay: 0.01
max_decoded_frames: 4       # future frames decoded per window and step (a random subset of the H;
                            # unbiased for the H-frame loss; null = all H)
val_fraction: 0.1           # episodes held out for validation MSE (best checkpoint kept)
val_windows: 96             # fixed, seeded validation windows (all H frames decoded)
seed: 0
threads: 2                  # torch threads per process (0 = torch default). 2 threads and one variant after
workers: 1                  # the other: a process per variant at 1 thread each left a core idle while 2->18
                            # (2.3x 2->1's epochs) trained on alone; a 2->18 step takes 1.05 s at 2 threads
                            # against 1.9 s at 1 (measured here). workers: processes for the variants (0 = one
                            # per core, at most one per variant; under `accelerate launch` the variants run
                            # one after another, each data-parallel)
