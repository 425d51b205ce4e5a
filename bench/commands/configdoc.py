"""``python -m bench.configdoc``: write the configuration reference (:mod:`bench.config.reference`)."""

from __future__ import annotations

import sys
from pathlib import Path

from bench.config.reference import OUT, page
from bench.help import command_parser


def main(argv: list[str] | None = None) -> int:
    parser = command_parser(
        "python -m bench.configdoc",
        "Write the configuration reference: every config key with its type, default, allowed "
        "range and meaning, generated from the records that check them.",
        """examples:
  python -m bench.configdoc                   # docs/configuration.md under the current folder
  python -m bench.configdoc /tmp/keys.md

docs: docs/configuration-guide.md""")
    parser.add_argument("path", nargs="?", default=str(OUT), help=f"where (default {OUT})")
    path = Path(parser.parse_args(sys.argv[1:] if argv is None else argv).path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(page())
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
