# Frozen-encoder embeddings of datasets' frames and sentences (pipelines/stages/embeddings.py,
# pipelines/data/embeddings.py).
datasets: [human_corpus, chess_openings]   # which datasets (names in conf/paths.yaml) DVC embeds
camera: null              # video feature to embed; null = the dataset's first camera
chunk_episodes: 16        # episodes per resumable chunk
image_encoder:
  name: efficientnet-lite0  # efficientnet-lite0 | torchvision:<arch> (with weights:) | hf:<local folder>
  weights: null             # local weights file for torchvision models
  input_size: 112           # frames are resized to this square before the network (smaller is faster
                            # on a CPU)
  batch_size: 64
  device: cpu               # cpu | cuda
text_encoder:
  name: minilm              # minilm (all-MiniLM-L6-v2, packaged) | hf:<local folder>
  max_length: 32            # tokens per sentence (captions and move names are short)
  batch_size: 128
  device: cpu
