# The efm pipeline. Stage paths come from conf/paths.yaml; settings from conf/<stage>.yaml plus the
# active profile (conf/profile.yaml). Run with ./run.sh repro (or `dvc repro` inside .venv).
vars:
  - conf/paths.yaml
  - conf/human_corpus.yaml:input
  - conf/embeddings.yaml:datasets

stages:
  metaworld_demos:
    cmd: efm stage metaworld_demos
    deps:
      - pipelines/metaworld_demos.py
      - pipelines/metaworld_env.py
      - pipelines/lerobot_writer.py
      - pipelines/demo_subsets.py
      - conf/metaworld_tasks.yaml
    params:
      - conf/profile.yaml:
          - profile
      - conf/metaworld_demos.yaml:
      - conf/profiles/smoke.yaml:
          - metaworld_demos
      - conf/profiles/paper.yaml:
          - metaworld_demos
    outs:
      - ${paths.datasets}/metaworld_demos

  procedural_corpus:
    cmd: efm stage procedural_corpus
    deps:
      - pipelines/procedural_corpus.py
      - pipelines/procedural_scenes.py
    params:
      - conf/profile.yaml:
          - profile
      - conf/procedural_corpus.yaml:
      - conf/profiles/smoke.yaml:
          - procedural_corpus
      - conf/profiles/paper.yaml:
          - procedural_corpus
    outs:
      - ${paths.procedural_corpus}

  human_corpus:
    cmd: efm stage human_corpus
    deps:
      - pipelines/human_corpus.py
      - pipelines/ingest/youcook2.py
      - pipelines/ingest/ssv2.py
      - pipelines/ingest/video_frames.py
      - pipelines/ingest/sharded.py
      - pipelines/shards.py
      - pipelines/ingest/common.py
      - pipelines/lerobot_writer.py
      - ${input.annotations}
      - ${input.video_dir}
    params:
      - conf/profile.yaml:
          - profile
      - conf/human_corpus.yaml:
      - conf/profiles/smoke.yaml:
          - human_corpus
      - conf/profiles/paper.yaml:
          - human_corpus
    outs:
      - ${paths.datasets}/human_corpus

  chess_openings:
    cmd: efm stage chess_openings
    deps:
      - pipelines/ingest/chess_openings.py
      - pipelines/ingest/chess_board.py
      - pipelines/ingest/common.py
      - pipelines/lerobot_writer.py
    params:
      - conf/profile.yaml:
          - profile
      - conf/chess_openings.yaml:
      - conf/profiles/smoke.yaml:
          - chess_openings
      - conf/profiles/paper.yaml:
          - chess_openings
    outs:
      - ${paths.datasets}/chess_openings

  embeddings:
    foreach: ${datasets}
    do:
      cmd: efm stage embeddings --item ${item}
      deps:
        - pipelines/embeddings.py
        - models/encoders.py
        - ${paths.datasets}/${item}
      params:
        - conf/profile.yaml:
            - profile
        - conf/embeddings.yaml:
        - conf/profiles/smoke.yaml:
            - embeddings
        - conf/profiles/paper.yaml:
            - embeddings
      outs:
        - ${paths.embeddings}/${item}

  soft_dtw_bench:
    cmd: efm stage soft_dtw_bench
    deps:
      - pipelines/soft_dtw_bench.py
      - models/soft_dtw.py
    params:
      - conf/profile.yaml:
          - profile
      - conf/soft_dtw_bench.yaml:
      - conf/profiles/smoke.yaml:
          - soft_dtw_bench
    metrics:
      - ${paths.soft_dtw_bench}:
          cache: false

  sherlock:
    cmd: efm stage sherlock
    deps:
      - pipelines/sherlock.py
      - pipelines/sherlock_figures.py
      - pipelines/event_data.py
      - pipelines/segmentation_metrics.py
      - models/sherlock.py
      - models/train_engine.py
      - models/checkpoint_io.py
      - models/sherlock_training.py
      - models/segmentation_baselines.py
      - models/soft_dtw.py
      - ${paths.datasets}/human_corpus
      - ${paths.datasets}/chess_openings
      - ${paths.embeddings}/human_corpus
      - ${paths.embeddings}/chess_openings
    params:
      - conf/profile.yaml:
          - profile
      - conf/sherlock.yaml:
      - conf/profiles/smoke.yaml:
          - sherlock
      - conf/profiles/paper.yaml:
          - sherlock
    outs:
      - ${paths.checkpoints}/sherlock
    metrics:
      - ${paths.sherlock}/metrics.json:
          cache: false
    plots:
      - ${paths.sherlock}/timelines_human_corpus.png:
          cache: false
      - ${paths.sherlock}/timelines_chess_openings.png:
          cache: false
      - ${paths.sherlock}/tsne_low_events_human_corpus.png:
          cache: false
      - ${paths.sherlock}/tsne_low_events_chess_openings.png:
          cache: false

  metaworld_videos:
    cmd: efm stage metaworld_videos
    deps:
      - pipelines/metaworld_videos.py
      - pipelines/metaworld_demos.py
      - pipelines/metaworld_env.py
      - pipelines/lerobot_writer.py
      - conf/metaworld_tasks.yaml
    params:
      - conf/profile.yaml:
          - profile
      - conf/metaworld_videos.yaml:
      - conf/bc.yaml:
          - tasks_1_demo
          - tasks_3_demos
      - conf/profiles/smoke.yaml:
          - metaworld_videos
      - conf/profiles/paper.yaml:
          - metaworld_videos
    outs:
      - ${paths.datasets}/metaworld_videos

  robogpt:
    cmd: efm stage robogpt
    deps:
      - pipelines/robogpt.py
      - pipelines/episode_arrays.py
      - models/robogpt.py
      - models/train_engine.py
      - models/robogpt_training.py
      - models/checkpoint_io.py
      - models/encoders.py
      - ${paths.datasets}/metaworld_videos
    params:
      - conf/profile.yaml:
          - profile
      - conf/robogpt.yaml:
      - conf/profiles/smoke.yaml:
          - robogpt
      - conf/profiles/paper.yaml:
          - robogpt
    outs:
      - ${paths.checkpoints}/robogpt
    metrics:
      - ${paths.robogpt}/metrics.json:
          cache: false
    plots:
      - ${paths.robogpt}/curve_robogpt_2to1.csv:
          cache: false
          x: epoch
          y: val_mse
          title: RoboGPT 2 in 1 out, pixel MSE
      - ${paths.robogpt}/curve_robogpt_2to18.csv:
          cache: false
          x: epoch
          y: val_mse
          title: RoboGPT 2 in 18 out, pixel MSE
      - ${paths.robogpt}/samples_robogpt_2to1.png:
          cache: false
      - ${paths.robogpt}/samples_robogpt_2to18.png:
          cache: false

  bc:
    cmd: efm stage bc
    deps:
      - pipelines/bc.py
      - pipelines/episode_arrays.py
      - pipelines/demo_subsets.py
      - models/bc_policy.py
      - models/train_engine.py
      - models/bc_training.py
      - models/robogpt.py
      - models/policy_runner.py
      - models/checkpoint_io.py
      - ${paths.datasets}/metaworld_demos
      - ${paths.checkpoints}/robogpt
    params:
      - conf/profile.yaml:
          - profile
      - conf/bc.yaml:
      - conf/robogpt.yaml:
          - model
      - conf/profiles/smoke.yaml:
          - bc
      - conf/profiles/paper.yaml:
          - bc
    outs:
      - ${paths.checkpoints}/bc
    metrics:
      - ${paths.bc}/train.json:
          cache: false

  bc_eval:
    cmd: efm stage bc_eval
    deps:
      - pipelines/bc_eval.py
      - pipelines/bc_figures.py
      - pipelines/metaworld_eval.py
      - pipelines/shards.py
      - pipelines/metaworld_env.py
      - models/policy_runner.py
      - ${paths.checkpoints}/bc
      - ${paths.datasets}/metaworld_demos
    params:
      - conf/profile.yaml:
          - profile
      - conf/bc_eval.yaml:
      - conf/bc.yaml:
      - conf/profiles/smoke.yaml:
          - bc_eval
      - conf/profiles/paper.yaml:
          - bc_eval
    outs:
      - ${paths.bc_eval}/runs:
          cache: false
      - ${paths.bc_eval}/videos:
          cache: false
      - ${paths.bc_eval}/per_episode.csv:
          cache: false
    metrics:
      - ${paths.bc_eval}/metrics.json:
          cache: false
    plots:
      - ${paths.bc_eval}/per_task.csv:
          cache: false
          template: bar_horizontal
          x: success
          y: task
      - ${paths.bc_eval}/success.png:
          cache: false
      - ${paths.bc_eval}/per_task.png:
          cache: false

  eval_bench:
    cmd: efm stage eval_bench
    deps:
      - pipelines/eval_bench.py
      - pipelines/metaworld_eval.py
      - pipelines/shards.py
      - pipelines/metaworld_env.py
      - models/policy_runner.py
      - ${paths.checkpoints}/bc
    params:
      - conf/profile.yaml:
          - profile
      - conf/eval_bench.yaml:
      - conf/profiles/smoke.yaml:
          - eval_bench
    metrics:
      - ${paths.eval_bench}:
          cache: false

  report:
    cmd: efm stage report
    deps:
      - pipelines/report.py
      - pipelines/report_sections.py
      - pipelines/report_html.py
      - pipelines/inspect/summary.py
      - pipelines/inspect/v3_layout.py
      - ${paths.datasets}/metaworld_demos
      - ${paths.datasets}/metaworld_videos
      - ${paths.datasets}/human_corpus
      - ${paths.datasets}/chess_openings
      - ${paths.soft_dtw_bench}
      - ${paths.sherlock}/metrics.json
      - ${paths.sherlock}/timelines_human_corpus.png
      - ${paths.sherlock}/timelines_chess_openings.png
      - ${paths.sherlock}/tsne_low_events_human_corpus.png
      - ${paths.sherlock}/tsne_low_events_chess_openings.png
      - ${paths.bc_eval}/metrics.json
      - ${paths.bc_eval}/per_task.csv
      - ${paths.bc_eval}/success.png
      - ${paths.bc_eval}/per_task.png
      - ${paths.bc_eval}/videos
      - ${paths.robogpt}/metrics.json
      - ${paths.robogpt}/curve_robogpt_2to1.csv
      - ${paths.robogpt}/curve_robogpt_2to18.csv
      - ${paths.eval_bench}
      - ${paths.video2skill}/metrics.json
      - ${paths.video2skill}/dynamics_rmse.png
      - ${paths.video2skill}/tsne.png
      - ${paths.video2skill}/videos
    params:
      - conf/profile.yaml:
          - profile
      - conf/report.yaml:
    outs:
      - ${paths.report}:
          cache: false

  video2skill:
    cmd: efm stage video2skill
    deps:
      - pipelines/video2skill.py
      - pipelines/video2skill_eval.py
      - pipelines/video2skill_zero_shot.py
      - pipelines/robot_windows.py
      - pipelines/event_data.py
      - pipelines/metaworld_env.py
      - pipelines/inspect/v3_layout.py
      - models/video2skill.py
      - models/video2skill_training.py
      - models/dynamics_baselines.py
      - models/train_engine.py
      - models/checkpoint_io.py
      - models/sherlock.py
      - models/sherlock_training.py
      - models/soft_dtw.py
      - ${paths.datasets}/metaworld_demos
      - ${paths.datasets}/human_corpus
      - ${paths.embeddings}/human_corpus
    params:
      - conf/profile.yaml:
          - profile
      - conf/video2skill.yaml:
      - conf/profiles/smoke.yaml:
          - video2skill
      - conf/profiles/paper.yaml:
          - video2skill
    outs:
      - ${paths.checkpoints}/video2skill
      - ${paths.video2skill}/videos:
          cache: false
      - ${paths.video2skill}/analogies.csv:
          cache: false
    metrics:
      - ${paths.video2skill}/metrics.json:
          cache: false
    plots:
      - ${paths.video2skill}/dynamics_rmse.png:
          cache: false
      - ${paths.video2skill}/tsne.png:
          cache: false
