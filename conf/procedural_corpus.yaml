# Generated cooking-tutorial videos (the embedded default "human" corpus), YouCook2-format annotations.
seed: 0                        # everything (recipes' videos, scenes, timings, captions) follows from it
n_videos: 150                  # videos to generate; video i uses recipe i mod n_recipes
n_recipes: 12                  # recipes used (the first N of pipelines/stages/procedural_corpus.py's book, at most 128)
fps: 10                        # video frame rate
frames_per_video: [180, 220]   # inclusive range of video lengths in frames (~200, as the paper down-samples to 200)
image_size: [128, 128]         # [height, width], both even (h264 yuv420p)
validation_fraction: 0.2       # share of each recipe's videos in the "validation" subset, the rest "training"
crf: 23                        # h264 quality (lower is better, 0-51)
workers: 0                     # processes; 0 = one per available core (the output does not depend on it)
