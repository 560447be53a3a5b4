# RoboGPT pretraining (pipelines/evaluation/robogpt_pretraining.py): language-conditioned future prediction
# on video. The architecture is conf/shared.yaml robogpt_model (the BC policies build the same backbone).
dataset: metaworld_videos   # any video dataset in conf/paths.yaml (e.g. an ingested ssv2 dataset)
camera: null                # video feature; null = the dataset's first camera
text_encoder: minilm        # instruction embeddings (models/encoders.py)
variants:                   # name -> RoboGPTConfig fields changed from robogpt_model; names are the BC backbones' init
  robogpt_2to1: {n_future: 1}
  robogpt_2to18: {n_future: 18}
                            # (the paper profile adds robogpt_2to18_pixel, the earlier pixel objective)
random_shift: 4             # pixels of random-shift augmentation of every training frame (each its own;
                            # the BC policies train with the same 4)
frame_stride: 2             # frames between the K inputs and between the H targets (30 fps videos: 2 =
                            # 15 fps, so consecutive targets differ by more than sub-pixel motion)
horizon_weighting: copy_last  # each horizon's loss divided by copy-last-frame's MSE there (mean weight
                            # 1): the near horizons, where copying is hard to beat, are not outweighed by
                            # the far ones, whose raw errors are much larger | null: plain MSE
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
threads: 2                  # torch threads per process (0 = torch default)
workers: 1                  # processes for the variants (0 = one per core, at most one per variant; under
                            # `accelerate launch` the variants run one after another, each data-parallel).
                            # 1 with 2 threads: the variants train one after the other on both cores, so
                            # none waits alone on one core for the longer 2->18 run
