# Rendered Metaworld evaluation of the BC checkpoints (pipelines/stages/bc_eval.py).
env_seed: 0               # MT1 seed (the demonstrations' placement list)
first_placement: 10       # evaluation placements first_placement..+episodes-1, disjoint from the demos'
episodes: 10              # evaluation episodes per (task, demos, method, training seed)
max_steps: 500            # Metaworld's episode limit
time_limit_factor: 1.5    # end an episode at this x the task's longest expert demonstration (capped at
                          # max_steps); null = always max_steps (the paper profile). 2 cores render
                          # ~70 frames/s per process, so 500-step failures would dominate the stage
lockstep: 5               # episodes of one job stepped together (the policy sees a batch)
workers: 0                # processes; 0 = one per core
bootstrap: 2000           # resamples for the 95% intervals
bootstrap_seed: 0
ci_level: 0.95
video_task: null          # task whose first evaluation episode is saved per method (null = first task)
video_demos: [1, 3]       # demo counts whose policies get a video
video_fps: 30
