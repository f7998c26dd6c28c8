"""One run from configuration to finished recording, whatever the transport.

The recording is finalised on every exit path (done, stall abort, Ctrl-C): the MCAP summary,
``metadata.yaml`` and the manifest are written, so every committed tick stays readable.
"""

from __future__ import annotations

import gc
import math
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator

from simdat_ids.attacks.catalogue import bus_off_schedule, parse_attacks
from simdat_ids.errors import IdsError
from simdat_ids.scenario_parts import check_scenario_parts
from simdat_supervisor.can.bits import no_stuff_bits
from simdat_supervisor.can.bus_faults import FaultModel
from simdat_supervisor.can.ecu_client import ECU_CLIENT_NAME
from simdat_supervisor.can.forensic_bus import ForensicBus
from simdat_supervisor.can.live_bus import DEFAULT_CHANNEL, DEFAULT_INTERFACE, parse_can_options
from simdat_supervisor.errors import ConfigError, RecordingError
from simdat_supervisor.lockstep.engine import Commit, LockstepEngine, Transport
from simdat_supervisor.lockstep.tick_phases import TickPhases
from simdat_supervisor.recording.manifest import file_sha256, write_manifest
from simdat_supervisor.recording.recorder import BAG_FOLDER, RunRecorder, run_info
from simdat_supervisor.run.clients import (
    CLIENTS,
    DEFAULT_CLIENTS,
    IDS_CLIENT_NAME,
    client_specs,
    outside_clients,
)
from simdat_supervisor.run.interrupt import InterruptGuard, RunInterrupted
from simdat_vehicle.errors import OutputError, VehicleError
from simdat_vehicle.scenario.backend import make_backend
from simdat_vehicle.scenario.config import MAX_TICKS, ScenarioConfig, load_scenario
from simdat_vehicle.scenario.digest import scenario_digest
from simdat_vehicle.vehicle_params import preset_ecu_timing

MODES = ('lockstep', 'inprocess', 'async')
INTERCONNECTS = ('forensic', 'live')
NS_PER_S = 1_000_000_000


@dataclass(frozen=True, slots=True)
class RunConfig:
    """Everything a run needs: scenario, output folder, seed, mode, duration, clients, stall
    policy, interconnect."""
    scenario_path: Path
    output_dir: Path
    seed: int = 42
    mode: str = 'lockstep'
    interconnect: str = 'forensic'
    duration_s: float | None = None   # None: the scenario's duration
    tick_period_s: float | None = None  # None: the scenario's tick period (20 ms)
    clients: tuple[str, ...] = DEFAULT_CLIENTS
    stall_timeout_s: float = 5.0
    stall_policy: str = 'wait'
    bitrate_bps: int = 500_000
    can_interface: str = DEFAULT_INTERFACE   # Live Mode: python-can interface
    can_channel: str = DEFAULT_CHANNEL       # Live Mode: python-can channel
    can_options: str = ''                    # Live Mode: python-can kwargs, KEY=VALUE,...

    def validated(self) -> RunConfig:
        """The configuration checked (ConfigError naming the option at fault)."""
        if self.mode not in MODES:
            raise ConfigError(f'mode: {self.mode!r} is not one of {", ".join(MODES)}')
        if self.interconnect not in INTERCONNECTS:
            raise ConfigError(f'interconnect: {self.interconnect!r} is not one of '
                              f'{", ".join(INTERCONNECTS)}')
        if not 0 <= self.seed < 2 ** 63:
            raise ConfigError(f'seed: {self.seed} is not in [0, 2^63)')
        if self.duration_s is not None and not (math.isfinite(self.duration_s)
                                                and self.duration_s > 0.0):
            raise ConfigError(f'duration_s: {self.duration_s} must be a positive number')
        if self.tick_period_s is not None and not (
                math.isfinite(self.tick_period_s) and 0.001 <= self.tick_period_s <= 1.0):
            raise ConfigError(f'tick_period_s: {self.tick_period_s} must be in [0.001, 1] s')
        if not (math.isfinite(self.stall_timeout_s) and self.stall_timeout_s > 0.0):
            raise ConfigError(f'stall_timeout_s: {self.stall_timeout_s} must be positive')
        if self.stall_policy not in ('wait', 'abort'):
            raise ConfigError(f'stall_policy: {self.stall_policy!r} is not one of wait, abort')
        if self.mode == 'async' and self.interconnect != 'forensic':
            raise ConfigError('mode async: only the forensic interconnect is supported')
        if self.interconnect == 'live' and 'bus' not in self.clients:
            raise ConfigError('interconnect: live needs the bus client (it is the bridge)')
        parse_can_options(self.can_options)
        client_specs(self.clients)
        return self

    def live_fields(self) -> dict[str, str]:
        """The python-can bus of a live run; empty in Forensic Mode (whose bytes stay put)."""
        if self.interconnect != 'live':
            return {}
        return {'can_interface': self.can_interface, 'can_channel': self.can_channel,
                'can_options': self.can_options}


