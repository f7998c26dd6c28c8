"""`simdat verify RUN_A RUN_B`: exit 0 iff two runs are byte-identical."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from simdat_supervisor.manifest import artifact_hashes, read_manifest


def add_subparser(subparsers: Any) -> None:
    parser = subparsers.add_parser('verify', help='compare two runs byte for byte',
                                   description=__doc__)
    parser.add_argument('run_a', type=Path)
    parser.add_argument('run_b', type=Path)
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    a, b = read_manifest(args.run_a), read_manifest(args.run_b)
    for run_dir, manifest in ((args.run_a, a), (args.run_b, b)):
        on_disk = artifact_hashes(run_dir)
        for name, digest in manifest['artifacts'].items():
            if on_disk.get(name) != digest:
                print(f'{run_dir}: {name} does not match its manifest (modified or truncated)')
                return 1
    for topic in sorted(set(a['streams']) | set(b['streams'])):
        if a['streams'].get(topic) != b['streams'].get(topic):
            print(f'streams differ: first divergent stream {topic}')
            return 1
    if a['artifacts'] != b['artifacts']:
        names = sorted(set(a['artifacts']) | set(b['artifacts']))
        first = next(n for n in names if a['artifacts'].get(n) != b['artifacts'].get(n))
        print(f'artifacts differ: {first}')
        return 1
    print(f'identical: {len(a["streams"])} streams, {len(a["artifacts"])} artifacts, '
          f'{a["ticks"]} ticks')
    return 0
