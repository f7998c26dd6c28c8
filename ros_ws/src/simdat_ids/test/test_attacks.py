from __future__ import annotations

import numpy as np
import pytest

from simdat_ids.attacks.catalogue import Attacker, parse_attacks
from simdat_ids.errors import ScenarioConfigError
from simdat_vehicle.can.database import VehicleNetwork
from simdat_vehicle.can.e2e import crc8_sae_j1850
from simdat_vehicle.can.frame import CanFrame
from simdat_vehicle.vehicle_params import load_preset


def rng(seed: int) -> np.random.Generator:
    return np.random.Generator(np.random.PCG64(seed))


def test_crc_check_value() -> None:
    assert crc8_sae_j1850(b'123456789') ^ 0xFF == 0x4B


def test_rpm_spoof_is_protocol_correct() -> None:
    net = VehicleNetwork.load()
    attacker = Attacker(parse_attacks([{'type': 'rpm_spoof', 'start_tick': 1,
                                        'duration_ticks': 2, 'rpm': 6000,
                                        'masquerade': False}]), net)
    genuine = net.encode('ENGINE_DATA', {'EngineSpeed': 2000.0}, 7)
    rx = [CanFrame(0x100, genuine, sender='powertrain', bus_time_ns=1)]
    assert attacker.step(0, 20_000_000, rx, rng(0)).frames == ()
    out = attacker.step(1, 20_000_000, rx, rng(0))
    (frame,) = out.frames
    assert frame.sender == 'attacker' and 20_000_000 <= frame.queued_time_ns < 40_000_000
    assert net.decode(0x100, frame.data)['EngineSpeed'] == 6000
    assert net.decode(0x100, frame.data)['EngineAliveCounter'] == 8  # counter continues
    assert net.e2e_valid(0x100, frame.data)
    assert out.labels == (0,)


def test_rpm_masquerade_silences_and_keeps_the_schedule() -> None:
    net = VehicleNetwork.load()
    attacker = Attacker(parse_attacks([{'type': 'rpm_spoof', 'start_tick': 1,
                                        'duration_ticks': 2}]), net)
    rx = [CanFrame(0x100, net.encode('ENGINE_DATA', {'EngineSpeed': 2000.0}, 3),
                   sender='powertrain', bus_time_ns=1),
          CanFrame(0x110, net.encode('TRANSMISSION', {'GearActual': 6}, 9),
                   sender='powertrain', bus_time_ns=2)]
    attacker.step(0, 20_000_000, rx, rng(0))
    out = attacker.step(1, 20_000_000, [], rng(0))
    assert out.suspended_ecu == 'powertrain'
    assert [(f.arbitration_id, f.queued_time_ns) for f in out.frames] == [
        (0x100, 20_000_000), (0x110, 21_000_000), (0x100, 30_000_000)]
    counters = [net.decode(0x100, f.data)['EngineAliveCounter'] for f in out.frames
                if f.arbitration_id == 0x100]
    assert counters == [4, 5] and all(net.e2e_valid(f.arbitration_id, f.data)
                                      for f in out.frames)


def test_fuzzing_deterministic_and_suspension() -> None:
    cfg = [{'type': 'fuzzing', 'start_tick': 0, 'duration_ticks': 5},
           {'type': 'suspension', 'start_tick': 0, 'duration_ticks': 5, 'ecu': 'BRAKE'}]
    a = Attacker(parse_attacks(cfg)).step(0, 20_000_000, [], rng(3))
    b = Attacker(parse_attacks(cfg)).step(0, 20_000_000, [], rng(3))
    c = Attacker(parse_attacks(cfg)).step(0, 20_000_000, [], rng(4))
    assert a == b and a.frames != c.frames
    assert a.suspended_ecu == 'brake'


def rav4_network() -> VehicleNetwork:
    return VehicleNetwork.for_vehicle(load_preset('rav4_2018_2.5').can)


def test_spoofs_rewrite_the_victim_message_of_the_vehicles_own_dbc() -> None:
    """On the RAV4 bus (opendbc toyota_new_mc_pt) rpm and brake spoofs rewrite ENGINE_RPM and
    BRAKE_MODULE, not the simdat DBC's ENGINE_DATA/BRAKE_STATUS the bus does not carry."""
    net = rav4_network()
    rpm = net.spec('ENGINE_RPM')
    brake = net.spec('BRAKE_MODULE')
    attacker = Attacker(parse_attacks(
        [{'type': 'rpm_spoof', 'start_tick': 1, 'duration_ticks': 2, 'rpm': 6000,
          'masquerade': False},
         {'type': 'brake_spoof', 'start_tick': 1, 'duration_ticks': 2, 'pressure_pa': 1e7}],
        network=net), net)
    rx = [CanFrame(rpm.frame_id, net.encode('ENGINE_RPM', {'RPM': 2000.0}), sender='powertrain',
                   bus_time_ns=1),
          CanFrame(brake.frame_id, net.encode('BRAKE_MODULE', {'BRAKE_PRESSURE': 0.0}),
                   sender='brake', bus_time_ns=2)]
    attacker.step(0, 20_000_000, rx, rng(0))
    out = attacker.step(1, 20_000_000, [], rng(0))
    by_id = {f.arbitration_id: net.decode(f.arbitration_id, f.data) for f in out.frames}
    assert sorted(by_id) == [rpm.frame_id, brake.frame_id]
    assert abs(by_id[rpm.frame_id]['RPM'] - 6000.0) < 1.0  # 0.78125 rpm per bit
    assert by_id[brake.frame_id]['BRAKE_PRESSURE'] == 1000  # 1e7 Pa at 1e-4 counts per Pa
    assert by_id[brake.frame_id]['BRAKE_PRESSED'] == 1


def test_a_spoof_the_vehicles_bus_cannot_carry_is_refused_naming_the_entry() -> None:
    with pytest.raises(ScenarioConfigError, match=r"^s\.yaml: attacks\[1\]\.type: ghost_target "
                       r'cannot act on the toyota_new_mc_pt\.dbc bus \(it has no RADAR_OBJECT'):
        parse_attacks([{'type': 'flooding', 'start_tick': 0, 'duration_ticks': 1},
                       {'type': 'ghost_target', 'start_tick': 0, 'duration_ticks': 1}],
                      's.yaml', rav4_network())
