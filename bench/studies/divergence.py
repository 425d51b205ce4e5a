"""Why the paper's SGD fails at large gamma on some seeds: the first training steps of a run,
replayed (``divergence.csv`` beside the paper's tables; the REPORT reads it).

A Wang-Manchester network scales its input and its output by sqrt(gamma) around maps of gain
about 1 at initialization (orthogonal Cayley factors), so the initial map's gain, its loss and the
loss's gradient all grow with gamma; SGD at a fixed learning rate then takes a first step that
grows with gamma too. :func:`first_steps` measures that on one run's own data, initialization and
minibatch order, under ``method.init=glorot`` (the suite's default) and ``unit_gain``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

MAX_STEPS = 200  # steps replayed at most (batch 1: an epoch is 1600 steps; the failures come within ten)


def first_steps(overrides: list[str]) -> dict[str, float | int | None]:
    """Replay the first epoch's minibatch steps (at most :data:`MAX_STEPS`) of the run that
    ``overrides`` compose (a wm run):
    the initial loss and gradient norm, the first step's parameter change relative to the
    parameters' norm, the largest loss seen, and the step whose loss was not finite (None)."""
    import torch
    from hydra import compose, initialize_config_dir

    import bench.config  # noqa: F401 - registers the structured-config schema
    from bench.config.registry import CONF_DIR
    from bench.config.spec import resolve
    from bench.pipeline.data import dataset_for
    from bench.training.train import make_optimizer

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        spec = resolve(compose(config_name="config", overrides=overrides))
    data = dataset_for(spec)
    observer = spec.build_observer()
    stack = type(observer).build_stack([observer])
    observer.init_member(stack, 0, observer.init_generator(), torch.as_tensor(data.x_train.mean(0)))
    z, x = torch.as_tensor(data.z_train)[None], torch.as_tensor(data.x_train)[None]
    opt = make_optimizer(list(stack.parameters()), spec.train)
    order = torch.randperm(z.shape[1], generator=torch.Generator().manual_seed(observer.batch_seed()))
    params = list(stack.parameters())
    out: dict[str, float | int | None] = {"nonfinite_step": None, "max_loss": 0.0}
    bs = spec.train.batch_size
    for step in range(min(math.ceil(z.shape[1] / bs), MAX_STEPS)):
        batch = order[step * bs:(step + 1) * bs]
        loss, _ = stack.loss_and_grads(z[:, batch], x[:, batch], None)
        value = float(loss[0])
        if step == 0:
            before = torch.cat([p.detach().flatten() for p in params])
            out["initial_loss"] = value
            out["initial_grad"] = math.sqrt(sum(float(p.grad.pow(2).sum()) for p in params if p.grad is not None))
        if not math.isfinite(value):
            out["nonfinite_step"] = step
            break
        out["max_loss"] = max(float(out["max_loss"]), value)
        opt.step()
        if step == 0:
            after = torch.cat([p.detach().flatten() for p in params])
            out["first_step_rel"] = float((after - before).norm() / before.norm())
    return out


def diagnose(out_dir: Path, df: pd.DataFrame) -> Path | None:
    """``divergence.csv``: for every (experiment, noise, gamma) with a run that failed at its fit
    under the paper's SGD, the first steps of all its seeds under both initializations."""
    failed = df[(df.status == "failed:fit") & (df.method == "wm") & df.experiment.str.contains("sgd")]
    rows = []
    for (exp, noise, gamma), d in failed.groupby(["experiment", "noise", "gamma"]):
        for seed in sorted(df[(df.experiment == exp) & (df.noise == noise) & (df.gamma == gamma)].seed.unique()):
            for init in ("glorot", "unit_gain"):
                overrides = [f"+experiment={exp}", f"gamma={gamma:g}", f"noise={noise:g}", f"seed={int(seed)}",
                             f"method.init={init}"]
                rows.append({"experiment": exp, "noise": noise, "gamma": gamma, "seed": int(seed), "init": init,
                             "failed": bool(int(seed) in set(d.seed)), **first_steps(overrides)})
    if not rows:
        return None
    path = out_dir / "divergence.csv"
    pd.DataFrame(rows).to_csv(path, index=False, float_format="%.6g")
    return path


def summary(path: Path) -> list[str]:
    """The REPORT's lines on the failures, from ``divergence.csv``."""
    if not path.is_file():
        return []
    d = pd.read_csv(path)
    g = d[d.init == "glorot"]
    u = d[d.init == "unit_gain"]
    bad = g[g.failed]
    lines = ["", "## The failures at γ = 1000 under the paper's SGD", "",
             "Every failed run stopped at epoch 0 with a non-finite loss. Replaying each affected setting's first "
             f"epoch (at most {MAX_STEPS} steps) on its own data, initialization and minibatch order, for every seed "
             "(`divergence.csv`, "
             "written by `python -m bench.paper`; `bench/studies/divergence.py`):", "",
             "| experiment | σ | seed | failed | init | initial loss | initial gradient norm | first step / ‖θ‖ | "
             "largest loss | non-finite at step |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in d.itertuples():
        step = "-" if pd.isna(r.nonfinite_step) else f"{int(r.nonfinite_step)}"
        rel = "-" if pd.isna(getattr(r, "first_step_rel", np.nan)) else f"{r.first_step_rel:.3g}"
        lines.append(f"| {r.experiment} | {r.noise:g} | {r.seed} | {'yes' if r.failed else 'no'} | {r.init} | "
                     f"{r.initial_loss:.3g} | {r.initial_grad:.3g} | {rel} | {r.max_loss:.3g} | {step} |")
    lines += ["", f"With the default initialization the initial loss is {g.initial_loss.median():.3g} (median over "
              f"these replays) and the gradient's norm {g.initial_grad.median():.3g}: "
              f"the first SGD step at lr 1e-3 moves the parameters by {g.first_step_rel.median():.3g} times their norm "
              f"(median). The runs that failed took a first step of {bad.first_step_rel.median():.3g} times it and reached "
              f"a non-finite loss by step {int(bad.nonfinite_step.max()) if bad.nonfinite_step.notna().any() else '-'}; "
              "the others survived the same kind of step by the draw of their data and minibatch. The cause is the "
              "initial map's gain, which grows with γ, and a learning rate that does not shrink with it. The paper "
              "does not describe its initialization: with `method.init=unit_gain` (the same draw, the output layer's "
              f"Y divided by γ) the initial loss is {u.initial_loss.median():.3g}; the first steps still raise it "
              f"(to {u.max_loss.median():.3g}, median of the largest), the gradient's scale growing with γ as before, "
              f"but {int(u.nonfinite_step.notna().sum())} of {len(u)} replays reach a non-finite loss "
              f"(against {int(g.nonfinite_step.notna().sum())} of {len(g)}); the labelled variant's rows "
              "(`fig2_sgd_init`, `fig3_sgd_init`) are below."]
    return lines
