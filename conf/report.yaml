# The offline evaluation report (pipelines/stages/report.py): one self-contained HTML page + a Markdown
# summary, built only from what the other stages wrote. Nothing here changes a measured number.
title: efm offline evaluation report   # the page's heading
datasets:                     # LeRobot datasets (conf/paths.yaml names) that get a card; a missing one says "not run"
  - metaworld_demos
  - metaworld_videos
  - human_corpus
  - chess_openings
contact_sheet:                # a few decoded frames per dataset (the first camera), kept cheap
  episodes: 4                 # episodes shown, evenly spread over the dataset
  frames_per_episode: 2       # frames per episode, evenly spread (first ... last); at most 8 frames in all
  thumb_height: 80            # thumbnail height in pixels (width keeps the aspect ratio)
media:
  max_video_mb: 9.0           # total mp4 bytes the page may embed (the report stays small enough to mail)
  max_videos_per_section: 4   # mp4s embedded per section (the rest are listed by name)
compare_files:                # metrics files (relative to reports/) that `efm report compare` flattens
  - sherlock/metrics.json
  - soft_dtw_bench.json
  - video2skill/metrics.json
  - bc_eval/metrics.json
  - robogpt/metrics.json
  - eval_bench.json
pipeline_budget_min: 180      # minutes the whole default `dvc repro` may take on 2 cores (Provenance sums the stage times)
packages: [torch, lerobot, metaworld, dvc, numpy, mujoco, transformers, torchcodec, av]   # versions in Provenance

