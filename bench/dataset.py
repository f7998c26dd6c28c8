"""Size and build time of a benchmark suite, measured on a subset of its seeds and scaled.

    . tools/env.sh && python bench/dataset.py [--suite standard] [--seeds K] [--workers N]
                                              [--out DIR]

Builds the suite's grid restricted to its first K seeds (default 1) with ``simdat dataset
build``'s code, then prints runs, bytes, wall time, CPU time (this process and its reaped Dask
worker processes) and load average, and scales them by the seed count to the whole suite: the
size scales exactly with the runs (same drive, other seeds), the time as measured here. The
CPU-time figure divided by the workers is what an idle machine would take.
"""

from __future__ import annotations

import argparse
import os
import resource
import tempfile
import time
from pathlib import Path

from simdat_supervisor.dataset.build import build_suite, plan_for
from simdat_supervisor.dataset.suites import load_suite_definition, spec_of


def _cpu_s() -> float:
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--suite', default='standard', help='suite name or file')
    parser.add_argument('--seeds', type=int, default=1, metavar='K',
                        help='build the first K seeds of the suite (default 1)')
    parser.add_argument('--workers', type=int, default=2, metavar='N')
    parser.add_argument('--out', type=Path, default=None, help='keep the subset suite here')
    args = parser.parse_args(argv)
    full = load_suite_definition(args.suite)
    seeds = sorted(full.definition.seeds)
    doc = {**full.document, 'name': f'{full.definition.name}_seeds{args.seeds}',
           'seeds': seeds[:args.seeds]}
    spec = spec_of(doc, full.path)
    full_runs = len(plan_for(full).runs)
    plan = plan_for(spec)
    with tempfile.TemporaryDirectory() as tmp:
        out = args.out or Path(tmp) / 'suite'
        cpu0, load0 = _cpu_s(), os.getloadavg()[0]
        start = time.monotonic()
        built = build_suite(plan, out, workers=args.workers)
        wall_s = time.monotonic() - start
        cpu_s = _cpu_s() - cpu0
        load1 = os.getloadavg()[0]
    scale = full_runs / built.runs
    print(f'subset:     {built.runs} of {full_runs} runs of {full.definition.name} '
          f'(seeds {", ".join(map(str, seeds[:args.seeds]))}), {args.workers} workers, '
          f'{os.cpu_count()} CPUs, load average {load0:.1f} -> {load1:.1f}')
    print(f'size:       {built.bytes} bytes ({built.bytes / 2 ** 20:.1f} MiB), '
          f'{built.bytes / built.runs / 2 ** 20:.2f} MiB per run')
    print(f'wall time:  {wall_s:.1f} s ({60 * built.runs / wall_s:.1f} runs/min)')
    print(f'CPU time:   {cpu_s:.1f} s ({cpu_s / built.runs:.2f} s per run)')
    print(f'scaled to {full_runs} runs: {built.bytes * scale / 2 ** 30:.2f} GiB, wall '
          f'{wall_s * scale / 3600:.2f} h at this load, CPU {cpu_s * scale / 3600:.2f} h '
          f'= {cpu_s * scale / args.workers / 60:.0f} min on {args.workers} idle cores')


if __name__ == '__main__':
    main()
