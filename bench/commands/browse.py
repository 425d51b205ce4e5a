"""The command of :mod:`bench.studies.browse`."""

from __future__ import annotations

import sys
from pathlib import Path

from bench.help import command_parser
from bench.studies.browse import EPILOG, write_site
from bench.studies.table_plot import PlotError


def main(argv: list[str] | None = None) -> int:
    parser = command_parser("python -m bench.browse", "Write a static results browser (open SITE/index.html from disk): per table, its runs "
                    "sortable and filterable, interactive plots, the study's REPORT and each run's config.", EPILOG)
    parser.add_argument("dirs", nargs="+", help="results folders (or runs.csv files)")
    parser.add_argument("--out", default="outputs/site",
                        help="the site's folder: new, empty or the browser's own (default: outputs/site)")
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    try:
        pages = write_site([Path(d) for d in args.dirs], Path(args.out))
    except (FileNotFoundError, PlotError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {Path(args.out) / 'index.html'} ({len(pages)} table pages)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
