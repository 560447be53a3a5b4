# Rendered Metaworld evaluation of the BC checkpoints (pipelines/stages/bc_eval.py).
env_seed: 0               # MT1 seed (the demonstrations' placement list)
first_placement: 10       # evaluation placements first_placement..+episodes-1, disjoint from the demos'
episodes: 10              # evaluation placements per task: every (method, training seed) runs all of them.
                          # Sized to the 180-minute budget of the whole default `dvc repro` on 2 cores:
                          # 6 tasks x 3 seeds x 10 = 180 paired episodes per method, ~20 min of renders
                          # (30 placements, 540 episodes, took 93 min with the fine-tuned protocol and gave
                          # half-widths 0.056-0.092; 180 episodes widen them by sqrt(3) to ~0.10-0.16).
                          # The paper profile runs 25 placements of 500 steps
max_steps: 500            # Metaworld's episode limit
time_limit_factor: 1.5    # end an episode at this x the task's longest expert demonstration (capped at
                          # max_steps); null = always max_steps (the paper profile). 2 cores render
                          # ~48 frames/s per process, so 500-step failures would dominate the stage
methods:                  # protocol -> the trained methods (conf/bc.yaml protocols) that are evaluated; null = all
  frozen: null            # that stage bc trains (conf/bc.yaml demos_methods); a list evaluates some of them
  finetuned: null
lockstep: 10              # episodes of one job stepped together (the policy sees a batch)
workers: 0                # processes; 0 = one per core
bootstrap: 2000           # resamples for the 95% intervals
bootstrap_seed: 0
ci_level: 0.95
comparisons:              # paired differences a - b per protocol and demo count (a protocol with no trained
                          # method is skipped): bc_success_diff.demos_<n>.<a>_vs_<b>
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
