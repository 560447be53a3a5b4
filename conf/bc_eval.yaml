# Rendered Metaworld evaluation of the BC checkpoints (pipelines/stages/bc_eval.py).
env_seed: 0               # MT1 seed (the demonstrations' placement list)
first_placement: 10       # evaluation placements first_placement..+episodes-1, disjoint from the demos'
episodes: 30              # evaluation placements per task: every (method, training seed) runs all of them
                          # (sized before the run: the last run's 3-demo differences, 4 tasks x 3 seeds x
                          # 30 = 360 paired episodes, had half-widths 0.036-0.075 at 76-93% agreement;
                          # 6 tasks x 3 seeds x 30 = 540 shrink them by sqrt(540/360) = 1.22 to ~0.03-0.06,
                          # the two ceiling tasks door-close and handle-press adding agreement)
max_steps: 500            # Metaworld's episode limit
time_limit_factor: 1.5    # end an episode at this x the task's longest expert demonstration (capped at
                          # max_steps); null = always max_steps (the paper profile). 2 cores render
                          # ~48 frames/s per process, so 500-step failures would dominate the stage
methods:                  # protocol -> the trained methods (conf/bc.yaml protocols) that are evaluated; null = all.
  frozen: [robogpt_2to18, imagenet, random, proprio_only]  # 2 cores render ~48 frames/s per process (one
  finetuned: null         # llvmpipe thread each): 5 rendered methods x 540 episodes fit; robogpt_2to1 frozen
                          # is trained (and probed) here but evaluated in the paper profile
lockstep: 10              # episodes of one job stepped together (the policy sees a batch)
workers: 0                # processes; 0 = one per core
bootstrap: 2000           # resamples for the 95% intervals
bootstrap_seed: 0
ci_level: 0.95
comparisons:              # paired differences a - b per protocol and demo count: bc_success_diff.demos_<n>.<a>_vs_<b>
  frozen:                 # (fine-tuned), bc_success_diff.frozen.demos_<n>.<a>_vs_<b> (frozen)
    demos_3:
      - [robogpt_2to18, imagenet]       # does pretraining on robot video beat ImageNet features?
      - [robogpt_2to18, random]         # ... beat the same network at random init?
      - [robogpt_2to18, proprio_only]   # how much the images matter
      - [random, proprio_only]
  finetuned:
    demos_3:
      - [robogpt_2to18, scratch]        # the headline of the fine-tuned protocol
      - [robogpt_2to18, proprio_only]
      - [scratch, proprio_only]
video_task: null          # task whose first evaluation episode is saved per method (null = first task)
video_demos: [1, 3]       # demo counts whose policies get a video
video_fps: 30
