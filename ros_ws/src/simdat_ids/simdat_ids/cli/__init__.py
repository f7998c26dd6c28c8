"""`simdat ids ...`: the IDS subcommands (eval, train, sim-eval, ...) under one parser.

The supervisor's ``simdat`` entry point mounts them with ``add_subparser(subparsers)``;
``python -m simdat_ids.cli`` runs them standalone.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import Any

from simdat_ids.cli import benchmark as benchmark_cli
from simdat_ids.cli import crossval as crossval_cli
from simdat_ids.cli import eval as eval_cli
from simdat_ids.cli import masquerade as masquerade_cli
from simdat_ids.cli import road_table as road_table_cli
from simdat_ids.cli import score as score_cli
from simdat_ids.cli import sim_eval as sim_eval_cli
from simdat_ids.cli import train as train_cli
from simdat_ids.cli.errors import run_handler


def add_subparser(subparsers: Any) -> argparse.ArgumentParser:
    """Mount `ids` and its subcommands on a parent parser."""
    parser = subparsers.add_parser('ids',
                                   help='attack detection: eval, train, crossval, sim-eval,'
                                        ' road-table, score, benchmark, masquerade')
    add_commands(parser)
    return parser


def add_commands(parser: argparse.ArgumentParser) -> None:
    """The eval, train, crossval, sim-eval, road-table, score, benchmark and masquerade
    subcommands."""
    sub = parser.add_subparsers(dest='ids_command', required=True)
    for module in (eval_cli, train_cli, crossval_cli, sim_eval_cli, road_table_cli, score_cli,
                   benchmark_cli, masquerade_cli):
        module.add_subparser(sub)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m simdat_ids.cli``: the same commands and error handling as ``simdat ids``."""
    parser = argparse.ArgumentParser(prog='simdat ids')
    parser.add_argument('--debug', action='store_true', help='show tracebacks on errors')
    add_commands(parser)
    args = parser.parse_args(argv)
    return run_handler(args.handler, args)


if __name__ == '__main__':
    sys.exit(main())
