# The efm pipeline. Stage paths come from conf/paths.yaml; settings from conf/<stage>.yaml plus the
# active profile's overlay, conf/profiles/${profile}.yaml (the profile is named in conf/profile.yaml;
# only that overlay is tracked, so editing another profile leaves these stages up to date).
# deps: every project module the stage module imports (transitively, tests/test_dvc_deps.py checks
# it), the conf files it reads, and its input data. Run with ./run.sh repro (or `dvc repro` in .venv).
vars:
  - conf/paths.yaml
  - conf/profile.yaml
  - conf/human_corpus.yaml:input
  - conf/embeddings.yaml:datasets
stages:
  metaworld_demos:
    cmd: efm stage metaworld_demos
    deps:
      - models/core/atomic_io.py
      - pipelines/config.py
      - pipelines/data/demo_subsets.py
      - pipelines/data/fidelity.py
      - pipelines/data/heap_zeroing.py
      - pipelines/data/lerobot_writer.py
      - pipelines/data/provenance.py
      - pipelines/data/v3_layout.py
      - pipelines/evaluation/expert_demos.py
      - pipelines/evaluation/metaworld_env.py
      - pipelines/job_pool.py
      - pipelines/stages/metaworld_demos.py
      - conf/metaworld_tasks.yaml
    params:
      - conf/profile.yaml:
          - profile
      - conf/metaworld_demos.yaml:
      - conf/profiles/${profile}.yaml:
          - metaworld_demos
    outs:
      - ${paths.datasets}/metaworld_demos

  procedural_corpus:
    cmd: efm stage procedural_corpus
    deps:
      - models/core/atomic_io.py
      - pipelines/config.py
      - pipelines/data/heap_zeroing.py
      - pipelines/data/procedural_corpus.py
      - pipelines/data/procedural_recipes.py
      - pipelines/data/procedural_scenes.py
      - pipelines/data/procedural_videos.py
      - pipelines/job_pool.py
      - pipelines/stages/procedural_corpus.py
    params:
      - conf/profile.yaml:
          - profile
      - conf/procedural_corpus.yaml:
      - conf/profiles/${profile}.yaml:
          - procedural_corpus
    outs:
      - ${paths.procedural_corpus}

  human_corpus:
    cmd: efm stage human_corpus
    deps:
      - models/core/atomic_io.py
      - pipelines/config.py
      - pipelines/data/fidelity.py
      - pipelines/data/heap_zeroing.py
      - pipelines/data/lerobot_writer.py
      - pipelines/data/provenance.py
      - pipelines/data/shards.py
      - pipelines/data/v3_layout.py
      - pipelines/ingest/chess_board.py
      - pipelines/ingest/chess_openings.py
      - pipelines/ingest/common.py
      - pipelines/ingest/d4rl.py
      - pipelines/ingest/mcap_logs.py
      - pipelines/ingest/minari_dir.py
      - pipelines/ingest/sharded.py
      - pipelines/ingest/ssv2.py
      - pipelines/ingest/video_frames.py
      - pipelines/ingest/youcook2.py
      - pipelines/job_pool.py
      - pipelines/stages/human_corpus.py
      - ${input.annotations}
      - ${input.video_dir}
    params:
      - conf/profile.yaml:
          - profile
      - conf/human_corpus.yaml:
      - conf/profiles/${profile}.yaml:
          - human_corpus
    outs:
      - ${paths.datasets}/human_corpus

  chess_openings:
    cmd: efm stage chess_openings
    deps:
      - models/core/atomic_io.py
      - pipelines/config.py
      - pipelines/data/fidelity.py
      - pipelines/data/heap_zeroing.py
      - pipelines/data/lerobot_writer.py
      - pipelines/data/provenance.py
      - pipelines/data/shards.py
      - pipelines/data/v3_layout.py
      - pipelines/ingest/chess_board.py
      - pipelines/ingest/chess_openings.py
      - pipelines/ingest/common.py
      - pipelines/stages/chess_openings.py
    params:
      - conf/profile.yaml:
          - profile
      - conf/chess_openings.yaml:
      - conf/profiles/${profile}.yaml:
          - chess_openings
    outs:
      - ${paths.datasets}/chess_openings

  embeddings:
    foreach: ${datasets}
    do:
      cmd: efm stage embeddings --item ${item}
      deps:
        - models/core/atomic_io.py
        - models/encoders.py
        - pipelines/config.py
        - pipelines/data/embeddings.py
        - pipelines/data/fidelity.py
        - pipelines/data/lerobot_writer.py
        - pipelines/data/v3_layout.py
        - pipelines/stages/embeddings.py
        - ${paths.datasets}/${item}
      params:
        - conf/profile.yaml:
            - profile
        - conf/embeddings.yaml:
        - conf/profiles/${profile}.yaml:
            - embeddings
      outs:
        - ${paths.embeddings}/${item}

  soft_dtw_bench:
    cmd: efm stage soft_dtw_bench
    deps:
      - models/core/atomic_io.py
      - models/core/soft_dtw.py
      - pipelines/config.py
      - pipelines/evaluation/soft_dtw_timing.py
      - pipelines/run_timings.py
      - pipelines/stages/soft_dtw_bench.py
    params:
      - conf/profile.yaml:
          - profile
      - conf/soft_dtw_bench.yaml:
      - conf/profiles/${profile}.yaml:
          - soft_dtw_bench
    metrics:
      - ${paths.soft_dtw_bench}:
          cache: false

  sherlock:
    cmd: efm stage sherlock
    deps:
      - models/core/atomic_io.py
      - models/core/checkpoint_io.py
      - models/core/intervals.py
      - models/core/pca.py
      - models/core/soft_dtw.py
      - models/core/train_curves.py
      - models/core/train_engine.py
      - models/segmentation/baselines.py
      - models/segmentation/metrics.py
      - models/sherlock/event_alignment.py
      - models/sherlock/event_video.py
      - models/sherlock/model.py
      - models/sherlock/training.py
      - pipelines/config.py
      - pipelines/data/event_data.py
      - pipelines/data/fidelity.py
      - pipelines/data/lerobot_writer.py
      - pipelines/data/v3_layout.py
      - pipelines/evaluation/bootstrap.py
      - pipelines/evaluation/segmentation_eval.py
      - pipelines/evaluation/segmentation_jobs.py
      - pipelines/evaluation/segmentation_methods.py
      - pipelines/evaluation/sherlock_scoring.py
      - pipelines/job_pool.py
      - pipelines/report/sherlock_figures.py
      - pipelines/shared_config.py
      - pipelines/stages/sherlock.py
      - ${paths.datasets}/human_corpus
      - ${paths.datasets}/chess_openings
      - ${paths.embeddings}/human_corpus
      - ${paths.embeddings}/chess_openings
    params:
      - conf/profile.yaml:
          - profile
      - conf/sherlock.yaml:
      - conf/shared.yaml:
          - sherlock_setup
      - conf/profiles/${profile}.yaml:
          - sherlock
          - sherlock_setup
    outs:
      - ${paths.checkpoints}/sherlock
      - ${paths.sherlock}/per_video.csv:
          cache: false
      - ${paths.sherlock}/runs.json:
          cache: false
    metrics:
      - ${paths.sherlock}/metrics.json:
          cache: false
      - ${paths.sherlock}/curves/metrics.json:
          cache: false
    plots:
      # train_loss / val_loss per epoch of every SHERLock and GRU-baseline run: one TSV per run and metric (step<TAB>value, DVCLive's layout); y is each file's
      # last column. `dvc plots diff` overlays revisions of each curve.
      - ${paths.sherlock}/curves/plots/metrics:
          cache: false
          x: step
          template: linear
      - ${paths.sherlock}/timelines_human_corpus.png:
          cache: false
      - ${paths.sherlock}/timelines_chess_openings.png:
          cache: false
      - ${paths.sherlock}/tsne_low_events_human_corpus.png:
          cache: false
      - ${paths.sherlock}/tsne_low_events_chess_openings.png:
          cache: false

  sherlock_ablations:
    cmd: efm stage sherlock_ablations
    deps:
      - models/core/atomic_io.py
      - models/core/checkpoint_io.py
      - models/core/intervals.py
      - models/core/pca.py
      - models/core/soft_dtw.py
      - models/core/train_curves.py
      - models/core/train_engine.py
      - models/segmentation/baselines.py
      - models/segmentation/metrics.py
      - models/sherlock/event_alignment.py
      - models/sherlock/event_video.py
      - models/sherlock/model.py
      - models/sherlock/training.py
      - pipelines/config.py
      - pipelines/data/event_data.py
      - pipelines/data/fidelity.py
      - pipelines/data/lerobot_writer.py
      - pipelines/data/v3_layout.py
      - pipelines/evaluation/bootstrap.py
      - pipelines/evaluation/segmentation_eval.py
      - pipelines/evaluation/segmentation_jobs.py
      - pipelines/evaluation/segmentation_methods.py
      - pipelines/evaluation/sherlock_scoring.py
      - pipelines/job_pool.py
      - pipelines/shared_config.py
      - pipelines/stages/sherlock_ablations.py
      - ${paths.sherlock}/per_video.csv
      - ${paths.datasets}/human_corpus
      - ${paths.embeddings}/human_corpus
    params:
      - conf/profile.yaml:
          - profile
      - conf/sherlock_ablations.yaml:
      - conf/shared.yaml:
          - sherlock_setup
      - conf/profiles/${profile}.yaml:
          - sherlock_ablations
          - sherlock_setup
    outs:
      - ${paths.checkpoints}/sherlock_ablations
      - ${paths.sherlock_ablations}/per_video.csv:
          cache: false
      - ${paths.sherlock_ablations}/runs.json:
          cache: false
    metrics:
      - ${paths.sherlock_ablations}/metrics.json:
          cache: false
      - ${paths.sherlock_ablations}/curves/metrics.json:
          cache: false
    plots:
      - ${paths.sherlock_ablations}/curves/plots/metrics:
          cache: false
          x: step
          template: linear

  metaworld_videos:
    cmd: efm stage metaworld_videos
    deps:
      - models/core/atomic_io.py
      - pipelines/config.py
      - pipelines/data/demo_subsets.py
      - pipelines/data/fidelity.py
      - pipelines/data/heap_zeroing.py
      - pipelines/data/lerobot_writer.py
      - pipelines/data/provenance.py
      - pipelines/data/v3_layout.py
      - pipelines/evaluation/expert_demos.py
      - pipelines/evaluation/metaworld_env.py
      - pipelines/job_pool.py
      - pipelines/shared_config.py
      - pipelines/stages/metaworld_videos.py
      - conf/metaworld_tasks.yaml
    params:
      - conf/profile.yaml:
          - profile
      - conf/metaworld_videos.yaml:
      - conf/shared.yaml:
          - bc_tasks.tasks_1_demo
          - bc_tasks.tasks_3_demos
      - conf/profiles/${profile}.yaml:
          - metaworld_videos
          - bc_tasks
    outs:
      - ${paths.datasets}/metaworld_videos

  robogpt:
    cmd: efm stage robogpt
    deps:
      - models/core/atomic_io.py
      - models/core/checkpoint_io.py
      - models/core/image_augment.py
      - models/core/train_curves.py
      - models/core/train_engine.py
      - models/encoders.py
      - models/robogpt/model.py
      - models/robogpt/training.py
      - pipelines/config.py
      - pipelines/data/episode_arrays.py
      - pipelines/data/fidelity.py
      - pipelines/data/lerobot_writer.py
      - pipelines/data/v3_layout.py
      - pipelines/evaluation/metaworld_env.py
      - pipelines/evaluation/robogpt_pretraining.py
      - pipelines/job_pool.py
      - pipelines/report/robogpt_figures.py
      - pipelines/shared_config.py
      - pipelines/stages/robogpt.py
      - conf/metaworld_tasks.yaml
      - ${paths.datasets}/metaworld_videos
    params:
      - conf/profile.yaml:
          - profile
      - conf/robogpt.yaml:
      - conf/shared.yaml:
          - robogpt_model
          - bc_tasks.tasks_1_demo
          - bc_tasks.tasks_3_demos
      - conf/profiles/${profile}.yaml:
          - robogpt
          - robogpt_model
          - bc_tasks
    outs:
      - ${paths.checkpoints}/robogpt
    metrics:
      - ${paths.robogpt}/metrics.json:
          cache: false
      - ${paths.robogpt}/curves/metrics.json:
          cache: false
    plots:
      # train_mse / val_mse per epoch of each variant: one TSV per run and metric (step<TAB>value, DVCLive's layout); y is each file's
      # last column. `dvc plots diff` overlays revisions of each curve.
      - ${paths.robogpt}/curves/plots/metrics:
          cache: false
          x: step
          template: linear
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

  representation_probe:
    cmd: efm stage representation_probe
    deps:
      - models/core/atomic_io.py
      - models/core/checkpoint_io.py
      - models/core/image_augment.py
      - models/core/intervals.py
      - models/core/linear_probe.py
      - models/core/train_curves.py
      - models/core/train_engine.py
      - models/encoders.py
      - models/robogpt/model.py
      - models/robogpt/training.py
      - pipelines/config.py
      - pipelines/data/episode_arrays.py
      - pipelines/data/fidelity.py
      - pipelines/data/lerobot_writer.py
      - pipelines/data/v3_layout.py
      - pipelines/evaluation/representation_probe.py
      - pipelines/shared_config.py
      - pipelines/stages/representation_probe.py
      - ${paths.datasets}/metaworld_demos
      - ${paths.checkpoints}/robogpt
    params:
      - conf/profile.yaml:
          - profile
      - conf/representation_probe.yaml:
      - conf/shared.yaml:
          - bc_tasks.dataset
          - bc_tasks.camera
          - bc_tasks.tasks_1_demo
          - bc_tasks.tasks_3_demos
      - conf/profiles/${profile}.yaml:
          - representation_probe
          - bc_tasks
    metrics:
      - ${paths.representation_probe}/metrics.json:
          cache: false

  bc_features:
    cmd: efm stage bc_features
    deps:
      - models/bc/build.py
      - models/bc/policy.py
      - models/bc/training.py
      - models/core/atomic_io.py
      - models/core/checkpoint_io.py
      - models/core/feature_stats.py
      - models/core/image_augment.py
      - models/core/train_curves.py
      - models/core/train_engine.py
      - models/encoders.py
      - models/robogpt/model.py
      - models/robogpt/training.py
      - pipelines/config.py
      - pipelines/data/bc_backbones.py
      - pipelines/data/bc_grid.py
      - pipelines/data/demo_subsets.py
      - pipelines/data/episode_arrays.py
      - pipelines/data/fidelity.py
      - pipelines/data/lerobot_writer.py
      - pipelines/data/v3_layout.py
      - pipelines/evaluation/bc_feature_cache.py
      - pipelines/evaluation/metaworld_env.py
      - pipelines/evaluation/policy_runner.py
      - pipelines/shared_config.py
      - pipelines/stages/bc_features.py
      - conf/metaworld_tasks.yaml
      - ${paths.datasets}/metaworld_demos
      - ${paths.checkpoints}/robogpt
    params:
      - conf/profile.yaml:
          - profile
      - conf/bc_features.yaml:
      - conf/shared.yaml:
          - bc_tasks.dataset
          - bc_tasks.camera
          - bc_tasks.tasks_1_demo
          - bc_tasks.tasks_3_demos
          - bc_grid.seeds
          - bc_grid.seed_offset
          - bc_grid.protocols
          - bc_grid.demos_methods
          - bc_grid.image_size
          - bc_grid.efficientnet_input
          - bc_grid.random_shift
          - bc_grid.aug_copies
          - robogpt_model
      - conf/profiles/${profile}.yaml:
          - bc_features
          - bc_tasks
          - bc_grid
          - robogpt_model
    outs:
      - ${paths.checkpoints}/bc_features
    metrics:
      - ${paths.bc_features}:
          cache: false

  bc:
    cmd: efm stage bc
    deps:
      - models/bc/build.py
      - models/bc/policy.py
      - models/bc/training.py
      - models/core/atomic_io.py
      - models/core/checkpoint_io.py
      - models/core/image_augment.py
      - models/core/train_curves.py
      - models/core/train_engine.py
      - models/encoders.py
      - models/robogpt/model.py
      - models/robogpt/training.py
      - pipelines/config.py
      - pipelines/data/bc_backbones.py
      - pipelines/data/bc_grid.py
      - pipelines/data/demo_subsets.py
      - pipelines/data/episode_arrays.py
      - pipelines/data/fidelity.py
      - pipelines/data/lerobot_writer.py
      - pipelines/data/v3_layout.py
      - pipelines/evaluation/bc_training_jobs.py
      - pipelines/evaluation/metaworld_env.py
      - pipelines/evaluation/policy_runner.py
      - pipelines/job_pool.py
      - pipelines/shared_config.py
      - pipelines/stages/bc.py
      - conf/metaworld_tasks.yaml
      - ${paths.datasets}/metaworld_demos
      - ${paths.checkpoints}/robogpt
      - ${paths.checkpoints}/bc_features
    params:
      - conf/profile.yaml:
          - profile
      - conf/bc.yaml:
      - conf/shared.yaml:
          - bc_tasks
          - bc_grid
          - robogpt_model
      - conf/profiles/${profile}.yaml:
          - bc
          - bc_tasks
          - bc_grid
          - robogpt_model
    outs:
      - ${paths.checkpoints}/bc
    metrics:
      - ${paths.bc}/train.json:
          cache: false
      - ${paths.bc}/curves/metrics.json:
          cache: false
    plots:
      # the training loss per step of every policy: one TSV per run and metric (step<TAB>value, DVCLive's layout); y is each file's
      # last column. `dvc plots diff` overlays revisions of each curve.
      - ${paths.bc}/curves/plots/metrics:
          cache: false
          x: step
          template: linear

  bc_gate:
    cmd: efm stage bc_gate
    deps:
      - models/bc/policy.py
      - models/bc/training.py
      - models/core/atomic_io.py
      - models/core/checkpoint_io.py
      - models/core/feature_stats.py
      - models/core/image_augment.py
      - models/core/intervals.py
      - models/core/train_curves.py
      - models/core/train_engine.py
      - models/encoders.py
      - models/robogpt/model.py
      - pipelines/config.py
      - pipelines/data/bc_grid.py
      - pipelines/data/demo_subsets.py
      - pipelines/data/episode_arrays.py
      - pipelines/data/fidelity.py
      - pipelines/data/lerobot_writer.py
      - pipelines/data/v3_layout.py
      - pipelines/evaluation/bc_gate.py
      - pipelines/evaluation/bootstrap.py
      - pipelines/evaluation/metaworld_env.py
      - pipelines/evaluation/policy_runner.py
      - pipelines/shared_config.py
      - pipelines/stages/bc_gate.py
      - conf/metaworld_tasks.yaml
      - ${paths.checkpoints}/bc
      - ${paths.checkpoints}/bc_features
      - ${paths.datasets}/metaworld_demos
    params:
      - conf/profile.yaml:
          - profile
      - conf/bc_gate.yaml:
      - conf/shared.yaml:
          - bc_tasks
          - bc_grid
      - conf/profiles/${profile}.yaml:
          - bc_gate
          - bc_tasks
          - bc_grid
    metrics:
      - ${paths.bc_gate}/metrics.json:
          cache: false
  bc_eval:
    cmd: efm stage bc_eval
    deps:
      - models/bc/policy.py
      - models/core/atomic_io.py
      - models/core/checkpoint_io.py
      - models/core/intervals.py
      - models/encoders.py
      - models/robogpt/model.py
      - pipelines/config.py
      - pipelines/data/bc_grid.py
      - pipelines/data/episode_arrays.py
      - pipelines/data/fidelity.py
      - pipelines/data/lerobot_writer.py
      - pipelines/data/shards.py
      - pipelines/data/v3_layout.py
      - pipelines/evaluation/bc_eval_outputs.py
      - pipelines/evaluation/bc_eval_protocol.py
      - pipelines/evaluation/bootstrap.py
      - pipelines/evaluation/metaworld_env.py
      - pipelines/evaluation/metaworld_eval.py
      - pipelines/evaluation/policy_runner.py
      - pipelines/job_pool.py
      - pipelines/report/bc_figures.py
      - pipelines/shared_config.py
      - pipelines/stages/bc_eval.py
      - conf/metaworld_tasks.yaml
      - ${paths.checkpoints}/bc
      - ${paths.datasets}/metaworld_demos
    params:
      - conf/profile.yaml:
          - profile
      - conf/bc_eval.yaml:
      - conf/shared.yaml:
          - bc_tasks
          - bc_grid
      - conf/profiles/${profile}.yaml:
          - bc_eval
          - bc_tasks
          - bc_grid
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
      - models/bc/policy.py
      - models/core/atomic_io.py
      - models/core/checkpoint_io.py
      - models/encoders.py
      - models/robogpt/model.py
      - pipelines/config.py
      - pipelines/data/bc_grid.py
      - pipelines/data/episode_arrays.py
      - pipelines/data/fidelity.py
      - pipelines/data/lerobot_writer.py
      - pipelines/data/shards.py
      - pipelines/data/v3_layout.py
      - pipelines/evaluation/harness_bench.py
      - pipelines/evaluation/metaworld_env.py
      - pipelines/evaluation/metaworld_eval.py
      - pipelines/evaluation/policy_runner.py
      - pipelines/job_pool.py
      - pipelines/shared_config.py
      - pipelines/stages/eval_bench.py
      - conf/metaworld_tasks.yaml
      - ${paths.checkpoints}/bc
    params:
      - conf/profile.yaml:
          - profile
      - conf/eval_bench.yaml:
      - conf/shared.yaml:
          - bc_tasks.tasks_3_demos
          - bc_grid.seeds
      - conf/profiles/${profile}.yaml:
          - eval_bench
          - bc_tasks
          - bc_grid
    metrics:
      - ${paths.eval_bench}:
          cache: false

  report:
    cmd: efm stage report
    deps:
      - models/core/atomic_io.py
      - pipelines/config.py
      - pipelines/data/demo_subsets.py
      - pipelines/data/fidelity.py
      - pipelines/data/lerobot_writer.py
      - pipelines/data/provenance.py
      - pipelines/data/v3_layout.py
      - pipelines/evaluation/segmentation_methods.py
      - pipelines/inspect/findings.py
      - pipelines/inspect/integrity.py
      - pipelines/inspect/provenance_checks.py
      - pipelines/inspect/summary.py
      - pipelines/report/bc_figures.py
      - pipelines/report/bc_section.py
      - pipelines/report/build.py
      - pipelines/report/datasets_section.py
      - pipelines/report/html.py
      - pipelines/report/provenance.py
      - pipelines/report/report_config.py
      - pipelines/report/section_common.py
      - pipelines/report/sherlock_section.py
      - pipelines/report/video2skill_section.py
      - pipelines/run_timings.py
      - pipelines/stages/report.py
      - reports/timings
      - ${paths.datasets}/metaworld_demos
      - ${paths.datasets}/metaworld_videos
      - ${paths.datasets}/human_corpus
      - ${paths.datasets}/chess_openings
      - ${paths.soft_dtw_bench}
      - ${paths.sherlock}/metrics.json
      - ${paths.sherlock_ablations}/metrics.json
      - ${paths.sherlock}/timelines_human_corpus.png
      - ${paths.sherlock}/timelines_chess_openings.png
      - ${paths.sherlock}/tsne_low_events_human_corpus.png
      - ${paths.sherlock}/tsne_low_events_chess_openings.png
      - ${paths.bc}/train.json
      - ${paths.bc_eval}/metrics.json
      - ${paths.bc_eval}/per_task.csv
      - ${paths.bc_eval}/success.png
      - ${paths.bc_eval}/per_task.png
      - ${paths.bc_eval}/videos
      - ${paths.robogpt}/metrics.json
      - ${paths.representation_probe}/metrics.json
      - ${paths.bc_features}
      - ${paths.bc_gate}/metrics.json
      - ${paths.robogpt}/curve_robogpt_2to1.csv
      - ${paths.robogpt}/curve_robogpt_2to18.csv
      - ${paths.eval_bench}
      - ${paths.video2skill}/metrics.json
      - ${paths.video2skill}/dynamics_rmse.png
      - ${paths.video2skill}/data_sweep.png
      - ${paths.video2skill}/tsne.png
      - ${paths.video2skill}/videos
    params:
      - conf/profile.yaml:
          - profile
      - conf/report.yaml:
      - conf/profiles/${profile}.yaml:
          - report
    outs:
      - ${paths.report}:
          cache: false
  video2skill:
    cmd: efm stage video2skill
    deps:
      - models/core/atomic_io.py
      - models/core/checkpoint_io.py
      - models/core/intervals.py
      - models/core/pca.py
      - models/core/soft_dtw.py
      - models/core/train_curves.py
      - models/core/train_engine.py
      - models/segmentation/metrics.py
      - models/sherlock/event_alignment.py
      - models/sherlock/event_video.py
      - models/sherlock/model.py
      - models/sherlock/training.py
      - models/video2skill/dynamics_baselines.py
      - models/video2skill/model.py
      - models/video2skill/training.py
      - pipelines/config.py
      - pipelines/data/event_data.py
      - pipelines/data/fidelity.py
      - pipelines/data/lerobot_writer.py
      - pipelines/data/robot_windows.py
      - pipelines/data/v3_layout.py
      - pipelines/evaluation/metaworld_env.py
      - pipelines/evaluation/perturbed_windows.py
      - pipelines/evaluation/video2skill_analogies.py
      - pipelines/evaluation/video2skill_backbone.py
      - pipelines/evaluation/video2skill_config.py
      - pipelines/evaluation/video2skill_eval.py
      - pipelines/evaluation/video2skill_metrics.py
      - pipelines/evaluation/video2skill_probe.py
      - pipelines/evaluation/video2skill_protocol.py
      - pipelines/evaluation/video2skill_zero_shot.py
      - pipelines/job_pool.py
      - pipelines/stages/video2skill.py
      - conf/metaworld_tasks.yaml
      - ${paths.datasets}/metaworld_demos
      - ${paths.datasets}/human_corpus
      - ${paths.embeddings}/human_corpus
    params:
      - conf/profile.yaml:
          - profile
      - conf/video2skill.yaml:
      - conf/profiles/${profile}.yaml:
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
      - ${paths.video2skill}/curves/metrics.json:
          cache: false
    plots:
      # backbone train_loss / val_loss, every dynamics model's train_loss per epoch, and
      # dynamics_rmse/<horizon>/<method>.tsv (the mean test RMSE after each of eval_epochs): one TSV
      # per run and metric (step<TAB>value, DVCLive's layout); y is each file's last column.
      # `dvc plots diff` overlays revisions of each curve.
      - ${paths.video2skill}/curves/plots/metrics:
          cache: false
          x: step
          template: linear
      - ${paths.video2skill}/dynamics_rmse.png:
          cache: false
      - ${paths.video2skill}/data_sweep.png:
          cache: false
      - ${paths.video2skill}/tsne.png:
          cache: false
