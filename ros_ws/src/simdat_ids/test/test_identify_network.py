"""Network identification (simdat_ids.identify.network) on traffic with known truth.

The release instants come from the simulator's own ECU timing model (``EcuTiming``), so the
truth (drawn drift per ECU, drawn jitter scale per message, nominal periods) is read from the
model with the seed; payloads are built with known counter and checksum schemes.
"""

from __future__ import annotations

import numpy as np
import pytest
from opendbc.car.crc import _gen_crc8_table, mk_crc8_fun
from opendbc.car.honda.hondacan import honda_checksum as opendbc_honda_checksum
from opendbc.car.toyota.toyotacan import toyota_checksum as opendbc_toyota_checksum

from simdat_ids.detection.frames import FrameBatch
from simdat_ids.identify import send_types
from simdat_ids.identify.network import NetworkIdentification, identify_network
from simdat_vehicle.can.e2e import COUNTER_MODULO, e2e_crc
from simdat_vehicle.can.ecu_timing import EcuTiming, EcuTimingParams, default_ecu_timing

SEED = 7
DURATION_NS = 60 * 10**9
# (ECU, CAN id, cycle [ms]): periods of the simulator's DBCs (10, 20, 100 ms) and of the
# RAV4 preset (12.5, 25 ms), one ECU per oscillator.
MESSAGES = (('A', 0x100, 10.0), ('A', 0x110, 20.0), ('A', 0x120, 100.0),
            ('B', 0x200, 10.0), ('B', 0x210, 12.5), ('B', 0x220, 25.0),
            ('C', 0x300, 20.0), ('C', 0x310, 50.0))


def _traffic(params: EcuTimingParams, seed: int = SEED
             ) -> tuple[FrameBatch, dict[int, tuple[str, float, float]]]:
    """Frames of MESSAGES on the model's schedule; truth per id: (ECU, drift ppm, scale)."""
    times, ids, truth = [], [], {}
    clocks = {ecu: EcuTiming(params, ecu, seed) for ecu in sorted({m[0] for m in MESSAGES})}
    for ecu, can_id, cycle_ms in MESSAGES:
        schedule = clocks[ecu].cyclic(f'M{can_id:X}', int(cycle_ms * 1e6), 0)
        release = schedule.releases_before(DURATION_NS)
        times += release
        ids += [can_id] * len(release)
        truth[can_id] = (ecu, clocks[ecu].clock.drift_ppm, schedule.scale)
    t, i = np.array(times, np.int64), np.array(ids, np.uint32)
    order = np.lexsort((i, t))
    payload = np.zeros((t.shape[0], 8), np.uint8)
    return FrameBatch.from_arrays(t[order], i[order], payload[order]), truth


@pytest.fixture(scope='module')
def model_traffic() -> tuple[FrameBatch, dict[int, tuple[str, float, float]]]:
    return _traffic(default_ecu_timing())


@pytest.fixture(scope='module')
def identified(model_traffic) -> NetworkIdentification:  # type: ignore[no-untyped-def]
    return identify_network(model_traffic[0])


def test_periods_are_exact_and_ids_cyclic(model_traffic, identified) -> None:  # type: ignore[no-untyped-def]
    batch, _ = model_traffic
    result = identified
    assert [f.key for f in result.ids] == sorted(m[1] for m in MESSAGES)
    got = {f.key: (f.timing.send_type, f.timing.period_ns, f.dlc) for f in result.ids}
    assert got == {cid: ('cyclic', int(ms * 1e6), 8) for _, cid, ms in MESSAGES}
    assert all(f.timing.nominal_on_grid for f in result.ids)


def test_skew_within_ten_percent_of_the_drawn_drift(model_traffic, identified) -> None:  # type: ignore[no-untyped-def]
    _, truth = model_traffic
    result = identified
    for f in result.ids:
        _, drift, _ = truth[f.key]
        expected = -drift / (1.0 + drift * 1e-6)  # a fast clock shortens the period
        assert abs(f.timing.skew_ppm - expected) <= max(0.1 * abs(expected), 1.0), f.label
        assert abs(f.timing.skew_ppm - expected) <= 5 * f.timing.skew_se_ppm + 0.05, f.label


