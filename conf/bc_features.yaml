# The frozen protocol's feature cache (pipelines/stages/bc_features.py): every frozen backbone of
# conf/shared.yaml `bc_grid.protocols.frozen` over every frame of the demos it is cloned from, computed
# once. The backbones, image sizes, shifts and copies are conf/shared.yaml bc_grid's (image_size,
# efficientnet_input, random_shift, aug_copies): one setting, one place.
threads: 2          # torch threads (the stage runs alone; its forward passes are batched). The heads' settings
                    # (bc_grid cnn_frozen_stages, head_hidden, head_layers) do not change the features: not tracked
