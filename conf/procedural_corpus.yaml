# Generated cooking-tutorial videos (the embedded default "human" corpus), YouCook2-format annotations.
seed: 0                        # everything (recipes' videos, scenes, timings, captions) follows from it
n_videos: 264                  # videos to generate; video i uses recipe i mod n_recipes (22 per recipe)
n_recipes: 12                  # recipes used (the first N of pipelines/data/procedural_recipes.py's book, at most 128)
fps: 10                        # video frame rate
frames_per_video: [180, 220]   # inclusive range of video lengths in frames (~200, as the paper down-samples to 200)
image_size: [128, 128]         # [height, width], both even (h264 yuv420p)
validation_fraction: 0.33      # share of each recipe's videos in the "validation" subset (SHERLock's test
                               # split: 7 of 22 per recipe, 84 videos), the rest "training"
crf: 23                        # h264 quality (lower is better, 0-51)
workers: 0                     # processes; 0 = one per available core (the output does not depend on it)
close_up_zoom: [1.6, 2.2]      # each step's close-up magnifies its work object by a zoom drawn from this range
reframe_inside_step: 0.3       # probability that a step is reframed once more at one of its primitive changes
# close_up_zoom and reframe_inside_step were fixed from the data gate alone (a change-point segmentation
# given the true step count vs uniform), before any SHERLock result.
