# `python -m bench.run --help`: the groups a user picks and the common keys (Hydra's own page: --hydra-help)
app_name: kkl-bench
header: |-
  python -m bench.run [KEY=VALUE ...]      one run: simulate, filter, train, certify, one row in ${results_dir}/runs.csv
  python -m bench.run -m [KEY=V1,V2 ...]   a sweep (add hydra/launcher=batched to train its networks as stacks)
footer: |-
  Examples:
    python -m bench.run system=lorenz method=wm gamma=10
    python -m bench.run system=vanderpol method=ekf noise=0.1
    python -m bench.run system=vanderpol method=mlp input=multisine test_input=chirp kkl.input_mode=filter
    python -m bench.run -m hydra/launcher=batched gamma=1,10,100 seed=0,1,2
    python -m bench.run +experiment=fig3 -m hydra/launcher=batched     (a figure of the paper)

  Every key, its default and its allowed values: docs/configuration.md (python -m bench.configdoc writes it).
  Hydra's own options (--cfg job, --multirun, hydra.*): python -m bench.run --hydra-help
template: |-
  ${hydra.help.header}

  Config groups (GROUP=OPTION):
    system=      lorenz (default), vanderpol, duffing, rossler, bioreactor, fitzhugh_nagumo, duffing_hyperkkl, vanderpol_hyperkkl, rossler_hyperkkl, qube_model; qube, double_pendulum (recorded)
    method=      wm (default), mlp, pon, sn, orth, aol, kernel, kpca_kkl, edmd, kkl_learned, gru, ssm, ekf, ukf, pf, sindy_ekf, sindy_ukf
    train=       adam (default), paper (the paper's SGD)
    input=       zero (default), constant, sinusoid, square, square_hyperkkl, multisine, steps, chirp (systems with inputs)
    test_input=  same (default: the training's), or any input= family
    +experiment= fig1, fig2, fig3, fig4 (the paper's figures), qube, pendulum, designs, smoke
    (your own systems and methods: hydra.searchpath=[file://PATH/conf])

  Common keys (KEY=VALUE):
    gamma=10            the prior Lipschitz bound (wm, sn, orth, aol)
    noise=0             training measurement noise, the std per sample at dt
    test_noise=         test noise (default: noise)
    seed=0              the run's seed (data, initialization, minibatches)
    results_dir=outputs where runs.csv, run directories and caches go
    method.hidden=[8,8] hidden widths;  method.weight=1e-3 pon's weight
    train.lr, train.epochs, train.batch_size, train.optimizer
    data.t_end, data.dt, data.m, data.burn_in, data.val_fraction, data.n_test
    kkl.A, kkl.B        the filter (nested lists)
    kkl.input_mode=ignore   the input: ignore, filter (filtered beside y), affine (learned Psi), hyper (HyperKKL)
    input.amplitude=1   the input's largest amplitude (input.omega_min, input.omega_max: its band)
    lipschitz.exact=true   the exact Lipschitz constant (networks of up to 32 hidden neurons)
    force=false         redo a run that already has an ok row

  ${hydra.help.footer}
