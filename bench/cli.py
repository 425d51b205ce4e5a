"""``kkl-bench SUBCOMMAND ...``: the suite's commands behind one console script.

``kkl-bench run system=lorenz method=wm gamma=10`` is ``python -m bench.run system=lorenz
method=wm gamma=10``; every subcommand takes the same arguments as its module (``kkl-bench
SUBCOMMAND --help``).
"""

from __future__ import annotations

import runpy
import sys

# subcommand -> (module, what it does)
COMMANDS = {
    "run": ("bench.run", "one run, or a sweep with -m (Hydra overrides)"),
    "paper": ("bench.paper", "reproduce the paper's case study into results/paper/"),
    "qube": ("bench.qube", "the Qube hardware study into results/qube/"),
    "pendulum": ("bench.pendulum", "the double pendulum study into results/double_pendulum/"),
    "designs": ("bench.designs", "the Lipschitz designs study into results/designs/"),
    "inputs": ("bench.inputs", "the systems-with-inputs study into results/inputs/"),
    "labels": ("bench.labels", "the label-budget study into results/labels/"),
    "filters": ("bench.filters", "the learned-filters study into results/filters/"),
    "baselines": ("bench.baselines", "learned observers against filters on learned or wrong models into results/baselines/"),
    "leaderboard": ("bench.leaderboard", "every shipped design on every task, ranked, into results/leaderboard/"),
    "score": ("bench.score", "score your own observer on the tasks, among the shipped designs"),
    "estimate": ("bench.estimate", "apply a trained observer to a recording (CSV in, CSV out)"),
    "lipschitz": ("bench.lipschitz", "certify a saved network (weights.npz)"),
    "plot": ("bench.plot", "a figure from any results folder (--paper: the paper's figures)"),
    "browse": ("bench.browse", "a static results browser of results folders"),
    "report": ("bench.report", "write a reproduction's REPORT.md from its tables"),
    "results": ("bench.results", "summarize a runs.csv, its best row per method (--best), or compact it"),
    "checks": ("bench.checks", "check systems' Jacobians and batched f (yours too)"),
    "configdoc": ("bench.configdoc", "write the configuration reference"),
    "tune-kalman": ("bench.tune_kalman", "tune the Kalman filters' process noise"),
    "regenerate": ("bench.studies.all", "regenerate every shipped result and compare it with results/"),
}


def usage() -> str:
    width = max(len(c) for c in COMMANDS)
    lines = ["usage: kkl-bench SUBCOMMAND [ARGS ...]", "", "subcommands:"]
    lines += [f"  {name:<{width}}  {what}" for name, (_, what) in COMMANDS.items()]
    lines += ["", "examples:", "  kkl-bench run system=lorenz method=wm gamma=10",
              "  kkl-bench run -m hydra/launcher=batched gamma=1,10,100 seed=0,1,2",
              "  kkl-bench paper", "", "Each subcommand is also `python -m MODULE` (e.g. python -m bench.run)."]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if not args or args[0] in ("-h", "--help", "help"):
        print(usage())
        return 0 if args else 2
    name, rest = args[0], args[1:]
    if name not in COMMANDS:
        import difflib

        close = difflib.get_close_matches(name, COMMANDS, n=1)
        hint = f" (did you mean {close[0]}?)" if close else ""
        print(f"error: unknown subcommand {name!r}{hint}; allowed: {', '.join(COMMANDS)}", file=sys.stderr)
        return 2
    module = COMMANDS[name][0]
    sys.argv = [f"kkl-bench {name}", *rest]  # the module reads its own command line, as under python -m
    try:
        runpy.run_module(module, run_name="__main__", alter_sys=True)
    except SystemExit as exc:
        code = exc.code
        return code if isinstance(code, int) else (0 if code is None else 1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
