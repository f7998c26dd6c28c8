"""The CAN-log option every log-reading command shares."""

from __future__ import annotations

import argparse


def add_channel(parser: argparse.ArgumentParser) -> None:
    """``--channel IF``: read only the frames of one interface of a multi-bus log."""
    parser.add_argument('--channel', metavar='IF',
                        help='read only the frames of this interface (candump IF column, '
                             'python-can channel) of a log that holds several buses')
