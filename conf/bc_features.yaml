# The frozen protocol's feature cache (pipelines/stages/bc_features.py): every frozen backbone of
# conf/bc.yaml `protocols.frozen` over every frame of the demos it is cloned from, computed once.
# The backbones, image sizes, shifts and copies are conf/bc.yaml's (image_size, efficientnet_input,
# random_shift, aug_copies): one setting, one place.
threads: 2          # torch threads (the stage runs alone; its forward passes are batched). The heads' settings
                    # (cnn_frozen_stages, head_hidden, head_layers) do not change the features: not tracked
