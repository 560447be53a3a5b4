# Linear probes from frozen backbones (pipelines/stages/representation_probe.py), run before any BC:
# does a backbone's frame embedding hold the hand position and the next action linearly?
# Frames: every demonstration of the BC tasks (dataset, camera and tasks from conf/shared.yaml bc_tasks).
backbones: [random_init, robogpt_2to1, robogpt_2to18, imagenet]   # + proprio_only (hand xyz + gripper -> action)
imagenet_input: 112         # EfficientNet-Lite0 input side (its final feature map ~4x4)
folds: 6                    # outer folds: each holds out one demonstration of every task (grouped by episode)
alphas: [0.0001, 0.001, 0.01, 0.1, 1.0, 10.0, 100.0, 1000.0, 10000.0, 100000.0, 1000000.0]   # ridge penalties (inner CV on training episodes)
bootstrap: 2000             # resamples of the episodes, within task, shared by every backbone (paired)
seed: 0                     # fold assignment, random-init weights, bootstrap
threads: 0                  # torch threads (0 = torch default)
