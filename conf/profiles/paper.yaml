# Paper scale, for a GPU machine: the 31 one-demo tasks of chapter 7 and 224x224 frames.
metaworld_demos:
  tasks: [assembly-v3, basketball-v3, bin-picking-v3, box-close-v3, button-press-topdown-v3,
          button-press-v3, coffee-button-v3, coffee-pull-v3, coffee-push-v3, dial-turn-v3,
          door-close-v3, door-lock-v3, door-open-v3, door-unlock-v3, drawer-close-v3,
          drawer-open-v3, faucet-close-v3, faucet-open-v3, hammer-v3, handle-press-side-v3,
          handle-press-v3, handle-pull-v3, lever-pull-v3, pick-place-v3, plate-slide-v3,
          plate-slide-side-v3, push-v3, reach-v3, stick-push-v3, window-close-v3, window-open-v3]
  episodes_per_task: 25
  image_size: [224, 224]
  cameras: [corner, gripperPOV]
embeddings:
  image_encoder:
    input_size: 224
    batch_size: 256
    device: cuda
  text_encoder:
    max_length: 64
    device: cuda
procedural_corpus:
  n_videos: 2000
  n_recipes: 89            # YouCook2 has 89 recipes
  image_size: [224, 224]
human_corpus:
  image_size: [224, 224]
chess_openings:
  max_lines: null          # the full table: 3,535 lichess-named lines
  image_size: 224
sherlock:
  epochs: 100
  batch_size: 200
  lr: 0.00001             # the public code: Adam 1e-5, batch 200, 100 epochs
  pca_dim: 512
  model:
    d_model: 768
    n_heads: 8
    n_layers: 3
    frames_per_event: 25