def client_params(config: RunConfig) -> dict[str, dict[str, Any]]:
    """Per-client factory kwargs (in-process) = ROS parameters (lockstep) of a run."""
    params: dict[str, dict[str, Any]] = {
        'bus': {'interconnect': config.interconnect, 'can_interface': config.can_interface,
                'can_channel': config.can_channel, 'can_options': config.can_options}}
    for name in config.clients:  # a plug-in detector's client: the ids node serving it
        if name not in CLIENTS and IDS_CLIENT_NAME.match(name):
            params[name] = {'detector': name}
        elif ECU_CLIENT_NAME.match(name):  # an extra ECU: the ecu node under that name
            params[name] = {'ecu_name': name}
    return params


@dataclass(frozen=True, slots=True)
class RunOutcome:
    """How a run ended: folder, planned and committed ticks, tick period [ns], hashes."""
    run_dir: Path
    ticks_planned: int
    ticks_committed: int
    tick_period_ns: int
    recording_sha256: str
    streams: dict[str, str] = field(default_factory=dict)
    interrupted: str | None = None    # the signal that stopped the run early (SIGINT...)

    @property
    def simulated_s(self) -> float:
        """Simulated seconds committed."""
        return self.ticks_committed * self.tick_period_ns / NS_PER_S


def load_run_scenario(config: RunConfig, warnings: list[str] | None = None) -> ScenarioConfig:
    """The run's scenario, with the tick period override applied (the backend steps by it).

    The whole scenario is checked here, before any process starts: the vehicle package's
    model, the planned size of the run, and the IDS package's ``attacks:`` and ``ids:`` parts
    (with the IDS profile and model when the IDS runs). Raises ConfigError. ``warnings``
    receives what is valid but probably unintended (attacks a shortened run cuts off).
    """
    try:
        scenario = load_scenario(config.scenario_path)
    except VehicleError as err:
        raise ConfigError(str(err)) from err
    if config.tick_period_s is not None:
        # Not re-validated: the duration need not be whole ticks of the override (rounded).
        scenario = scenario.model_copy(update={'tick_period_s': config.tick_period_s})
    tick_period_ns, ticks = planned_ticks(config, scenario)
    if ticks > MAX_TICKS:
        raise ConfigError(f'{config.scenario_path}: duration_s: the run plans {ticks} ticks, '
                          f'more than the limit of {MAX_TICKS}')
    try:
        # Upper bound of the bus: 8-byte frames without a single stuff bit, back to back.
        capacity = tick_period_ns * config.bitrate_bps / NS_PER_S / no_stuff_bits(8)
        notes = check_scenario_parts(scenario, ticks, config.clients, capacity)
        preset_ecu_timing(scenario.vehicle)  # the preset's ECU timing file loads
    except (IdsError, VehicleError) as err:
        raise ConfigError(str(err)) from err
    outside = outside_clients(config.clients, scenario)
    if outside and config.mode != 'lockstep':
        raise ConfigError(f'clients: {outside[0]} is no plug-in of the scenario '
                          '(ids.detector): an outside IDS node can join lockstep runs only')
    if warnings is not None:
        warnings.extend(f'{config.scenario_path}: {note}' for note in notes)
    return scenario


def run_scenario_digest(config: RunConfig) -> str:
    """The digest every step request of the run carries (scenario/digest.py)."""
    try:
        return scenario_digest(config.scenario_path)
    except VehicleError as err:
        raise ConfigError(str(err)) from err


def planned_ticks(config: RunConfig, scenario: ScenarioConfig) -> tuple[int, int]:
    """(tick period [ns], number of ticks) of a run."""
    tick_period_ns = round(scenario.tick_period_s * NS_PER_S)
    duration_s = config.duration_s if config.duration_s is not None else scenario.duration_s
    return tick_period_ns, max(1, round(duration_s * NS_PER_S / tick_period_ns))


def make_bus(config: RunConfig, scenario: ScenarioConfig) -> tuple[
        ForensicBus, tuple[tuple[int, int, str], ...]]:
    """The forensic bus of a run and the bus-off attacks it carries out.

    A fault model exists only when the scenario asks for bit errors or a bus-off attack, so
    every other recording keeps its bytes.
    """
    # Without attacks there is nothing to parse (parse_attacks would load a DBC for nothing).
    schedule = bus_off_schedule(parse_attacks(scenario.attacks)) if scenario.attacks else ()
    ber = scenario.bus.bit_error_rate
    faults = FaultModel(bit_error_rate=ber, seed=config.seed) if ber > 0 or schedule else None
    return ForensicBus(config.bitrate_bps, faults), schedule


