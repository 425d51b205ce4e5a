# kkl-bench: the default run is the paper's Lorenz case study (Tang, Sec. IV) with a
# Wang-Manchester observer at gamma = 10, trained noiselessly.
#
# Every key's default lives in one config record (bench/records.py): the top-level keys in
# bench.config.spec.RunConfig, train.* in bench.training.train.TrainConfig, data.* in bench.data.datasets.DataConfig,
# kkl.* in bench.data.kkl.KKLConfig, system.params.* in the System class that system._target_ names,
# method.* in the MethodConfig that method._target_ names. docs/configuration.md lists them all.
defaults:
  - config_schema
  - _self_
  - system: lorenz
  - method: wm
  - train: adam
  - input: zero
  - test_input: same
  - override hydra/sweeper: kkl
  - override hydra/help: kkl
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none

hydra:
  run:
    dir: ${results_dir}/runs/${now:%Y-%m-%d_%H-%M-%S-%f}
  sweep:
    dir: ${results_dir}/multirun/${now:%Y-%m-%d_%H-%M-%S-%f}
    subdir: ${hydra.job.num}
  job:
    chdir: false
  callbacks:
    failures:
      _target_: bench.commands.run.SweepFailureReport
