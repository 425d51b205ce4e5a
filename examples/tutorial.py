# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # kkl-bench in ten minutes
#
# A KKL observer filters the measured output y through a stable linear system
# ż = Az + By and maps z back to the state with a learned x̂ = T†(z). This tutorial runs one
# observer, sweeps its Lipschitz bound γ, reads the results table, plots a figure from it,
# certifies a trained network and adds a system of your own. It is a
# [jupytext](https://jupytext.readthedocs.io) notebook: open it in Jupyter with
# `jupytext --to ipynb examples/tutorial.py`, or run it as a script,
# `python examples/tutorial.py` (the suite's tests do, so it cannot go stale).
#
# The runs here are short (60 time units of data, 20 epochs) so that the whole tutorial takes
# about a minute; the defaults of `python -m bench.run` are the paper's.

# %%
import os
import subprocess
import sys
from pathlib import Path

WORK = Path(os.environ.get("KKL_TUTORIAL_DIR", "tutorial-outputs")).resolve()
EXAMPLES = Path(__file__).resolve().parent if "__file__" in globals() else Path("examples").resolve()
SHORT = ["data.t_end=60", "data.m=400", "data.n_test=2", "data.t_test=40", "train.epochs=20"]


def bench_run(*args: str) -> str:
    """``python -m bench.run ARGS`` with the results in WORK; returns what it printed."""
    multirun = [a for a in args if a == "-m"]
    cmd = [sys.executable, "-m", "bench.run", *multirun, *[a for a in args if a != "-m"], *SHORT,
           f"results_dir={WORK}", f"hydra.run.dir={WORK}/hydra/run", f"hydra.sweep.dir={WORK}/hydra/sweep"]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True)
    return out.stdout


# %% [markdown]
# ## One run
#
# The paper's Lorenz system, a Wang–Manchester network with prior Lipschitz bound γ = 10, trained
# on noisy outputs (σ = 1). The summary line gives the losses, the verified LipSDP bound and the
# run's directory.

# %%
print(bench_run("system=lorenz", "method=wm", "gamma=10", "noise=1"))

# %% [markdown]
# ## A small sweep
#
# `-m` sweeps the Cartesian product; `hydra/launcher=batched` trains all networks as one stack.
# Every job is checked before the first one runs; the run above is not repeated (it has an ok
# row: its `run_id` hashes its whole config and the code that produced it).

# %%
print(bench_run("-m", "hydra/launcher=batched", "method=wm", "gamma=1,10,100", "noise=1", "seed=0,1"))

# %% [markdown]
# ## The table
#
# One row per run, a column per setting (`gamma`, `noise`, `train.lr`, `data.m`, ...), so a
# `groupby` answers the sweep.

# %%
from bench.store.results import load  # noqa: E402

df = load(WORK)
table = df[df.method == "wm"].groupby("gamma")[["train_mse", "val_mse", "lip_sdp", "test_rmse"]].mean()
print(table)

# %% [markdown]
# ## A figure from the table
#
# Validation loss and the certified Lipschitz constant versus the prior bound γ.

# %%
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

fig, ax = plt.subplots(1, 2, figsize=(8, 3))
ax[0].plot(table.index, table.val_mse, marker="o")
ax[0].set(xscale="log", xlabel="prior bound γ", ylabel="validation loss")
ax[1].plot(table.index, table.lip_sdp, marker="o", label="LipSDP (verified)")
ax[1].plot(table.index, table.index, "k--", label="γ")
ax[1].set(xscale="log", yscale="log", xlabel="prior bound γ", ylabel="Lipschitz constant")
ax[1].legend()
fig.tight_layout()
fig.savefig(WORK / "val_loss_vs_gamma.png", dpi=100)
print(f"wrote {WORK / 'val_loss_vs_gamma.png'}")

# %% [markdown]
# ## A certificate
#
# `by_id/RUN_ID` leads to a run's directory; its `weights.npz` is the plain ReLU network the
# observer evaluates. `certify` returns the product of norms, the LipSDP bound (checked in
# float64 with the solver's multipliers before it is reported) and an empirical lower bound.

# %%
from bench.certificates.lipsdp import certify  # noqa: E402
from bench.training.relu_net import load_weights  # noqa: E402

best = df[df.method == "wm"].sort_values("val_mse").iloc[0]
cert = certify(load_weights(WORK / "by_id" / best.run_id / "weights.npz"))
print(f"gamma={best.gamma:g}: lip_pon={cert.lip_pon:.4g} lip_sdp={cert.lip_sdp:.4g} "
      f"lip_lower={cert.lip_lower:.4g} ({cert.sdp_method})")
assert cert.lip_sdp <= best.gamma * (1 + 1e-6)

# %% [markdown]
# ## Your own system
#
# `examples/pendulum.py` defines a damped pendulum (f, h, the initial-condition box, the default
# (A, B), its Jacobian for the EKF) in under 40 lines, and `examples/conf/system/pendulum.yaml`
# names it by `_target_`. With the module importable and the folder on Hydra's search path, it
# runs like a built-in system, with every method.

# %%
os.environ["PYTHONPATH"] = os.pathsep.join([str(EXAMPLES), os.environ.get("PYTHONPATH", "")])
searchpath = f"hydra.searchpath=[file://{EXAMPLES / 'conf'}]"
print(bench_run(searchpath, "system=pendulum", "method=wm", "gamma=10", "noise=0.1"))
print(bench_run(searchpath, "system=pendulum", "method=ukf", "noise=0.1"))
print(load(WORK).query("system == 'pendulum'")[["method", "test_rmse", "trivial_rmse"]])
