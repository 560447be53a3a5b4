# The active profile: default (the embedded default, 2 CPU cores), smoke (tiny, for tests), paper (GPU scale).
# Switch with:  dvc exp run -S conf/profile.yaml:profile=smoke
profile: default
