# Behaviour cloning from 1 or 3 demonstrations (pipelines/stages/bc.py); evaluated by stage bc_eval.
dataset: metaworld_demos        # a robot LeRobot dataset with demo subsets ("1_demo", "3_demos")
camera: observation.images.corner
tasks_1_demo:                   # tasks cloned from the "1_demo" subset (must not be pretraining tasks).
  - button-press-topdown-v3     # door-close-v3 and handle-press-v3 are left to the paper profile: every
  - drawer-open-v3              # method, the 1-demo ones included, succeeded on 0.98 and 0.88 of their
  - plate-slide-v3              # episodes in the earlier 10-placement evaluation, so on 2 cores their
  - window-open-v3              # episodes are spent on tasks where methods can differ
tasks_3_demos:                  # tasks cloned from the "3_demos" subset
  - button-press-topdown-v3
  - drawer-open-v3
  - plate-slide-v3
  - window-open-v3
seeds: [0, 1, 2]                # training seeds (every method trains on the same seeds and demos)
methods:                        # name -> backbone; every method sees the same demos and seeds
  scratch:            {backbone: robogpt_cnn, init: null}           # RoboGPT's h, random init
  robogpt_2to18:      {backbone: robogpt_cnn, init: robogpt_2to18}  # h from stage robogpt
  imagenet_finetuned: {backbone: efficientnet, finetune_from_block: 15}  # EfficientNet-Lite0: block 15,
                                                                    # the head conv and the MLP trained
  robogpt_2to18_noproprio: {backbone: robogpt_cnn, init: robogpt_2to18, proprio: false}  # images only
  proprio_only:       {backbone: none}                              # no image: hand xyz + gripper only
  # the paper profile adds robogpt_2to1, imagenet_frozen and scratch_noproprio (2 cores cannot render
  # their episodes too)
demos_methods:                  # methods per demo count (null = all); 1 demo: the headline backbones
  demos_1: [scratch, robogpt_2to18, proprio_only]
  demos_3: null
idm:                            # the section 7.3 policy: Phi predicts h(x_{t+1}), Omega gives a_t
  enabled: false                # the paper profile (it pairs consecutive frames: RoboGPT frame_stride 1)
  demos: [3]                    # demo counts it is trained and evaluated on
  predictor: robogpt_2to1       # a RoboGPT variant (frozen, with its frozen h)
image_size: 64                  # policy input (frames resized from the demos' 128x128)
efficientnet_input: 128         # EfficientNet-Lite0 input side (the demos' full resolution)
cnn_frozen_stages: 2            # RoboGPT-CNN backbones (scratch and pretrained alike) keep their first 2 of
                                # 4 conv stages at initialisation and train stages 3-4 + the MLP: a 2.2x
                                # cheaper step on 2 cores (the paper profile trains all 4: 0)
proprioception: true            # append hand xyz + gripper opening (obs[:4]), as R3M/VC-1's BC (a method's
                                # `proprio: false` drops it)
head_hidden: 512                # backbone -> LayerNorm -> 4-layer MLP (512) -> 4-D action
head_layers: 4
steps:                          # gradient steps per policy, the learning rates decaying to 0 (cosine);
  demos_1: 200                  # chosen from the training-loss curves (reports/bc/curves), not from
  demos_3: 400                  # evaluation; the paper: ~3,000 epochs
lr_schedule: cosine
batch_size: 32
lr: 0.001
backbone_lr: 0.0003             # trainable backbone parameters
weight_decay: 0.0001
random_shift: 4                 # pixels of random-shift augmentation (online, or precomputed copies)
aug_copies: 4                   # augmented copies precomputed through a frozen backbone prefix
workers: 0                      # training processes; 0 = one per core
seed_offset: 0
