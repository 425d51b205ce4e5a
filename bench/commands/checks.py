"""``python -m bench.checks``: check systems as a user's own tests would (:mod:`systems.checks`):
the Jacobian against central differences of f, and f of one state against f of a batch."""

from __future__ import annotations

import sys

from bench.config.registry import get_system, options, system_class
from bench.help import command_parser
from bench.records import ConfigError
from systems.checks import assert_f_batches, jacobian_error

EPILOG = """examples:
  python -m bench.checks                                   # every system of the suite
  python -m bench.checks vanderpol lorenz
  PYTHONPATH=examples python -m bench.checks pendulum --searchpath examples/conf   # your own

docs: docs/extending.md"""


def main(argv: list[str] | None = None) -> int:
    parser = command_parser("python -m bench.checks", "Check systems: each one's Jacobian against central differences of its f, and f of one "
                    "state against f of a batch (bit for bit). One line per system; exit 1 if any fails.", EPILOG)
    parser.add_argument("systems", nargs="*", help="system names (default: every system option)")
    parser.add_argument("--searchpath", action="append", default=[], metavar="DIR",
                        help="a config folder of your own systems (as hydra.searchpath; repeatable)")
    parser.add_argument("--tol", type=float, default=1e-5, help="the Jacobian's largest relative gap (default 1e-5)")
    args = parser.parse_args(argv)
    names = args.systems or list(options("system", args.searchpath))
    failed = 0
    for name in names:
        try:
            system = system_class(name, args.searchpath)() if args.searchpath else get_system(name)
        except ConfigError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        err = jacobian_error(system)
        problems = [f"jacobian differs from finite differences of f by {err:.3g}"] if err > args.tol else []
        try:
            assert_f_batches(system)
        except AssertionError as exc:
            problems.append(str(exc))
        failed += bool(problems)
        print(f"[{'fail' if problems else 'ok'}] {name}: jacobian gap {err:.2g}" + "".join(f"; {p}" for p in problems))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
