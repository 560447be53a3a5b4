# Behaviour cloning from 1 or 3 demonstrations (pipelines/stages/bc.py); evaluated by stage bc_eval.
dataset: metaworld_demos        # a robot LeRobot dataset with demo subsets ("1_demo", "3_demos")
camera: observation.images.corner
tasks_1_demo:                   # tasks cloned from the "1_demo" subset (must not be pretraining tasks)
  - button-press-topdown-v3
  - door-close-v3
  - drawer-open-v3
  - handle-press-v3
  - plate-slide-v3
  - window-open-v3
tasks_3_demos:                  # tasks cloned from the "3_demos" subset: the 6 of metaworld_demos' 12
  - button-press-topdown-v3     # tasks that metaworld_videos does not pretrain on (the 7th, reach-v3,
  - door-close-v3               # is left out: 2 cores render 6 tasks' episodes within the budget)
  - drawer-open-v3
  - handle-press-v3
  - plate-slide-v3
  - window-open-v3
seeds: [0, 1, 2, 3]             # training seeds (every method trains on the same seeds and demos)
protocols:                      # protocol -> method -> backbone; every method sees the same demos and seeds
  frozen:                       # the field's protocol (R3M, VC-1, Voltron, MVP): the encoder frozen, its
                                # features of every demo frame cached by stage bc_features, a head trained
    robogpt_2to18: {backbone: robogpt_cnn, init: robogpt_2to18}   # h from stage robogpt (2 -> 18)
    robogpt_2to1:  {backbone: robogpt_cnn, init: robogpt_2to1}    # h from stage robogpt (2 -> 1)
    imagenet:      {backbone: efficientnet}                       # EfficientNet-Lite0, ImageNet weights
    random:        {backbone: robogpt_cnn, init: null}            # RoboGPT's h at its seeded random init
    proprio_only:  {backbone: none}                               # no image: hand xyz + gripper only
  finetuned:                    # end to end from the demos (the backbone's last stages trained)
    robogpt_2to18: {backbone: robogpt_cnn, init: robogpt_2to18}
    scratch:       {backbone: robogpt_cnn, init: null}            # the same network from random init
    proprio_only:  {backbone: none}                               # the same policy as frozen's (no image)
  # the paper profile adds imagenet_finetuned {backbone: efficientnet, finetune_from_block: 15},
  # robogpt_2to18_noproprio {..., proprio: false}: 2 cores cannot render their episodes too
demos_methods:                  # protocol -> demo count -> methods (null = all, [] = none). The default
  frozen:                       # clones the frozen protocol's headline methods from 1 and from 3 demos,
    demos_1: [robogpt_2to18, imagenet, random, proprio_only]   # and RoboGPT 2->1 at 3 demos for stage
    demos_3: [robogpt_2to18, robogpt_2to1, imagenet, random, proprio_only]  # bc_gate (not rolled out:
  finetuned: {demos_1: [], demos_3: []}  # conf/bc_eval.yaml methods). The paper profile adds the
                                # fine-tuned protocol (the thesis's) and more tasks
idm:                            # the section 7.3 policy: Phi predicts h(x_{t+1}), Omega gives a_t
  enabled: false                # the paper profile (it pairs consecutive frames: RoboGPT frame_stride 1)
  demos: [3]                    # demo counts it is trained and evaluated on
  predictor: robogpt_2to1       # a RoboGPT variant (frozen, with its frozen h)
image_size: 64                  # policy input (frames resized from the demos' 128x128)
efficientnet_input: 128         # EfficientNet-Lite0 input side (the demos' full resolution)
cnn_frozen_stages: 4            # fine-tuned RoboGPT-CNN backbones (scratch and pretrained alike) keep their 4
                                # conv stages (1.17M parameters) at initialisation and train h's last layer,
                                # the projection to the 256-D embedding (1.05M), with the MLP: 33 ms a step
                                # on one core here, against 154 ms training conv stage 4 too and 279 ms
                                # stages 3-4 (measured, batch 32); the paper profile trains all 4: 0
proprioception: true            # append hand xyz + gripper opening (obs[:4]), as R3M/VC-1's BC (a method's
                                # `proprio: false` drops it)
proprio_std_floor: 0.05         # normalisation: each proprioception dimension's demo std, at least this
                                # (5 cm of hand travel, 5% of the gripper's range). A dimension constant in
                                # the demos (handle-press's gripper reads 1.0 throughout) would otherwise be
                                # scaled by 1/0.01, and a held-out 0.96 would reach the head as -4
head_hidden: 512                # backbone -> LayerNorm -> 4-layer MLP (512) -> 4-D action
head_layers: 4
steps:                          # gradient steps per policy: at most `max`, stopping at the training-loss
  frozen:                       # plateau: `patience` blocks of `block` steps in a row whose mean loss is not
    max: 4000                   # below the best block's by min_delta x the first block's loss (the curve
    block: 100                  # has flattened on its own scale). The plateau is the stopping rule, never
    patience: 3                 # evaluation success; each policy's stop step and reason go to
    min_delta: 0.01             # reports/bc/train.json
  finetuned:
    max: 1500
    block: 100
    patience: 3
    min_delta: 0.01
lr_schedule: constant             # constant | cosine (to 0 at steps.max); constant: the plateau is the loss's, not the schedule's
batch_size: 32
lr: 0.001
backbone_lr: 0.0003             # trainable backbone parameters
weight_decay: 0.0001
random_shift: 4                 # pixels of random-shift augmentation (online, or precomputed copies)
aug_copies: 4                   # augmented copies precomputed through a frozen backbone prefix
workers: 0                      # training processes; 0 = one per core
seed_offset: 0
