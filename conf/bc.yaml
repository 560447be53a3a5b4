# Behaviour cloning from 1 or 3 demonstrations (pipelines/stages/bc.py); evaluated by stage bc_eval.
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
workers: 0                      # training processes; 0 = one per core
