"""The command of :mod:`bench.studies.report`."""

from __future__ import annotations

import sys
from pathlib import Path

from bench.help import command_parser
from bench.store.results import load
from bench.studies.report import write_report
from bench.studies.study import read_timings


def main(argv: list[str] | None = None) -> int:
    parser = command_parser("python -m bench.report", "Write REPORT.md of the paper's reproduction from its folder's tables alone (runs.csv, "
                    "timings.csv, sample.csv): each claim of the paper, the number measured, a verdict.", """examples:
  python -m bench.report                  # results/paper/REPORT.md
  python -m bench.report /tmp/try         # another reproduction's folder

docs: docs/studies/paper.md""")
    parser.add_argument("dir", nargs="?", default=str(Path("results") / "paper"))
    out_dir = Path(parser.parse_args(argv).dir)
    print(write_report(out_dir, load(out_dir / "runs.csv"), read_timings(out_dir)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
