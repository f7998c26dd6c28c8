"""The extra load ECU client ecu_<x>: its frames, its registry entry, determinism by bytes."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from simdat_supervisor.can.ecu_client import EcuClient, EcuState
from simdat_supervisor.cli.run import run_inprocess
from simdat_supervisor.errors import ConfigError
from simdat_supervisor.recording.manifest import read_manifest
from simdat_supervisor.recording.recorder import BAG_FOLDER
from simdat_supervisor.run.clients import DEFAULT_CLIENTS, client_specs
from simdat_supervisor.run.session import RunConfig, client_params
from simdat_vehicle.can.database import VehicleNetwork
from simdat_vehicle.protocol.step import StepRequest
from simdat_vehicle.protocol.world import WorldState
from simdat_vehicle.scenario.config import load_scenario

SCENARIO = Path(__file__).resolve().parents[4] / 'tests/scenarios/short_kinematic.yaml'


def _request(tick: int) -> StepRequest:
    return StepRequest(tick, 42, 20_000_000, WorldState(tick))


def test_sends_each_scheduled_message_once_per_tick_with_live_counters() -> None:
    client = EcuClient(load_scenario(SCENARIO), ecu_name='ecu_3')
    network = VehicleNetwork.load()
    assert client.messages == tuple(sorted(
        (s.name for ecu in network.transmitters for s in network.specs_sent_by(ecu)),
        key=lambda name: network.spec(name).frame_id))
    client.reset(42)
    first, second = client.step(_request(0)), client.step(_request(1))
    assert first.state == EcuState(0, len(client.messages), len(client.messages))
    assert second.state.frames_total == 2 * len(client.messages)
    assert [f.arbitration_id for f in first.tx_frames] == sorted(
        network.spec(n).frame_id for n in client.messages)
    assert {f.sender for f in first.tx_frames} == {'ecu_3'}
    assert {f.queued_time_ns for f in second.tx_frames} == {20_000_000}
    for frame in first.tx_frames + second.tx_frames:  # DBC-valid: E2E CRC and length
        assert network.e2e_valid(frame.arbitration_id, frame.data)
    changed = [a.data != b.data for a, b in zip(first.tx_frames, second.tx_frames, strict=True)]
    assert any(changed)  # the alive counters moved
    client.reset(42)
    assert client.step(_request(0)) == first


def test_configured_messages_and_bad_names() -> None:
    client = EcuClient(None, ecu_name='ecu_a', messages='VEHICLE_SPEED, ENGINE_DATA')
    assert client.messages == ('ENGINE_DATA', 'VEHICLE_SPEED')
    with pytest.raises(ConfigError, match="ecu_a: messages: .*'NOPE'"):
        EcuClient(None, ecu_name='ecu_a', messages='NOPE')
    with pytest.raises(ConfigError, match='ecu_name'):
        EcuClient(None, ecu_name='brake')


def test_registry_knows_ecu_clients() -> None:
    specs = client_specs(('ecu_2', 'bus', 'ecu_1'))
    assert [s.name for s in specs] == ['bus', 'ecu_1', 'ecu_2']
    ecu = specs[1]
    assert (ecu.package, ecu.executable, ecu.service_name) == (
        'simdat_supervisor', 'ecu', '/simdat/ecu_1/step')
    assert ecu.factory(None).name == 'ecu_1' and specs[2].factory(None).name == 'ecu_2'
    assert ecu.rx_ids == frozenset() and not ecu.actors
    config = RunConfig(SCENARIO, Path('unused'), clients=DEFAULT_CLIENTS + ('ecu_1',))
    assert client_params(config)['ecu_1'] == {'ecu_name': 'ecu_1'}
    with pytest.raises(ConfigError, match="unknown client 'ecu'"):
        client_specs(('ecu',))


def test_inprocess_run_with_extra_ecus_is_byte_reproducible(tmp_path: Path) -> None:
    clients = DEFAULT_CLIENTS + ('ecu_1', 'ecu_2', 'ecu_3')
    base = RunConfig(SCENARIO, tmp_path / 'a', seed=42, mode='inprocess', duration_s=1.0,
                     clients=clients)
    a = run_inprocess(base)
    b = run_inprocess(replace(base, output_dir=tmp_path / 'b'))
    plain = run_inprocess(replace(base, output_dir=tmp_path / 'plain', clients=DEFAULT_CLIENTS))
    bag = f'{BAG_FOLDER}/recording_0.mcap'
    assert (Path(a['run_dir']) / bag).read_bytes() == (Path(b['run_dir']) / bag).read_bytes()
    streams = read_manifest(Path(a['run_dir']))['streams']
    assert {'/simdat/ecu_1/state', '/simdat/ecu_3/state'} <= set(streams)
    frames = read_manifest(Path(a['run_dir']))['table_rows']['can_frames']
    plain_frames = read_manifest(Path(plain['run_dir']))['table_rows']['can_frames']
    assert frames > plain_frames
