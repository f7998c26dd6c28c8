"""Error handling shared by every `simdat` command: one exit code for bad input, --debug.

Handlers raise; they never print errors themselves. :func:`run_handler` turns an error of any
package's root (``IdsError``, ``VehicleError`` and whatever ``roots`` adds, e.g. the
supervisor's ``SimdatError``) or an ``OSError`` into one line ``error: ...`` on stderr and exit
code :data:`EXIT_BAD_INPUT`; ``--debug`` re-raises it with its traceback. A warning (a DBC
loaded without strict checks, a log of several buses) is one line ``warning: ...`` too.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from collections.abc import Callable
from typing import Any

from simdat_ids.errors import IdsError
from simdat_vehicle.errors import VehicleError

EXIT_BAD_INPUT = 2
"""Exit code of every command on bad input (file, key, value, option)."""
EXIT_INTERRUPTED = 130
"""Exit code after Ctrl-C (128 + SIGINT)."""
ERROR_ROOTS: tuple[type[BaseException], ...] = (IdsError, VehicleError, OSError)


def add_debug_alias(parser: argparse.ArgumentParser) -> None:
    """Accept ``--debug`` after a subcommand too, without hiding the top-level one.

    ``default=SUPPRESS``: an unset subcommand flag leaves ``simdat --debug``'s value alone
    (argparse would otherwise overwrite it with False).
    """
    parser.add_argument('--debug', action='store_true', default=argparse.SUPPRESS,
                        help=argparse.SUPPRESS)


def one_line(err: BaseException) -> str:
    """The error's message on one line (OSError: its text and the file it names)."""
    if isinstance(err, OSError) and err.filename is not None and err.strerror:
        text = f'{err.filename}: {err.strerror}'
    else:
        text = str(err) or type(err).__name__
    return ' '.join(text.split())


def _warning_line(message: Warning | str, category: type[Warning], filename: str,
                  lineno: int, file: Any = None, line: str | None = None) -> None:
    """``warnings.showwarning`` as one line on stderr (no source location)."""
    del category, filename, lineno, file, line
    print(f'warning: {" ".join(str(message).split())}', file=sys.stderr)


def run_handler(handler: Callable[[argparse.Namespace], Any], args: argparse.Namespace,
                roots: tuple[type[BaseException], ...] = ()) -> int:
    """Run a command's handler; bad input -> one line and exit 2, Ctrl-C -> exit 130."""
    debug = bool(getattr(args, 'debug', False))
    try:
        with warnings.catch_warnings():
            if not debug:   # --debug keeps Python's form, with the place that warned
                warnings.showwarning = _warning_line
            return int(handler(args))
    except (*roots, *ERROR_ROOTS) as err:
        if debug:
            raise
        print(f'error: {one_line(err)}', file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        if debug:
            raise
        print('error: interrupted', file=sys.stderr)
        return EXIT_INTERRUPTED
