# Rendered Metaworld evaluation of the BC checkpoints (pipelines/stages/bc_eval.py).
env_seed: 0               # MT1 seed (the demonstrations' placement list)
first_placement: 10       # evaluation placements first_placement..+episodes-1, disjoint from the demos'
episodes: 30              # evaluation placements per task: every (method, training seed) runs all of them
                          # (sized before the run: at success ~0.6 with ~80% of paired episodes agreeing,
                          # 4 tasks x 3 seeds x 30 = 360 paired episodes give a 95% half-width of ~4-5
                          # points; 10 placements and 1 seed gave +-10)
max_steps: 500            # Metaworld's episode limit
time_limit_factor: 1.5    # end an episode at this x the task's longest expert demonstration (capped at
                          # max_steps); null = always max_steps (the paper profile). 2 cores render
                          # ~70 frames/s per process, so 500-step failures would dominate the stage
lockstep: 10              # episodes of one job stepped together (the policy sees a batch)
workers: 0                # processes; 0 = one per core
bootstrap: 2000           # resamples for the 95% intervals
bootstrap_seed: 0
ci_level: 0.95
comparisons:              # paired differences a - b (bc_success_diff.demos_<n>.<a>_vs_<b>)
  demos_3:
    - [robogpt_2to18, scratch]                  # the headline: does RoboGPT pretraining help?
    - [robogpt_2to18, imagenet_finetuned]       # ... against an ImageNet backbone
    - [robogpt_2to18, proprio_only]             # how much the images matter
    - [scratch, proprio_only]
    - [robogpt_2to18, robogpt_2to18_noproprio]  # how much proprioception matters
  demos_1:
    - [robogpt_2to18, scratch]
    - [robogpt_2to18, proprio_only]
video_task: null          # task whose first evaluation episode is saved per method (null = first task)
video_demos: [1, 3]       # demo counts whose policies get a video
video_fps: 30
