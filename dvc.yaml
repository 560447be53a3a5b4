# The efm pipeline. Stage paths come from conf/paths.yaml; settings from conf/<stage>.yaml plus the
# active profile (conf/profile.yaml). Run with ./run.sh repro (or `dvc repro` inside .venv).
vars:
  - conf/paths.yaml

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
      - ${paths.metaworld_demos}
