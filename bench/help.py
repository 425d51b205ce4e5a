"""The command lines' help pages: a description, examples and where the docs are."""

from __future__ import annotations

import argparse


def command_parser(prog: str, description: str, epilog: str) -> argparse.ArgumentParser:
    """An ``ArgumentParser`` whose ``--help`` shows ``description`` and, as written, ``epilog``
    (the examples and the docs' page)."""
    return argparse.ArgumentParser(prog=prog, description=description, epilog=epilog,
                                   formatter_class=argparse.RawDescriptionHelpFormatter)
