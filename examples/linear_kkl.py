"""A user's own observer: KKL with a linear inverse map x_hat = W z + b, fitted by ridge
regression on the training samples (z_i, x_i). Its record's fields are its ``method.*`` keys;
``build`` makes the observer; ``weights`` (a plain network with no hidden layer) gets the same
certificate columns as the neural methods."""

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from bench.records import nonneg
from methods.base import BuildContext, FitReport, MethodConfig, Observer


@dataclass(frozen=True, kw_only=True)
class LinearKKLConfig(MethodConfig):
    name: ClassVar[str] = "linear_kkl"
    ridge: float = nonneg(1e-6, "ridge penalty on W")

    def build(self, ctx: BuildContext) -> "LinearKKL":
        return LinearKKL(ctx.system, ctx.kkl, ctx.seed, self.ridge)


class LinearKKL(Observer):
    def __init__(self, system, kkl, seed: int, ridge: float) -> None:  # noqa: ANN001
        super().__init__(system, kkl, seed)
        self.ridge, self.weights = ridge, None

    def fit(self, data) -> FitReport:  # noqa: ANN001
        Z = np.hstack([data.z_train, np.ones((len(data.z_train), 1))])
        Wb = np.linalg.solve(Z.T @ Z + self.ridge * np.eye(Z.shape[1]), Z.T @ data.x_train)
        self.weights = [(Wb[:-1].T.copy(), Wb[-1].copy())]
        mse = [float(np.mean(np.sum((z @ Wb[:-1] + Wb[-1] - x) ** 2, -1)))
               for z, x in ((data.z_train, data.x_train), (data.z_val, data.x_val))]
        return FitReport(train_mse=mse[0], val_mse=mse[1], n_params=Wb.size)

    def estimate(self, t: np.ndarray, y: np.ndarray) -> np.ndarray:
        W, b = self.weights[0]
        return self.kkl.filter(y) @ W.T + b
