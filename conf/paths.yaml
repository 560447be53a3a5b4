# Where each stage writes. dvc.yaml reads this file through `vars`, the stages through pipelines.config.
paths:
  metaworld_demos: datasets/metaworld_demos