def test_ids_grouped_by_their_ecu_clock(model_traffic, identified) -> None:  # type: ignore[no-untyped-def]
    _, truth = model_traffic
    result = identified
    groups = {frozenset(g.keys) for g in result.ecus}
    by_ecu: dict[str, set[int]] = {}
    for cid, (ecu, _, _) in truth.items():
        by_ecu.setdefault(ecu, set()).add(cid)
    assert groups == {frozenset(v) for v in by_ecu.values()}
    for g in result.ecus:
        _, drift, _ = truth[g.keys[0]]
        assert abs(g.skew_ppm + drift) <= max(0.1 * abs(drift), 1.0)


def test_jitter_scale_within_ten_percent_of_the_drawn_one(model_traffic, identified) -> None:  # type: ignore[no-untyped-def]
    _, truth = model_traffic
    result = identified
    for f in result.ids:
        assert f.jitter is not None, f.label
        _, _, scale = truth[f.key]
        assert abs(f.jitter.scale / scale - 1.0) <= 0.1, (f.label, f.jitter, scale)


def test_timing_fragment_is_valid_ecu_timing(model_traffic, identified) -> None:  # type: ignore[no-untyped-def]
    batch, _ = model_traffic
    doc = identified.timing_fragment()
    params = EcuTimingParams.model_validate(doc)
    assert len(params.period_classes) == len(default_ecu_timing().period_classes)
    assert doc['fitted_on']['frames'] == len(batch)


def test_same_frames_same_result(model_traffic, identified) -> None:  # type: ignore[no-untyped-def]
    batch, _ = model_traffic
    assert repr(identify_network(batch)) == repr(identified)


def test_train_end_cuts_the_frames(model_traffic) -> None:  # type: ignore[no-untyped-def]
    batch, _ = model_traffic
    cut = 10 * 10**9
    result = identify_network(batch, train_end_ns=cut)
    assert result.span.frames == int(np.sum(batch.time_ns < cut))
    assert all(f.span.last_ns < cut for f in result.ids)


def test_mixed_and_event_send_types() -> None:
    rng = np.random.Generator(np.random.PCG64(3))
    period = 20_000_000
    cyclic = np.arange(500) * period + rng.integers(0, 200_000, 500)
    events = rng.choice(np.arange(500) * period, 25, replace=False) + 7_000_000
    mixed = np.sort(np.concatenate([cyclic, events]))
    aperiodic = np.sort(rng.integers(0, 500 * period, 300))
    t = np.concatenate([mixed, aperiodic])
    ids = np.r_[np.full(mixed.shape[0], 0x10), np.full(aperiodic.shape[0], 0x20)]
    order = np.argsort(t, kind='stable')
    batch = FrameBatch.from_arrays(t[order], ids[order], np.zeros((t.shape[0], 8), np.uint8))
    found = identify_network(batch).by_key()
    assert found[0x10].timing.send_type == send_types.SEND_MIXED
    assert found[0x10].timing.period_ns == period
    assert found[0x10].timing.extra_frames == 25
    assert found[0x20].timing.send_type == send_types.SEND_EVENT
    assert found[0x20].timing.period_ns is None


def test_empty_batch() -> None:
    result = identify_network(FrameBatch.empty())
    assert result.ids == () and result.span.frames == 0


def test_jitter_shape_of_the_period_class(model_traffic, identified) -> None:  # type: ignore[no-untyped-def]
    params = default_ecu_timing()
    for f in identified.ids:
        assert f.jitter is not None
        if f.span.frames >= 2000:  # a kurtosis needs a few thousand residuals
            truth = params.period_class(f.timing.period_ns or 0).shape
            assert abs(f.jitter.shape / truth - 1.0) <= 0.1, (f.label, f.jitter.shape, truth)


# --- counters and checksums, on payloads built by the schemes' own implementations ---

def _payload_batch(frame_id: int, payloads: list[bytes], period_ns: int = 10_000_000
                   ) -> FrameBatch:
    n = len(payloads)
    return FrameBatch.from_arrays(np.arange(n, dtype=np.int64) * period_ns, [frame_id] * n,
                                  payloads)


def _signals(rng: np.random.Generator, n: int, width: int) -> np.ndarray:
    """Slowly varying signal bytes (a random walk), as real payloads are."""
    walk = np.cumsum(rng.integers(-3, 4, (n, width)), axis=0)
    return (walk % 256).astype(np.uint8)


