"""The vehicle DBC through cantools: E2E CRC, round trips, saturation, release times."""

from __future__ import annotations

import pytest

from simdat_vehicle.can.database import NS_PER_MS, VehicleNetwork, release_times_ns
from simdat_vehicle.can.e2e import COUNTER_MODULO, crc8_sae_j1850, e2e_crc, next_counter
from simdat_vehicle.errors import NetworkError

TICK_NS = 20 * NS_PER_MS


@pytest.fixture(scope='module')
def network() -> VehicleNetwork:
    return VehicleNetwork.load()


def test_crc8_sae_j1850_check_value() -> None:
    assert crc8_sae_j1850(b'123456789') ^ 0xFF == 0x4B


def test_counter_wraps_at_15() -> None:
    assert [next_counter(c) for c in (0, 13, 14)] == [1, 14, 0]
    assert COUNTER_MODULO == 15


def test_specs(network: VehicleNetwork) -> None:
    engine = network.spec('ENGINE_DATA')
    assert (engine.frame_id, engine.cycle_time_ns, engine.crc_byte) == (0x100, 10 * NS_PER_MS, 7)
    assert [s.name for s in network.specs_sent_by('BRAKE')] == \
        ['BRAKE_STATUS', 'WHEEL_SPEEDS', 'VEHICLE_SPEED']
    assert network.knows(0x1A0) and not network.knows(0x7FF)
    with pytest.raises(NetworkError, match='NOPE'):
        network.spec('NOPE')


def test_round_trip_and_e2e(network: VehicleNetwork) -> None:
    signals = {'EngineSpeed': 2500.0, 'EngineTorque': -12.5, 'ThrottlePosition': 40.0}
    data = network.encode('ENGINE_DATA', signals, counter=7)
    decoded = network.decode(0x100, data)
    assert decoded['EngineSpeed'] == 2500.0 and decoded['EngineTorque'] == -12.5
    assert decoded['EngineAliveCounter'] == 7
    assert data[7] == e2e_crc(256, data[:7]) and network.e2e_valid(0x100, data)
    assert not network.e2e_valid(0x100, data[:7] + bytes((data[7] ^ 1,)))
    assert network.e2e_valid(0x1A0, bytes(8))  # no CRC in WHEEL_SPEEDS


def test_saturation_and_nan(network: VehicleNetwork) -> None:
    data = network.encode('ENGINE_DATA', {'EngineSpeed': 1e9, 'EngineTorque': -1e9,
                                          'ThrottlePosition': float('nan')})
    decoded = network.decode(0x100, data)
    assert (decoded['EngineSpeed'], decoded['EngineTorque']) == (8000.0, -400.0)
    assert decoded['ThrottlePosition'] == 0.0


def test_decode_errors(network: VehicleNetwork) -> None:
    with pytest.raises(NetworkError, match='unknown CAN id 0x7FF'):
        network.decode(0x7FF, bytes(8))
    with pytest.raises(NetworkError, match='cannot decode'):
        network.decode(0x100, b'\x01')


def test_release_times(network: VehicleNetwork) -> None:
    engine = network.spec('ENGINE_DATA')    # 10 ms, offset 0
    status = network.spec('SENSOR_STATUS')  # 100 ms, offset 9 ms
    assert release_times_ns(engine, 0, TICK_NS) == (0, 10 * NS_PER_MS)
    assert release_times_ns(engine, 3, TICK_NS) == (60 * NS_PER_MS, 70 * NS_PER_MS)
    assert release_times_ns(status, 0, TICK_NS) == (9 * NS_PER_MS,)
    assert [len(release_times_ns(status, k, TICK_NS)) for k in range(10)] == \
        [1, 0, 0, 0, 0, 1, 0, 0, 0, 0]


def test_e2e_crc_continues_from_the_data_id_state() -> None:
    """e2e_crc (the data ID's CRC register cached) == one CRC pass over id bytes + payload."""
    import random

    rng = random.Random(14)
    for _ in range(2000):
        data_id = rng.randrange(0, 1 << 16)
        payload = bytes(rng.randrange(256) for _ in range(rng.randrange(0, 8)))
        whole = bytes((data_id & 0xFF, data_id >> 8)) + payload
        assert e2e_crc(data_id, payload) == crc8_sae_j1850(whole) ^ 0xFF
