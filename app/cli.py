"""``arcsnake``: the command line of the operator station.

Every verb lives in :mod:`app.commands` as a module with ``add_parser(subparsers)``; a verb whose module is not
there yet is simply absent from ``--help``.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from app.commands import VERBS


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every available verb."""
    parser = argparse.ArgumentParser(
        prog="arcsnake",
        description="Operator station for ARCSnake-class screw-propelled snake robots.",
    )
    sub = parser.add_subparsers(dest="verb", metavar="VERB")
    for verb in VERBS:
        try:
            module = importlib.import_module(f"app.commands.{verb}")
        except ModuleNotFoundError as exc:
            if exc.name == f"app.commands.{verb}":
                continue
            raise
        module.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``arcsnake`` console script; returns the process exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except BrokenPipeError:  # `arcsnake predict ... | head`: the reader left; not an error of ours
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    sys.exit(main())
