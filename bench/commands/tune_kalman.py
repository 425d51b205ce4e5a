"""The command of :mod:`bench.studies.tune_kalman`."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from bench.config.registry import get_system, options
from bench.help import command_parser
from bench.store.results import load
from bench.studies.tune_kalman import choose, sweep, write_table
from methods.kalman_base import TUNING_FILE


def main(argv: list[str] | None = None) -> int:
    parser = command_parser("python -m bench.tune_kalman", "Choose the Kalman filters' process noise q per system and per test-noise sigma on held-out "
                    "seeds, and write the table the runs read.", """examples:
  python -m bench.tune_kalman                          # every simulated system -> ./kalman.yaml
  python -m bench.tune_kalman --systems vanderpol --out /tmp/kalman.yaml

Copy the table to conf/tuning/kalman.yaml of a checkout to make it the suite's. docs: docs/methods/kalman.md""")
    simulated = [s for s in options("system") if not get_system(s).recorded]  # a recording has no simulator to tune on
    parser.add_argument("--systems", nargs="*", default=simulated, choices=simulated, metavar="SYSTEM")
    parser.add_argument("--work-dir", default=str(Path("outputs") / "tune_kalman"))
    parser.add_argument("--out", default="kalman.yaml",
                        help=f"the table (default ./kalman.yaml; the suite reads {TUNING_FILE})")
    parser.add_argument("overrides", nargs="*", help="extra Hydra overrides for every sweep")
    args = parser.parse_args(argv)
    work_dir = Path(args.work_dir)
    start = time.perf_counter()
    for system in args.systems:
        code = sweep(system, work_dir, args.overrides)
        if code == 2:
            return 2
    table, losses = choose(load(work_dir))
    write_table(Path(args.out), table, losses, args.systems)
    for system, methods in table.items():
        for method, qs in methods.items():
            print(f"[tune] {system} {method}: " + ", ".join(f"σ={s:g}: q={q:g}" for s, q in qs.items()))
    print(f"[tune] wrote {args.out} ({time.perf_counter() - start:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
