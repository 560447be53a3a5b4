# The embedded default (2 CPU cores): no overrides. The defaults themselves live in conf/<stage>.yaml;
# this file exists so that dvc.yaml can track the active profile's overlay by name
# (conf/profiles/${profile}.yaml). Keep every section empty (tests/test_config.py checks it).
metaworld_demos: {}
procedural_corpus: {}
human_corpus: {}
chess_openings: {}
embeddings: {}
soft_dtw_bench: {}
sherlock: {}
sherlock_ablations: {}
sherlock_setup: {}
metaworld_videos: {}
robogpt: {}
robogpt_model: {}
representation_probe: {}
bc_features: {}
bc_gate: {}
bc: {}
bc_tasks: {}
bc_grid: {}
bc_eval: {}
eval_bench: {}
video2skill: {}
report: {}