# The papers' own numbers, shown in separate, labelled columns and never mixed with this run's.
# Source: the dissertation "Foundation Models for Embodied AI" (Sontakke, USC 2024): Tables 5.1, 5.2,
# 5.3 (chapter 5), Table 6.1 and section 6.3.4 (chapter 6), section 7.4 and Figs. 7.4-7.6 (chapter 7);
# peers' reference points from the project's method notes, METHODS.md ("Reference points from peers";
# not part of this repository). Keys are this project's method names;
# `row` is the paper's own row name; values are [mean, std] (Table 5.1/5.3), [mean, standard error]
# (Table 6.1) or a bare number where the paper gives no spread (Table 5.2).
paper_reference:
  sherlock:
    note: >-
      Paper columns: YouCook2 (Table 5.1) and TutorialVQA (Table 5.3), real human video with
      ResNet/BERT features; this run's corpora are a generated tutorial corpus and chess openings,
      so the numbers are not comparable, only the table's shape is.
    table_5_1:                # YouCook2, TW-IoU x100, mean ± std
      non_hierarchical: {row: "Non-Hierarchical", tw_iou: [14.47, 1.10]}
      non_hierarchical_with_comment: {row: "Non-Hierarchical w/ comment", tw_iou: [14.84, 1.08]}
      gru_change_point: {row: "GRU Change Point Prediction", tw_iou: [22.85, 0.74]}
      kmeans: {row: "Clustering (ResNet32)", tw_iou: [31.22, 0.05]}
      clustering_howto100m: {row: "Clustering (HowTo100M)", tw_iou: [32.17, 0.04]}
      sherlock_gru_without_comment: {row: "SHERLock-GRU w/o comment", tw_iou: [35.99, 1.13]}
      sherlock_without_comment: {row: "SHERLock w/o comment", tw_iou: [39.45, 1.25]}
      sherlock_with_comment: {row: "SHERLock w/ comment", tw_iou: [47.44, 1.64]}
      gru_supervised_segments: {row: "GRU-Supervised Segment Prediction", tw_iou: [53.12, 1.09]}
    table_5_3:                # TutorialVQA, TW-IoU x100, mean ± std
      non_hierarchical: {row: "Non Hierarchy", tw_iou: [4.47, 1.12]}
      sherlock_without_comment: {row: "SHERLock w/o comment", tw_iou: [40.69, 1.66]}
      sherlock_with_comment: {row: "SHERLock w/ comment", tw_iou: [52.66, 1.72]}
    table_5_2:                # YouCook2 ablations, TW-IoU x100 (no spread reported)
      sherlock_with_comment: {row: "SHERLock w/o comment (200 Frames)", tw_iou: 39.45}
      sherlock_without_l2: {row: "SHERLock w/o comment w/o L2 loss", tw_iou: 38.46}
      sherlock_without_cross_decoding: {row: "SHERLock w/o comment w/o cross-decoding", tw_iou: 37.67}
      sherlock_single_level_decoding: {row: "SHERLock Single-level Decoding", tw_iou: 20.33}
      sherlock_without_low_align_loss: {row: "SHERLock w/o comment w/o low-align loss", tw_iou: 18.99}
      sherlock_three_levels: {row: "SHERLock Three-level Hierarchy", tw_iou: 37.61}
      sherlock_with_comment_64_frames: {row: "SHERLock w/o comment (64 Frames)", tw_iou: 33.41}
      sherlock_with_comment_32_frames: {row: "SHERLock w/o comment (32 Frames)", tw_iou: 12.79}
  video2skill:
    note: >-
      Paper columns: Table 6.1, D4RL kitchen-partial-v0 (180-step windows), 10 seeds; this run's robot
      data and horizons differ, so only the table's shape is comparable.
    zero_shot: >-
      Paper (section 6.3.4): generated skills are up to 3x closer (DTW) to demonstration trajectories
      than DIAYN's, over 6 seeds.
    table_6_1:                # dynamics RMSE, mean ± standard error; horizons 2-step, 5-step, full sequence (180)
      pnn:
        epochs_1: {step_2: [1.0065, 0.2719], step_5: [0.6447, 0.0886], full: [0.9131, 0.0126]}
        epochs_5: {step_2: [0.7297, 0.1462], step_5: [0.9212, 0.25], full: [0.8612, 0.0132]}
        epochs_10: {step_2: [0.7658, 0.2858], step_5: [1.2529, 0.3738], full: [0.6937, 0.0131]}
      dnn:
        epochs_1: {step_2: [0.4184, 0.0009], step_5: [0.4189, 0.0009], full: [0.4502, 0.0013]}
        epochs_5: {step_2: [0.3897, 0.0027], step_5: [0.407, 0.0016], full: [0.4334, 0.0017]}
        epochs_10: {step_2: [0.1327, 0.0076], step_5: [0.2496, 0.0113], full: [0.3357, 0.0081]}
      de:
        epochs_1: {step_2: [0.4201, 0.0011], step_5: [0.4205, 0.001], full: [0.451, 0.0011]}
        epochs_5: {step_2: [0.3912, 0.0018], step_5: [0.4078, 0.0013], full: [0.4343, 0.0014]}
        epochs_10: {step_2: [0.1384, 0.0036], step_5: [0.257, 0.0054], full: [0.341, 0.0043]}
      pe:
        epochs_1: {step_2: [0.5339, 0.0376], step_5: [0.5061, 0.02], full: [0.57, 0.0041]}
        epochs_5: {step_2: [0.5124, 0.0524], step_5: [0.5633, 0.06], full: [0.5434, 0.005]}
        epochs_10: {step_2: [0.3585, 0.0757], step_5: [0.3925, 0.0581], full: [0.4327, 0.0026]}
      video2skill:
        epochs_1: {step_2: [0.2872, 0.0069], step_5: [0.2946, 0.006], full: [0.3077, 0.0012]}
        epochs_5: {step_2: [0.0818, 0.003], step_5: [0.0675, 0.0023], full: [0.0655, 0.0001]}
        epochs_10: {step_2: [0.0552, 0.003], step_5: [0.052, 0.0037], full: [0.0511, 0.0001]}
  robogpt:
    points:                   # what / reported value / where it is from
      - {what: "RoboGPT backbone training MSE (Sth-Sth-v2, pixel space, ~200 epochs)", value: "~0.08-0.11 train; best checkpoint by validation MSE", source: "dissertation Fig. 7.4"}
      - {what: "1-demo BC, 31 Metaworld tasks, 5 eval seeds x 3 training seeds", value: "RoboGPT ~2 points of success above Voltron", source: "dissertation Fig. 7.5"}
      - {what: "3-demo BC, 6 Metaworld tasks", value: "RoboGPT ~7 points above Voltron; 2-in-18-out best", source: "dissertation Fig. 7.6"}
      - {what: "Metaworld scripted experts (metaworld 3.1.1, 10 episodes per task)", value: "42 of 50 tasks at 100%; lowest basketball 70%", source: "METHODS.md, peers"}
      - {what: "VC-1 / CortexBench Metaworld BC (25 demos, top_cap2, 256x256, 5 tasks, 3 seeds)", value: "VC-1 ViT-L 88.8 ± 2.2 success", source: "METHODS.md, peers"}
      - {what: "R3M Metaworld BC (25 demos, 3 cameras, same 5 tasks, 20,000 steps)", value: "protocol only (50 evaluation episodes)", source: "METHODS.md, peers"}
