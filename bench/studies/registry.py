"""The shipped studies: each one's command, its results folder and the experiments its sweeps
run (the default run's and the parts run apart), for the command that regenerates every
shipped result (:mod:`bench.studies.all`) and for the tests that compose every job."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field


@dataclass(frozen=True)
class Study:
    name: str  # the study's module under bench.studies, and its command ``python -m bench.NAME``
    folder: str  # its folder under results/
    experiments: list[str]  # the default run's sweeps
    parts: dict[str, list[str]] = field(default_factory=dict)  # --only PART: its sweeps, run apart
    reuses_studies: bool = False  # its command reads the studies' tables (--studies DIR): run after them

    def all_experiments(self) -> list[str]:
        return [*self.experiments, *(e for part in self.parts.values() for e in part)]

    def jobs(self, extra: Sequence[str] = (), parts: bool = True) -> list[list[str]]:
        """Every job's overrides, as the study's command expands its sweeps, each with ``extra``
        appended (``results_dir=...``): the default run's sweeps, and with ``parts`` the parts'."""
        from bench.studies.study import experiment_jobs
        from bench.sweep.batched import expand

        names = self.all_experiments() if parts else self.experiments
        parsed: dict = {}
        return [job for e in names for one in experiment_jobs(e, []) for job in expand([*one, *extra], parsed)]


def studies() -> list[Study]:
    """Every shipped study, in the order the regenerating command runs them (the leaderboard,
    which reuses the studies' rows, last)."""
    from bench.studies import baselines, designs, filters, inputs, labels, paper, pendulum, qube

    return [
        Study("paper", "paper", list(paper.EXPERIMENTS), {e: [e] for e in paper.EXTRA_EXPERIMENTS}),
        Study("qube", "qube", list(qube.EXPERIMENTS)),
        Study("pendulum", "double_pendulum", list(pendulum.EXPERIMENTS)),
        Study("designs", "designs", list(designs.EXPERIMENTS)),
        Study("inputs", "inputs", list(inputs.EXPERIMENTS), {k: v[0] for k, v in inputs.APART.items()}),
        Study("baselines", "baselines", list(baselines.EXPERIMENTS)),
        Study("labels", "labels", list(labels.EXPERIMENTS)),
        Study("filters", "filters", list(filters.EXPERIMENTS)),
        Study("leaderboard", "leaderboard", [], reuses_studies=True),
    ]
