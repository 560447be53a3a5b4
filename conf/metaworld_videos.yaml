# Action-free rendered Metaworld videos (RoboGPT pretraining). Tasks must not be BC tasks (conf/shared.yaml
# bc_tasks).
tasks:
  - assembly-v3
  - bin-picking-v3
  - hammer-v3
  - faucet-open-v3
  - coffee-push-v3
  - drawer-close-v3
  - button-press-v3
  - door-open-v3
  - window-close-v3
  - lever-pull-v3
  - push-v3
  - handle-pull-v3
episodes_per_task: 8      # expert episodes per task (placements 0..N-1 of the MT1 task list)
env_seed: 0               # MT1 seed: fixes the 50 object/goal placements of each task
max_steps: 500            # Metaworld's episode limit
steps_after_success: 10   # keep recording this many steps after the first success
cameras: [corner]         # the camera the behaviour-cloning demonstrations use
image_size: [128, 128]    # [height, width]
fps: 30
keep_failed: false        # failed expert episodes are dropped
workers: 0                # processes; 0 = one per available core
vcodec: h264
crf: 18
subsets: null             # no demo subsets: this dataset is for pretraining only
