# The human video + commentary corpus to ingest (pipelines/stages/human_corpus.py).
# Default: the generated tutorial corpus of stage procedural_corpus (YouCook2 format).
# Your own data, e.g. YouCook2:
#   input: {format: youcook2, annotations: /data/youcook2/youcookii_annotations_trainval.json,
#           video_dir: /data/youcook2/raw_videos}
# or Something-Something-v2:
#   input: {format: ssv2, labels: /data/ssv2/something-something-v2-train.json, video_dir: /data/ssv2/videos}
input:
  format: youcook2
  annotations: datasets/procedural_raw/annotations.json
  video_dir: datasets/procedural_raw/videos
  generated: "procedurally generated tutorial videos (pipelines/data/procedural_corpus.py), not human video"
n_frames: 200          # frames per video, evenly spread over its duration (the paper down-samples to 200)
fps: null              # or resample to a fixed fps instead (SSv2: 12)
dataset_fps: 10        # the LeRobot dataset's nominal fps when n_frames is used
image_size: [128, 128] # [height, width] frames are resized to
subset: null           # training | validation | null (both)
skip_bad: false        # drop bad records (reporting each) instead of failing
vcodec: h264
shards: 1             # >1: split the videos into N contiguous shards ingested in parallel and merged with
                      # LeRobot's aggregation (the same dataset as one process; pipelines/ingest/sharded.py)
workers: 0            # processes for the shards (0 = one per core)