def test_e2e_profile1_crc_counter_and_data_id() -> None:
    rng = np.random.Generator(np.random.PCG64(5))
    body = _signals(rng, 600, 7)
    payloads = []
    for k in range(600):
        data = bytearray(body[k].tobytes()) + b'\0'
        data[5] = (data[5] & 0xF0) | next_counter_value(k)
        data[7] = e2e_crc(0x1234, bytes(data[:7]))
        payloads.append(bytes(data))
    f = identify_network(_payload_batch(0x120, payloads)).ids[0]
    assert f.checksum is not None and f.checksum.scheme == 'autosar_e2e_p1'
    assert f.checksum.byte == 7 and f.checksum.covered == tuple(range(7))
    assert 0x1234 in f.checksum.data_ids or f.checksum.data_id_count > 16
    assert f.counter is not None
    assert (f.counter.start_bit, f.counter.width, f.counter.modulo, f.counter.step) \
        == (40, 4, 15, 1)


def next_counter_value(k: int) -> int:
    return k % COUNTER_MODULO


def test_toyota_and_honda_checksums_as_opendbc_computes_them() -> None:
    rng = np.random.Generator(np.random.PCG64(6))
    body = _signals(rng, 400, 8)
    toyota, honda = [], []
    for k in range(400):
        data = bytearray(body[k].tobytes())
        data[-1] = opendbc_toyota_checksum(0x2C1, None, data)
        toyota.append(bytes(data))
        h = bytearray(body[k].tobytes())
        h[-1] = (h[-1] & 0xC0) | ((k % 4) << 4)
        h[-1] |= opendbc_honda_checksum(0x1A6, None, h)
        honda.append(bytes(h))
    t = identify_network(_payload_batch(0x2C1, toyota)).ids[0]
    h = identify_network(_payload_batch(0x1A6, honda)).ids[0]
    assert t.checksum is not None and t.checksum.scheme == 'toyota'
    assert h.checksum is not None and h.checksum.scheme == 'honda'
    assert h.counter is not None
    assert (h.counter.start_bit, h.counter.width, h.counter.modulo) == (60, 2, 4)


@pytest.mark.parametrize('poly, init, xor_out, reflected', [
    (0x2F, 0xFF, 0xFF, False),   # AUTOSAR CRC8H2F
    (0xD5, 0x00, 0x00, False),   # opendbc's CRC8BODY
    (0x07, 0x00, 0x55, True),    # an LSB-first one
])
def test_crc8_with_a_searched_polynomial(poly: int, init: int, xor_out: int,
                                         reflected: bool) -> None:
    rng = np.random.Generator(np.random.PCG64(poly))
    body = _signals(rng, 300, 7)
    rev = [int(f'{b:08b}'[::-1], 2) for b in range(256)]
    fun = mk_crc8_fun(_gen_crc8_table(poly), init, xor_out)
    payloads = []
    for k in range(300):
        data = body[k].tobytes()
        if reflected:
            crc = rev[fun(bytes(rev[b] for b in data))]
        else:
            crc = fun(data)
        payloads.append(bytes([crc]) + data)  # CRC in byte 0, over bytes 1..7
    f = identify_network(_payload_batch(0x300, payloads)).ids[0]
    assert f.checksum is not None, poly
    assert (f.checksum.poly, f.checksum.reflected, f.checksum.byte) == (poly, reflected, 0)
    assert f.checksum.covered == tuple(range(1, 8)) and f.checksum.match == 1.0


def test_no_checksum_or_counter_in_plain_signals() -> None:
    rng = np.random.Generator(np.random.PCG64(8))
    body = _signals(rng, 500, 8)
    copies = body.copy()
    copies[:, 6:8] = copies[:, 0:2]  # equal wheel speeds: a copied byte is no checksum
    for rows in (body, copies):
        f = identify_network(_payload_batch(0x400, [r.tobytes() for r in rows])).ids[0]
        assert f.checksum is None and f.counter is None


def test_crc8h2f_with_an_appended_data_id() -> None:
    rng = np.random.Generator(np.random.PCG64(11))
    body = _signals(rng, 300, 7)
    fun = mk_crc8_fun(_gen_crc8_table(0x2F), 0xFF, 0xFF)
    payloads = [bytes([fun(body[k].tobytes() + b'\x5a')]) + body[k].tobytes()
                for k in range(300)]
    f = identify_network(_payload_batch(0x310, payloads)).ids[0]
    assert f.checksum is not None
    assert (f.checksum.poly, f.checksum.suffix, f.checksum.byte) == (0x2F, 1, 0)
    assert f.checksum.match == 1.0
