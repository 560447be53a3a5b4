# Tiny sizes: every stage end to end in a few minutes; exercised by the test suite.
metaworld_demos:
  tasks: [reach-v3, drawer-open-v3]
  episodes_per_task: 4
  cameras: [corner, topview]
  image_size: [48, 48]
  max_steps: 150
  workers: 2
embeddings:
  image_encoder:
    input_size: 64
    batch_size: 32
  text_encoder:
    max_length: 16
