from __future__ import annotations

import numpy as np

from simdat_ids.attacks import Attacker, parse_attacks
from simdat_ids.e2e_crc import crc8_sae_j1850, e2e_crc
from simdat_vehicle.can_frame import CanFrame


def rng(seed: int) -> np.random.Generator:
    return np.random.Generator(np.random.PCG64(seed))


def test_crc_check_value() -> None:
    assert crc8_sae_j1850(b'123456789') == 0x4B


def test_rpm_spoof_is_protocol_correct() -> None:
    attacker = Attacker(parse_attacks([{'type': 'rpm_spoof', 'start_tick': 1,
                                        'duration_ticks': 2, 'rpm': 6000}]))
    genuine = bytearray(8)
    genuine[5] = 7
    genuine[7] = e2e_crc(0x100, bytes(genuine[:7]))
    rx = [CanFrame(0x100, bytes(genuine), sender='POWERTRAIN', bus_time_ns=1)]
    assert attacker.step(0, 20_000_000, rx, rng(0)).frames == ()
    out = attacker.step(1, 20_000_000, rx, rng(0))
    (frame,) = out.frames
    assert frame.sender == 'attacker' and 20_000_000 <= frame.queued_time_ns < 40_000_000
    assert int.from_bytes(frame.data[0:2], 'little') * 0.25 == 6000
    assert frame.data[5] & 0xF == 8  # alive counter continues
    assert frame.data[7] == e2e_crc(0x100, frame.data[:7])
    assert out.labels == (0,)


def test_fuzzing_deterministic_and_suspension() -> None:
    cfg = [{'type': 'fuzzing', 'start_tick': 0, 'duration_ticks': 5},
           {'type': 'suspension', 'start_tick': 0, 'duration_ticks': 5, 'ecu': 'BRAKE'}]
    a = Attacker(parse_attacks(cfg)).step(0, 20_000_000, [], rng(3))
    b = Attacker(parse_attacks(cfg)).step(0, 20_000_000, [], rng(3))
    c = Attacker(parse_attacks(cfg)).step(0, 20_000_000, [], rng(4))
    assert a == b and a.frames != c.frames
    assert a.suspended_ecu == 'BRAKE'
