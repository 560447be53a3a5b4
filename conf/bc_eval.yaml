# Rendered Metaworld evaluation of the BC checkpoints (pipelines/stages/bc_eval.py).
env_seed: 0               # MT1 seed (the demonstrations' placement list)
first_placement: 10       # evaluation placements first_placement..+episodes-1, disjoint from the demos'
episodes: 14              # evaluation placements per task: every (method, training seed) runs all of them:
                          # tasks x seeds (conf/shared.yaml bc_tasks, bc_grid.seeds) x episodes paired episodes
                          # per difference and demo count; `power` plans the half-width that gives (the paper
                          # profile: 25 placements of 500 steps, 10 seeds)
power:                    # the sizing, computed and logged before any rollout (metrics.json protocol.power)
  planning_sd: 0.68       # sd of a paired per-episode success difference as the hierarchical bootstrap sees
                          # it (a half-width h from n paired episodes gives h * sqrt(n) / 1.96)
  target_half_width: 0.06 # the default's target; 1.96 * planning_sd / sqrt(n) <= target needs n >= 494 here
max_steps: 500            # Metaworld's episode limit
time_limit_factor: 1.5    # end an episode at this x the task's longest expert demonstration (capped at
                          # max_steps); null = always max_steps (the paper profile). On 2 cores,
                          # 500-step failures would dominate the stage
methods:                  # protocol -> the trained methods (conf/shared.yaml bc_grid.protocols) that are
                          # evaluated; null = all
  frozen: [robogpt_2to18, imagenet, random, proprio_only]   # (robogpt_2to1 is trained for stage bc_gate only)
  finetuned: null
lockstep: 10              # episodes of one job stepped together (the policy sees a batch)
workers: 0                # processes; 0 = one per core
bootstrap: 2000           # resamples for the 95% intervals
bootstrap_seed: 0
ci_level: 0.95
comparisons:              # paired differences a - b per protocol and demo count (a protocol with no trained
                          # method is skipped): bc_success_diff.demos_<n>.<a>_vs_<b>
  frozen:                 # (fine-tuned), bc_success_diff.frozen.demos_<n>.<a>_vs_<b> (frozen)
    demos_1:
      - [robogpt_2to18, imagenet]
      - [robogpt_2to18, random]
      - [robogpt_2to18, proprio_only]
      - [random, proprio_only]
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
