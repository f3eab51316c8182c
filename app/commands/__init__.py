"""Command-line verbs. Each module defines ``add_parser(subparsers)`` and stays thin: it parses arguments and
calls a loop function that takes its collaborators as arguments (tested directly)."""

VERBS = ("predict", "sim", "doll")
"""Modules of this package that provide a verb, in the order ``arcsnake --help`` lists them."""