def execute_run(config: RunConfig, transport: Transport,
                on_commit: Callable[[Commit], None] | None = None,
                guard: InterruptGuard | None = None,
                phases: TickPhases | None = None,
                scenario: ScenarioConfig | None = None) -> RunOutcome:
    """Run ``config`` through ``transport``; the recording is finalised on every exit path.

    ``phases`` (a benchmark's) collects the supervisor's wall time per phase of the tick.
    ``scenario``: ``load_run_scenario(config)`` when the caller has it already (it built the
    clients from it); loading and checking it again costs ~40 ms.

    SIGINT / SIGTERM stop the run at the next tick boundary (``guard``; give the one the
    transport polls while it waits): the manifest then says ``complete: false`` with the
    exact number of ticks written, and the outcome names the signal.
    """
    guard = guard if guard is not None else InterruptGuard()
    config = config.validated()
    scenario = scenario if scenario is not None else load_run_scenario(config)
    specs = client_specs(config.clients)
    tick_period_ns, ticks = planned_ticks(config, scenario)
    run_dir = config.output_dir
    if run_dir.exists() and any(run_dir.iterdir()):
        raise ConfigError(f'output_dir: {run_dir} exists and is not empty (runs are never '
                          'overwritten)')
    run_dir.mkdir(parents=True, exist_ok=True)
    fields = {
        'scenario_file': config.scenario_path.name,
        'scenario': config.scenario_path.read_text(),
        'seed': config.seed,
        'interconnect': config.interconnect,
        'clients': [spec.name for spec in specs],
        'tick_period_ns': tick_period_ns,
        **config.live_fields(),
    }
    # run_info goes into the MCAP at once, so `simdat recover` can rebuild the manifest. The
    # mode and the planned length stay out of the bag: lockstep and inprocess recordings, and
    # a recovered prefix and a clean run of the same length, must be the same bytes.
    recorder = RunRecorder(run_dir, specs, run_info=run_info(**fields))
    bus, bus_off = make_bus(config, scenario)
    engine = LockstepEngine(
        seed=config.seed, tick_period_ns=tick_period_ns,
        backend=make_backend(scenario, config.seed), transport=transport,
        clients=tuple(s.name for s in specs), bus=bus,
        recorder=recorder, rx_filters={spec.name: spec.rx_ids for spec in specs},
        scenario_digest=run_scenario_digest(config),
        actor_clients=frozenset(spec.name for spec in specs if spec.actors), phases=phases)
    engine.bus_off_schedule = bus_off
    with guard, _setup_objects_frozen():
        try:
            engine.run(ticks, on_commit, guard.requested)
        except RunInterrupted:
            pass   # the tick in flight was not committed; everything before it is written
        except RecordingError:
            if recorder.failure is None:
                raise
            # a failed write (disk full): reported below, once everything is closed
        finally:
            recorder.close()
            if recorder.failure is None:
                _finish_manifest(run_dir, fields, config, ticks, guard, recorder)
    if recorder.failure is not None:
        raise recorder.failure
    return RunOutcome(run_dir, ticks, recorder.ticks, tick_period_ns,
                      file_sha256(run_dir / BAG_FOLDER / recorder.bag.mcap_name),
                      recorder.stream_hashes(), guard.signal_name)


@contextmanager
def _setup_objects_frozen() -> Iterator[None]:
    """The objects that exist when the ticks start (models, DBCs, the backend, imported
    modules) moved out of the garbage collector's generations for the run, then back.

    A full collection otherwise walks all of them every time one is due during the run:
    ~5 % of an in-process tick (issue 14). Objects are still freed by reference counting;
    only cycles among them wait for the first collection after the run. Recorded bytes do
    not depend on when the collector runs.
    """
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()


def _finish_manifest(run_dir: Path, fields: dict[str, Any], config: RunConfig, ticks: int,
                     guard: InterruptGuard, recorder: RunRecorder) -> None:
    """The manifest of a finalised run (a one-line RecordingError if it cannot be written)."""
    # The recorder's count, not the engine's: a tick counts once it is written.
    manifest_fields = {
        **fields,
        'mode': config.mode,
        'ticks_planned': ticks,
        'ticks': recorder.ticks,
        'complete': recorder.ticks == ticks,
        **({'interrupted_by': guard.signal_name} if guard.requested() else {}),
        **recorder.manifest_fields(),   # message_counts, table_rows, recording options
    }
    try:
        write_manifest(run_dir, manifest_fields, recorder.stream_hashes())
    except OutputError as err:
        raise RecordingError(f'{err}; `simdat recover {run_dir}` rebuilds the manifest '
                             'from the bag once there is space') from err
