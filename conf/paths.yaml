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
