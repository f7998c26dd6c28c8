"""Resident memory of a long in-process run, start to end (issue 14: peak <= 300 MiB, flat).

Starts ``simdat run --mode inprocess`` (the default scenario, 30 min simulated unless told)
as a child process and samples its resident set (``/proc/PID/status`` VmRSS) every
``--every`` seconds of wall time, until it exits: the run itself and what the command does
after it (manifest, the detection summary it prints). The child's progress lines (one per
10 % of the ticks) mark where the simulation is. Prints the curve (RSS at each 10 % and at
the end), the peak (the child's ru_maxrss), a ``--json`` line, and draws the curve to
``--out`` (PNG) when asked. Asserts nothing.

    . tools/env.sh && python bench/memory.py [--duration 1800] [--scenario F] \
        [--out docs/figures/memory_rss.png] [--json]
    . tools/env.sh && python bench/memory.py --sim-eval RUN   # the end-of-run scoring alone
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / 'ros_ws/src/simdat_vehicle/simdat_vehicle/config/default_scenario.yaml'
PROGRESS = re.compile(r'(\d+)% \((\d+)/(\d+) ticks\)')
KIB_PER_MIB = 1024


def _rss_mib(pid: int) -> float | None:
    try:
        with open(f'/proc/{pid}/status') as status:
            for line in status:
                if line.startswith('VmRSS:'):
                    return int(line.split()[1]) / KIB_PER_MIB
    except OSError:
        return None
    return None


def measure(scenario: Path, duration_s: float, every_s: float,
            sim_eval: Path | None = None) -> dict:
    """Run the child, sample its RSS; the curve, progress marks and the peak.

    With ``sim_eval`` the child is ``simdat ids sim-eval RUN`` instead: the scoring that
    ``simdat run`` prints at the end of a run, alone, on an existing run folder.
    """
    with tempfile.TemporaryDirectory(prefix='simdat-memory-') as folder:
        cmd = [sys.executable, '-m', 'simdat_supervisor.cli', 'run', '--mode', 'inprocess',
               '--scenario', str(scenario), '--duration', str(duration_s),
               '--out', str(Path(folder) / 'run')]
        if sim_eval is not None:
            cmd = [sys.executable, '-m', 'simdat_supervisor.cli', 'ids', 'sim-eval',
                   str(sim_eval)]
        start = time.monotonic()
        log = open(Path(folder) / 'stdout.txt', 'w+')   # noqa: SIM115 - closed below
        child = subprocess.Popen(cmd, stdout=log, stderr=subprocess.PIPE, text=True)
        marks: list[tuple[float, int, int]] = []   # (wall s, ticks done, ticks planned)

        def read_progress() -> None:
            assert child.stderr is not None
            for line in child.stderr:
                match = PROGRESS.search(line)
                if match:
                    marks.append((time.monotonic() - start, int(match[2]), int(match[3])))

        reader = threading.Thread(target=read_progress, daemon=True)
        reader.start()
        samples: list[tuple[float, float]] = []
        while True:
            # wait4 without blocking: it reaps the child with its rusage (ru_maxrss = peak).
            pid, status, usage = os.wait4(child.pid, os.WNOHANG)
            if pid:
                child.returncode = os.waitstatus_to_exitcode(status)
                break
            rss = _rss_mib(child.pid)
            if rss is not None:
                samples.append((time.monotonic() - start, rss))
            time.sleep(every_s)
        wall_s = time.monotonic() - start
        log.seek(0)
        stdout = log.read()
        log.close()
        reader.join(timeout=5.0)
    if child.returncode != 0:
        sys.exit(f'the run failed with code {child.returncode}')
    peak = usage.ru_maxrss / KIB_PER_MIB
    return {'scenario': scenario.name, 'duration_s': duration_s, 'wall_s': wall_s,
            'samples': samples, 'marks': marks, 'peak_rss_mib': peak,
            'summary_tail': stdout.strip().splitlines()[-3:]}


def _rss_at(samples: list[tuple[float, float]], t_s: float) -> float:
    before = [rss for t, rss in samples if t <= t_s]
    return before[-1] if before else samples[0][1]


def draw(result: dict, out: Path) -> None:
    """The RSS curve against wall time, the 10 % marks and the end of the simulation."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    t = [s[0] for s in result['samples']]
    rss = [s[1] for s in result['samples']]
    fig, ax = plt.subplots(figsize=(8, 4), dpi=100)
    ax.plot(t, rss, lw=1.2, label='resident set (VmRSS)')
    for wall, done, total in result['marks']:
        ax.axvline(wall, color='0.85', lw=0.8, zorder=0)
        ax.text(wall, ax.get_ylim()[0], f'{100 * done // total}%', fontsize=7, ha='center',
                va='bottom', color='0.4')
    if result['marks']:
        ax.axvline(result['marks'][-1][0], color='tab:red', lw=1.0,
                   label='simulation done (then manifest + summary)')
    ax.axhline(300, color='tab:orange', ls='--', lw=1.0, label='target 300 MiB')
    ax.set_xlabel('wall time [s]')
    ax.set_ylabel('RSS [MiB]')
    ax.set_ylim(bottom=0, top=max(320.0, 1.1 * max(rss)))
    ax.set_title(f'simdat run --mode inprocess, {result["scenario"]}, '
                 f'{result["duration_s"] / 60:g} min simulated (peak '
                 f'{result["peak_rss_mib"]:.0f} MiB)', fontsize=9)
    ax.legend(fontsize=8, loc='lower right')
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, metadata={'Software': None})
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=1800.0, help='simulated seconds')
    parser.add_argument('--scenario', type=Path, default=SCENARIO)
    parser.add_argument('--every', type=float, default=0.5, help='sampling period [s, wall]')
    parser.add_argument('--out', type=Path, default=None, help='PNG of the curve')
    parser.add_argument('--json', action='store_true', help='also print one JSON line')
    parser.add_argument('--sim-eval', type=Path, default=None, metavar='RUN',
                        help='only the end-of-run scoring (simdat ids sim-eval RUN): its peak')
    args = parser.parse_args(argv)
    if args.sim_eval is not None:
        result = measure(args.scenario, args.duration, args.every, args.sim_eval)
        print(f'simdat ids sim-eval {args.sim_eval}: peak RSS {result["peak_rss_mib"]:.1f} MiB, '
              f'{result["wall_s"]:.1f} s wall')
        if args.json:
            print(json.dumps({'bench': 'memory', 'sim_eval': str(args.sim_eval),
                              'peak_rss_mib': round(result['peak_rss_mib'], 1)}))
        return
    result = measure(args.scenario, args.duration, args.every)
    samples = result['samples']
    print(f'{result["scenario"]}, {args.duration:g} s simulated, in-process: '
          f'{result["wall_s"]:.1f} s wall (shared machine: load {os.getloadavg()[0]:.1f})')
    print(f'{"at":>24s} {"RSS MiB":>8s}')
    for wall, done, total in result['marks']:
        print(f'{f"{100 * done // total}% ({done} ticks)":>24s} {_rss_at(samples, wall):8.1f}')
    print(f'{"after the run (exit)":>24s} {samples[-1][1]:8.1f}')
    end_run = result['marks'][-1][0] if result['marks'] else samples[-1][0]
    in_run = [rss for t, rss in samples if t <= end_run]
    after = [rss for t, rss in samples if t > end_run]
    print(f'peak RSS {result["peak_rss_mib"]:.1f} MiB (ru_maxrss); max during the run '
          f'{max(in_run):.1f} MiB, after it {max(after, default=float("nan")):.1f} MiB')
    if args.out is not None:
        draw(result, args.out)
        print(f'figure: {args.out}')
    if args.json:
        print(json.dumps({'bench': 'memory', 'scenario': result['scenario'],
                          'duration_s': args.duration, 'wall_s': round(result['wall_s'], 2),
                          'peak_rss_mib': round(result['peak_rss_mib'], 1),
                          'max_rss_in_run_mib': round(max(in_run), 1),
                          'max_rss_after_run_mib': round(max(after, default=0.0), 1),
                          'rss_at_deciles_mib': [round(_rss_at(samples, m[0]), 1)
                                                 for m in result['marks']]}))


if __name__ == '__main__':
    main()
