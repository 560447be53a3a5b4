# The efm pipeline. Stage paths come from conf/paths.yaml; settings from conf/<stage>.yaml plus the
# active profile (conf/profile.yaml). Run with ./run.sh repro (or `dvc repro` inside .venv).
vars:
  - conf/paths.yaml
  - conf/human_corpus.yaml:input
  - conf/embeddings.yaml:datasets

stages:
  metaworld_demos:
    cmd: efm stage metaworld_demos
    deps:
      - pipelines/metaworld_demos.py
      - pipelines/metaworld_env.py
      - pipelines/lerobot_writer.py
      - pipelines/demo_subsets.py
      - conf/metaworld_tasks.yaml
    params:
      - conf/profile.yaml:
          - profile
      - conf/metaworld_demos.yaml:
      - conf/profiles/smoke.yaml:
          - metaworld_demos
      - conf/profiles/paper.yaml:
          - metaworld_demos
    outs:
      - ${paths.datasets}/metaworld_demos

  procedural_corpus:
    cmd: efm stage procedural_corpus
    deps:
      - pipelines/procedural_corpus.py
      - pipelines/procedural_scenes.py
    params:
      - conf/profile.yaml:
          - profile
      - conf/procedural_corpus.yaml:
      - conf/profiles/smoke.yaml:
          - procedural_corpus
      - conf/profiles/paper.yaml:
          - procedural_corpus
    outs:
      - ${paths.procedural_corpus}

  human_corpus:
    cmd: efm stage human_corpus
    deps:
      - pipelines/human_corpus.py
      - pipelines/ingest/youcook2.py
      - pipelines/ingest/ssv2.py
      - pipelines/ingest/video_frames.py
      - pipelines/ingest/common.py
      - pipelines/lerobot_writer.py
      - ${input.annotations}
      - ${input.video_dir}
    params:
      - conf/profile.yaml:
          - profile
      - conf/human_corpus.yaml:
      - conf/profiles/smoke.yaml:
          - human_corpus
      - conf/profiles/paper.yaml:
          - human_corpus
    outs:
      - ${paths.datasets}/human_corpus

  chess_openings:
    cmd: efm stage chess_openings
    deps:
      - pipelines/ingest/chess_openings.py
      - pipelines/ingest/chess_board.py
      - pipelines/ingest/common.py
      - pipelines/lerobot_writer.py
    params:
      - conf/profile.yaml:
          - profile
      - conf/chess_openings.yaml:
      - conf/profiles/smoke.yaml:
          - chess_openings
      - conf/profiles/paper.yaml:
          - chess_openings
    outs:
      - ${paths.datasets}/chess_openings

  embeddings:
    foreach: ${datasets}
    do:
      cmd: efm stage embeddings --item ${item}
      deps:
        - pipelines/embeddings.py
        - models/encoders.py
        - ${paths.datasets}/${item}
      params:
        - conf/profile.yaml:
            - profile
        - conf/embeddings.yaml:
        - conf/profiles/smoke.yaml:
            - embeddings
        - conf/profiles/paper.yaml:
            - embeddings
      outs:
        - ${paths.embeddings}/${item}
