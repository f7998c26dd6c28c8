"""`simdat`: one entry point, one subcommand per module (cantools style).

Bad input of any package (SimdatError, VehicleError, IdsError, OSError) prints one line
``error: ...`` and exits 2 (simdat_ids.cli.errors); ``--debug``, before or after the
subcommand, shows the traceback.
"""

from __future__ import annotations

import argparse
import sys

from simdat_ids import cli as ids_cli
from simdat_ids.cli import identify as identify_cli
from simdat_ids.cli.errors import EXIT_BAD_INPUT, run_handler
from simdat_supervisor.cli import dataset as cli_dataset
from simdat_supervisor.cli import experiment as cli_experiment
from simdat_supervisor.cli import export as cli_export
from simdat_supervisor.cli import recover as cli_recover
from simdat_supervisor.cli import replay as cli_replay
from simdat_supervisor.cli import report as cli_report
from simdat_supervisor.cli import run as cli_run
from simdat_supervisor.cli import schema as cli_schema
from simdat_supervisor.cli import sweep as cli_sweep
from simdat_supervisor.cli import verify as cli_verify
from simdat_supervisor.errors import SimdatError

EXIT_ERROR = EXIT_BAD_INPUT


def build_parser() -> argparse.ArgumentParser:
    """The simdat argument parser: one subparser per subcommand module."""
    parser = argparse.ArgumentParser(prog='simdat', description='SimDAT-AV: deterministic '
                                     'simulation for automotive intrusion detection.')
    parser.add_argument('--debug', action='store_true', help='show tracebacks on errors')
    subparsers = parser.add_subparsers(dest='command', required=True, metavar='COMMAND')
    cli_run.add_subparser(subparsers)
    cli_verify.add_subparser(subparsers)
    cli_replay.add_subparser(subparsers)
    cli_recover.add_subparser(subparsers)
    cli_export.add_subparser(subparsers)
    cli_report.add_subparser(subparsers)
    ids_cli.add_subparser(subparsers)
    identify_cli.add_subparser(subparsers)
    cli_experiment.add_subparser(subparsers)
    cli_sweep.add_subparser(subparsers)
    cli_dataset.add_subparser(subparsers)
    cli_schema.add_subparser(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Parse ``argv`` and run the subcommand: bad input of any package is one line, exit 2."""
    parser = build_parser()
    args = parser.parse_args(argv)
    return run_handler(args.handler, args, roots=(SimdatError,))


if __name__ == '__main__':
    sys.exit(main())
