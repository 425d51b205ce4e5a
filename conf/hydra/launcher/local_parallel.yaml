# Both cores through hydra-joblib-launcher: python -m bench.run -m hydra/launcher=local_parallel ...
defaults:
  - joblib

n_jobs: 2
