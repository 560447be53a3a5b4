# Scripted-expert demonstrations recorded from Metaworld 3.1.1 (the embedded default robot corpus).
tasks:                    # Metaworld v3 task names; sentences come from conf/metaworld_tasks.yaml
  - assembly-v3
  - bin-picking-v3
  - button-press-topdown-v3
  - drawer-open-v3
  - hammer-v3
  - door-close-v3
  - window-open-v3
  - faucet-open-v3
  - plate-slide-v3
  - reach-v3
  - coffee-push-v3
  - handle-press-v3
episodes_per_task: 6      # expert episodes attempted per task (placements 0..N-1 of the MT1 task list)
env_seed: 0               # MT1 seed: fixes the 50 object/goal placements of each task
max_steps: 500            # Metaworld's episode limit
steps_after_success: 10   # keep recording this many steps after the first success, then stop
cameras: [corner]         # any of topview, corner, corner2, corner3, corner4, behindGripper, gripperPOV
image_size: [128, 128]    # [height, width] of every rendered camera
fps: 30                   # the LeRobot dataset's frame rate (Metaworld runs at 80 Hz sim, 12.5 ms frame skip 5)
keep_failed: false        # failed expert episodes are dropped and counted unless true
workers: 0                # processes; 0 = one per available core
vcodec: h264              # LeRobot video codec: h264 | libsvtav1 | hevc
crf: 18                   # codec quality (lower is better)
subsets:                  # named, seeded selections of episode indices per task, stored with the dataset
  seed: 0
  demos: [1, 3]           # writes "1_demo" and "3_demos"; "1_demo" is a subset of "3_demos"
