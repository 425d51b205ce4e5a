"""The fast Adam step (bench.train.make_stepper) is torch's Adam.step bit for bit."""

from __future__ import annotations

import torch

from bench.train import TrainConfig, make_optimizer, make_stepper


def _run(fast: bool, n_steps: int = 12, schedule: bool = True) -> list[torch.Tensor]:
    gen = torch.Generator().manual_seed(0)
    params = [torch.nn.Parameter(torch.randn(5, 3, 4, generator=gen, dtype=torch.float64)),
              torch.nn.Parameter(torch.randn(5, 7, generator=gen, dtype=torch.float64))]
    opt = make_optimizer(params, TrainConfig(lr=0.05))
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=4, eta_min=1e-3) if schedule else None
    step = make_stepper(opt) if fast else opt.step
    for i in range(n_steps):
        for j, p in enumerate(params):
            # a missing gradient at step 5 (as after a non-finite loss) goes through opt.step
            p.grad = None if (i == 5 and j == 1) else torch.sin(p.detach() * (i + 1)) + 0.1 * i
        step()
        if sched is not None and i % 3 == 2:
            sched.step()
    return [p.detach().clone() for p in params]


def test_fast_adam_step_equals_adam_step_bit_for_bit() -> None:
    for schedule in (True, False):
        ref, fast = _run(False, schedule=schedule), _run(True, schedule=schedule)
        assert all(torch.equal(a, b) for a, b in zip(ref, fast, strict=True))
    # and the parameters did move (the comparison is not between two untouched sets)
    gen = torch.Generator().manual_seed(0)
    start = torch.randn(5, 3, 4, generator=gen, dtype=torch.float64)
    assert not torch.equal(start, _run(True)[0])


def test_a_refused_kernel_call_falls_back_to_adam_step(monkeypatch) -> None:
    ref = _run(False)
    kernel = torch._fused_adam_
    refusals = []

    def strict(*args, **kwargs):  # noqa: ANN002, ANN003, ANN202 - a torch wanting grad_scale
        if "grad_scale" not in kwargs:  # Adam.step passes it, the fast step does not
            refusals.append(1)
            raise TypeError("_fused_adam_() missing required argument 'grad_scale'")
        return kernel(*args, **kwargs)

    monkeypatch.setattr(torch, "_fused_adam_", strict)
    fast = _run(True)
    assert all(torch.equal(a, b) for a, b in zip(ref, fast, strict=True))
    assert len(refusals) == 1  # tried once, then Adam.step for good


def test_stepper_is_plain_step_for_sgd() -> None:
    p = torch.nn.Parameter(torch.zeros(3, dtype=torch.float64))
    opt = make_optimizer([p], TrainConfig(optimizer="sgd", lr=0.5))
    step = make_stepper(opt)
    p.grad = torch.ones(3, dtype=torch.float64)
    step()
    assert torch.equal(p.detach(), torch.full((3,), -0.5, dtype=torch.float64))
