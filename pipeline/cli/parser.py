"""The command-line parser every ``trunkstab`` subcommand shares (one-line errors, exit 2) and
the exit codes more than one subcommand returns."""

from __future__ import annotations

import argparse
from collections.abc import Callable

__all__ = ["EXIT_BAD_ARGUMENTS", "EXIT_BAD_RECORDING", "EXIT_INFEASIBLE", "EXIT_NOT_CONVERGED",
           "OneLineParser", "run_subcommands"]

EXIT_BAD_ARGUMENTS = 2
EXIT_INFEASIBLE = 3
EXIT_NOT_CONVERGED = 4  # also the failed time integration of wbv and iso2631 spinal-dose
EXIT_BAD_RECORDING = 5


class OneLineParser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2, no usage block
        self.exit(EXIT_BAD_ARGUMENTS, f"{self.prog}: error: {message}\n")


def run_subcommands(register: Callable, argv: list[str] | None = None) -> int:
    """Parse ``argv`` with the subcommands ``register(subparsers, parser_class)`` adds and
    run the chosen one: the stand-alone entry of a commands module (``python -m ...``)."""
    parser = OneLineParser(prog="trunkstab")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=OneLineParser)
    register(sub, OneLineParser)
    args = parser.parse_args(argv)
    return args.run(args)
