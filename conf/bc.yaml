# Behaviour cloning from 1 or 3 demonstrations (pipelines/stages/bc.py); evaluated by stage bc_eval.
dataset: metaworld_demos        # a robot LeRobot dataset with demo subsets ("1_demo", "3_demos")
camera: observation.images.corner
tasks_1_demo:                   # tasks cloned from the "1_demo" subset (must not be pretraining tasks)
  - button-press-topdown-v3
  - drawer-open-v3
  - door-close-v3
  - plate-slide-v3
  - handle-press-v3
  - window-open-v3
tasks_3_demos:                  # tasks cloned from the "3_demos" subset
  - button-press-topdown-v3
  - drawer-open-v3
  - door-close-v3
  - plate-slide-v3
  - handle-press-v3
  - window-open-v3
seeds: [0]                      # training seeds
methods:                        # name -> backbone; every method sees the same demos and seeds
  scratch:            {backbone: robogpt_cnn, init: null}           # RoboGPT's h, random init
  robogpt_2to1:       {backbone: robogpt_cnn, init: robogpt_2to1}   # h from stage robogpt
  robogpt_2to18:      {backbone: robogpt_cnn, init: robogpt_2to18}
  imagenet_frozen:    {backbone: efficientnet, finetune_from_block: null}  # EfficientNet-Lite0, frozen
  imagenet_finetuned: {backbone: efficientnet, finetune_from_block: 12}    # blocks 12-15 + head trained
idm:                            # the section 7.3 policy: Phi predicts h(x_{t+1}), Omega gives a_t
  enabled: true
  demos: [3]                    # demo counts it is trained and evaluated on
  predictor: robogpt_2to1       # a RoboGPT variant (frozen, with its frozen h)
image_size: 64                  # policy input (frames resized from the demos' 128x128)
efficientnet_input: 64          # EfficientNet-Lite0 input side
proprioception: true            # append hand xyz + gripper opening (obs[:4]), as R3M/VC-1's BC
head_hidden: 512                # backbone -> LayerNorm -> 4-layer MLP (512) -> 4-D action
head_layers: 4
steps: 200                      # gradient steps per policy (batch below; 2 cores: 66 policies in ~20 min);
                                # the paper: ~3,000 epochs
batch_size: 32
lr: 0.001
backbone_lr: 0.0003             # trainable backbone parameters
weight_decay: 0.0001
random_shift: 4                 # pixels of random-shift augmentation (online, or precomputed copies)
aug_copies: 2                   # augmented copies precomputed through a frozen backbone prefix
workers: 0                      # training processes; 0 = one per core
seed_offset: 0
