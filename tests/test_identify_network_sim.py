"""Network identification on SimDAT-AV's own exported runs, against the simulator's truth.

For each vehicle preset (the default Golf on the packaged default drive, the RAV4 on
rav4_scenario.yaml): `simdat run --mode inprocess`, `simdat export --format candump`, read the
log back as any log, identify, and compare with what the simulator used: the DBC's cycle times
and send types, the ECU timing model's oscillator drift per ECU and jitter scale per message
(drawn from the model with the run seed), and the DBC's counters and checksums.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cantools
import numpy as np
import pyarrow.parquet as pq
import pytest

from simdat_ids.detection.frames import FrameBatch
from simdat_ids.evaluation.log_reader import read_log
from simdat_ids.identify.network import NetworkIdentification, identify_network
from simdat_supervisor import cli
from simdat_vehicle.can.database import SEND_CYCLIC, VehicleNetwork
from simdat_vehicle.can.ecu_timing import EcuTiming, default_ecu_timing
from simdat_vehicle.vehicle_params import PRESETS, load_vehicle_params

CONFIG = Path(__file__).resolve().parents[1] / 'ros_ws/src/simdat_vehicle/simdat_vehicle/config'
DBC_DIR = CONFIG.parent / 'dbc'
SEED = 42
ECUS = ('BRAKE', 'POWERTRAIN', 'SENSOR')
JITTER_MIN_BOUND_NS = 500_000
"""On bus times the jitter scale is checked where its bound scale x period is >= 0.5 ms, two
frame times at 500 kbit/s: below that the arbitration wait is as large as the jitter
(measured on the release times the model drew, the same ids are within 10 %: the test below)."""
MIN_FRAMES = 1000
"""Ids held to 10 % on jitter: those with enough frames for their own shape (jitter.py
MIN_SHAPE_FRAMES); SENSOR_STATUS (600 frames in 60 s) and GEAR_PACKET (120) use their class's
shape and are printed by bench/identify_network.py, not asserted."""


@dataclass(frozen=True)
class Case:
    preset: str
    scenario: str
    dbc: str
    duration_s: str


# The whole drives (60 s and 120 s): two ECUs 2.4 ppm apart (Golf seed 42: BRAKE +21.8,
# POWERTRAIN +19.4 ppm) are told apart at 60 s; at 40 s their skews' standard errors overlap.
CASES = (Case('golf7_1.4tsi_dsg', 'default_scenario.yaml', 'simdat_vehicle.dbc', '60'),
         Case('rav4_2018_2.5', 'rav4_scenario.yaml', 'toyota_new_mc_pt.dbc', '120'))


@dataclass(frozen=True)
class Identified:
    case: Case
    bus: NetworkIdentification
    """From the exported candump log (bus times, microseconds)."""
    release: NetworkIdentification
    """From the release instants the ECU timing model drew (the run's queued_time_ns)."""


@pytest.fixture(scope='module', params=CASES, ids=[c.preset for c in CASES])
def case(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
         ) -> tuple[Case, NetworkIdentification]:
    c: Case = request.param
    return c, _identified(c, tmp_path_factory).bus


_CACHE: dict[str, Identified] = {}


def _identified(c: Case, tmp_path_factory: pytest.TempPathFactory) -> Identified:
    if c.preset in _CACHE:
        return _CACHE[c.preset]
    out = tmp_path_factory.mktemp(c.preset)
    run = out / 'run'
    assert cli.main(['run', '--scenario', str(CONFIG / c.scenario), '--seed', str(SEED),
                     '--mode', 'inprocess', '--duration', c.duration_s, '--out', str(run),
                     '--quiet']) == 0
    log = out / 'run.log'
    assert cli.main(['export', str(run), '--format', 'candump', '--out', str(log)]) == 0
    batch, report = read_log(log)
    assert report.rejected == ()
    table = pq.read_table(run / 'parquet' / 'can_frames.parquet').to_pydict()
    t = np.array(table['queued_time_ns'], np.int64)
    order = np.argsort(t, kind='stable')
    released = FrameBatch.from_arrays(t[order], np.array(table['arbitration_id'])[order],
                                      np.zeros((t.shape[0], 8), np.uint8))
    _CACHE[c.preset] = Identified(c, identify_network(batch), identify_network(released))
    return _CACHE[c.preset]


@pytest.fixture(scope='module', params=CASES, ids=[c.preset for c in CASES])
def released(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
             ) -> tuple[Case, NetworkIdentification]:
    c: Case = request.param
    return c, _identified(c, tmp_path_factory).release


def _network(c: Case) -> VehicleNetwork:
    return VehicleNetwork.for_vehicle(load_vehicle_params(PRESETS[c.preset]).can)


def test_periods_exact_and_send_types(case) -> None:  # type: ignore[no-untyped-def]
    c, found = case
    by_key = found.by_key()
    specs = [s for e in ECUS for s in _network(c).specs_sent_by(e) if s.cyclic]
    assert sorted(by_key) == sorted(s.frame_id for s in specs)
    for spec in specs:
        f = by_key[spec.frame_id]
        assert f.timing.period_ns == spec.cycle_time_ns, spec.name
        assert f.dlc == spec.length, spec.name
        allowed = {'cyclic'} if spec.send_type == SEND_CYCLIC else {'cyclic', 'mixed'}
        assert f.timing.send_type in allowed, spec.name


def test_skew_per_ecu_within_ten_percent_of_the_drawn_drift(case) -> None:  # type: ignore[no-untyped-def]
    c, found = case
    by_key = found.by_key()
    params = default_ecu_timing()
    network = _network(c)
    senders = []
    for ecu in ECUS:
        keys = {s.frame_id for s in network.specs_sent_by(ecu) if s.cyclic}
        if not keys:
            continue
        drift = EcuTiming(params, ecu, SEED).clock.drift_ppm
        groups = {by_key[k].ecu for k in keys}
        assert len(groups) == 1 and None not in groups, (ecu, groups)  # one clock, one group
        # The ECU's skew: inverse-variance mean of its ids' skews.
        w = np.array([by_key[k].timing.skew_se_ppm ** -2 for k in sorted(keys)])
        skew = float(np.sum(w * [by_key[k].timing.skew_ppm for k in sorted(keys)]) / w.sum())
        expected = -drift / (1.0 + drift * 1e-6)  # a fast clock shortens the period
        assert abs(skew - expected) <= 0.1 * abs(expected), (ecu, skew, drift)
        senders.append((groups.pop(), keys))
    # ECUs with different crystals are different groups (seed 42: drifts 2.4 ppm apart and more).
    assert len({g for g, _ in senders}) == len(senders)
    for name, keys in senders:
        group = next(g for g in found.ecus if g.name == name)
        assert set(group.keys) == keys


def test_jitter_scale_within_ten_percent_of_the_drawn_one(case) -> None:  # type: ignore[no-untyped-def]
    c, found = case
    by_key = found.by_key()
    params = default_ecu_timing()
    network = _network(c)
    checked = 0
    for ecu in ECUS:
        timing = EcuTiming(params, ecu, SEED)
        for spec in network.specs_sent_by(ecu):
            if not spec.cyclic:
                continue
            scale = timing.cyclic(spec.name, spec.cycle_time_ns, spec.start_delay_ns).scale
            if scale * spec.cycle_time_ns < JITTER_MIN_BOUND_NS:
                continue
            if by_key[spec.frame_id].span.frames < MIN_FRAMES:
                continue
            jitter = by_key[spec.frame_id].jitter
            assert jitter is not None, spec.name
            assert abs(jitter.scale / scale - 1.0) <= 0.1, (spec.name, jitter.scale, scale)
            checked += 1
    assert checked >= 4


def test_jitter_of_the_release_instants_within_ten_percent(released) -> None:  # type: ignore[no-untyped-def]
    """Without the bus in between, every id with enough frames meets the 10 %."""
    c, found = released
    by_key = found.by_key()
    params = default_ecu_timing()
    network = _network(c)
    for ecu in ECUS:
        timing = EcuTiming(params, ecu, SEED)
        for spec in network.specs_sent_by(ecu):
            if not spec.cyclic or by_key[spec.frame_id].span.frames < MIN_FRAMES:
                continue
            scale = timing.cyclic(spec.name, spec.cycle_time_ns, spec.start_delay_ns).scale
            jitter = by_key[spec.frame_id].jitter
            assert jitter is not None, spec.name
            assert abs(jitter.scale / scale - 1.0) <= 0.1, (spec.name, jitter.scale, scale)


def test_counters_and_checksums_are_the_dbcs(case) -> None:  # type: ignore[no-untyped-def]
    c, found = case
    db = cantools.database.load_file(str(DBC_DIR / c.dbc), strict=False)
    network = _network(c)
    expected = []
    for ecu in ECUS:
        for spec in network.specs_sent_by(ecu):
            entry: dict[str, object] = {'message': spec.name}
            if spec.crc_signal is not None and spec.e2e_data_id is not None:
                entry.update({'checksum': 'autosar_e2e_p1', 'checksum_signal': spec.crc_signal,
                              'data_id': spec.e2e_data_id})
            if spec.checksum == 'toyota':
                entry['checksum'] = 'toyota'
            if spec.counter_signal is not None:
                entry.update({'counter_signal': spec.counter_signal, 'counter_modulo': 15})
            if len(entry) > 1:
                expected.append(entry)
    fragment = found.profile_fragment(db)
    key = sorted
    assert key(fragment['integrity'], key=lambda e: e['message']) \
        == key(expected, key=lambda e: e['message'])
    assert fragment['provenance']['network_unmapped'] == 'none'
