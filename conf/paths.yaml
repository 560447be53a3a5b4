# Where stages write. dvc.yaml reads this file through `vars`, the stages through pipelines.config.
# Every LeRobot dataset a stage writes is <datasets>/<stage name>; other outputs are named here.
paths:
  datasets: datasets
  procedural_corpus: datasets/procedural_raw   # generated mp4s + YouCook2-format annotations
  embeddings: datasets/embeddings              # <embeddings>/<dataset name>/
  checkpoints: checkpoints                     # <checkpoints>/<stage>/...
  reports: reports                             # benchmark figures
  soft_dtw_bench: reports/soft_dtw_bench.json
  sherlock: reports/sherlock                   # SHERLock metrics and figures
  sherlock_ablations: reports/sherlock_ablations   # Table 5.2's ablations
  robogpt: reports/robogpt                     # RoboGPT pretraining metrics and curves
  representation_probe: reports/representation_probe   # linear probes of the frozen backbones
  bc_features: reports/bc_features.json        # the frozen protocol's feature cache (shapes)
  bc: reports/bc                               # behaviour-cloning training summaries
  bc_gate: reports/bc_gate                     # the frozen backbones' gate (held-out demos, probes)
  bc_eval: reports/bc_eval                     # Metaworld evaluation metrics, plots, rollout videos
  eval_bench: reports/eval_bench.json          # evaluation-harness throughput
  video2skill: reports/video2skill             # Video2Skill metrics and figures
  report: reports/report                       # the offline HTML report and Markdown summary
