# kkl-bench: the default run is the paper's Lorenz case study (Tang, Sec. IV) with a
# Wang-Manchester observer at gamma = 10, trained noiselessly.
defaults:
  - config_schema
  - _self_
  - system: lorenz
  - method: wm
  - train: adam
  - override hydra/sweeper: kkl
  - override hydra/job_logging: none
  - override hydra/hydra_logging: none

gamma: 10.0          # prior Lipschitz bound of wm (must be > 0; unused by other methods)
noise: 0.0           # sigma: std of the measurement noise per sample at dt (intensity sigma^2 dt)
test_noise: null     # sigma of the test environment; null = same as noise
seed: 0
results_dir: outputs # runs.csv and run directories go here
experiment: ""       # a tag written into the row (bench.paper uses it for the figures)
save_estimates: false # keep the first test trajectory and its estimate in the run dir (estimates.npz)
save_sample: false   # keep the training sample (z_i, x_i) in the run dir (sample.npz)
force: false         # true: redo a run that already has an ok row
cache: true          # reuse simulated trajectories and trained networks from ${results_dir}/.cache
alpha: 0.05          # confidence level of the generalization bound (Theorem 1)
threads: 1           # torch threads per run (a sweep runs one job per core)

data:
  t_end: null        # null = the system's default (lorenz: 500)
  dt: 0.01
  m: 2000
  burn_in: null      # null = the system's default (lorenz: 20)
  val_fraction: 0.2
  n_test: 5
  t_test: 120.0

kkl:
  A: null            # null = the system's default (lorenz: -diag(8, 4, 2, 1))
  B: null            # null = the system's default (lorenz: ones(4))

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
      _target_: bench.run.SweepFailureReport
