"""ids-transfer at reduced size: both calibrations always; the ROAD scoring when data exists."""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import pytest

from simdat_supervisor.cli import experiment as cli_experiment
from simdat_supervisor.experiments import ids_transfer


def _road_dir() -> Path:
    # ../shared/data/road from the repository root; a git worktree sits deeper, so look up.
    for parent in Path(__file__).resolve().parents[4:]:
        if (parent / '..' / 'shared' / 'data' / 'road').is_dir():
            return parent / '..' / 'shared' / 'data' / 'road'
    return Path(__file__).resolve().parents[4] / '..' / 'shared' / 'data' / 'road'


ROAD = _road_dir()
# (TP, FP) of all rules together per capture, both variants (the same at this size: the
# transferred tolerances are floored by ROAD's own), from `simdat experiment ids-transfer
# --n 1 --duration 2`; FP fell from 361 and 17 when only the frame nearest a slot moves the
# clock-offset grid (fc5b417).
OVERALL = {'correlated_signal_attack': (2087, 358), 'fuzzing_attack': (588, 12),
           'reverse_light_off_attack': (673, 2)}


def rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline='', encoding='utf-8') as stream:
        return list(csv.DictReader(stream))


@pytest.fixture(scope='module')
def result(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp('ids') / 'ids-transfer'
    parser = argparse.ArgumentParser(prog='simdat')
    cli_experiment.add_subparser(parser.add_subparsers())
    args = parser.parse_args(['experiment', 'ids-transfer', '--out', str(out), '--n', '1',
                              '--duration', '2'])
    assert int(args.handler(args)) == 0
    return out


def test_calibrations(result: Path) -> None:
    tol = {r['quantity']: r for r in rows(result / 'tolerances.csv')}
    late = tol['timing late / period (q99)']
    assert float(late['baseline']) == 0.0  # perfect timing: no residual at all
    assert float(late['SimDAT-AV']) == pytest.approx(0.133665, abs=5e-5)  # ECU timing model
    assert float(late['ROAD_benign_reference']) == pytest.approx(0.271654, abs=1e-6)
    assert float(tol['burst max count / expected']['baseline']) == 1.0
    assert 'no engine' in tol['engine/gear coupling tol (eq. 4)']['transfers_to_ROAD']
    assert (result / 'model-baseline.json').is_file()
    assert (result / 'model-SimDAT-AV.json').is_file()


def test_road_scores(result: Path) -> None:
    if not (ROAD / 'metadata.json').is_file():
        pytest.skip(f'ROAD captures absent: {ROAD.resolve()} (shared data not mounted)')
    table = rows(result / 'table.csv')
    variants = {r['variant'] for r in table}
    assert variants == set(ids_transfer.VARIANTS)
    assert len(table) == len(ids_transfer.VARIANTS) * len(ids_transfer.CAPTURES) * len(
        ids_transfer.RULE_SETS)
    got = {(r['variant'], r['capture']): (int(r['TP']), int(r['FP']))
           for r in table if r['rules'] == 'overall'}
    expected = {(v, c): OVERALL[c] for v in ids_transfer.VARIANTS for c in OVERALL}
    # ROAD-own: the capture's own benign-start tolerances (wheel spread 1.75 % instead of 0)
    expected[('ROAD-own', 'correlated_signal_attack')] = (2087, 154)
    assert got == expected
    assert (result / 'ids_transfer.png').stat().st_size > 0
