"""`ros2 run simdat_supervisor supervisor`: the clock authority of the lockstep graph.

With ``-p mode:=async`` it runs the wall-clock baseline instead (async_supervisor_node.py).

It waits for every declared client, then runs REQUEST -> COMPUTE -> COMMIT through the step
services, publishes /clock and the observer topics at each COMMIT, and records the run.
"""

from __future__ import annotations

import faulthandler
import json
import signal
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import rclpy
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_system_default
from rosgraph_msgs.msg import Clock

from simdat_msgs.msg import CanFrame as CanFrameMsg
from simdat_msgs.msg import RunEnd
from simdat_msgs.msg import WorldState as WorldStateMsg
from simdat_supervisor.can.live_bus import DEFAULT_CHANNEL, DEFAULT_INTERFACE
from simdat_supervisor.errors import (
    EXIT_CONFIG,
    EXIT_INTERRUPTED,
    EXIT_STALL,
    ConfigError,
    SimdatError,
    StallError,
)
from simdat_supervisor.lockstep.engine import Commit
from simdat_supervisor.lockstep.tick_phases import TickPhases
from simdat_supervisor.recording.recorder import CLOCK_TOPIC, FRAMES_TOPIC, WORLD_TOPIC
from simdat_supervisor.ros.transport import (
    STALL_POLICIES,
    RosTransport,
    refuse_other_supervisors,
)
from simdat_supervisor.run.clients import CLIENTS, DEFAULT_CLIENTS, client_specs, default_clients
from simdat_supervisor.run.cpu_wake import NOT_REQUESTED, CpuWakeLatency
from simdat_supervisor.run.interrupt import InterruptGuard
from simdat_supervisor.run.progress import Progress
from simdat_supervisor.run.session import (
    INTERCONNECTS,
    RunConfig,
    RunOutcome,
    execute_run,
    load_run_scenario,
    planned_ticks,
)
from simdat_vehicle.errors import VehicleError
from simdat_vehicle.ros import node_params
from simdat_vehicle.ros.lean_executor import make_executor
from simdat_vehicle.ros.msg_conversion import message_class, to_msg
from simdat_vehicle.ros.node_params import ParamSpec
from simdat_vehicle.ros.step_service_node import RUN_END_TOPIC, exit_process, run_end_qos
from simdat_vehicle.scenario.config import (
    DEFAULT_SCENARIO_PATH,
    MAX_DURATION_S,
    MAX_TICK_PERIOD_S,
    MIN_TICK_PERIOD_S,
    ScenarioConfig,
    load_scenario,
)
from simdat_vehicle.scenario.digest import scenario_digest

SUMMARY_PREFIX = 'SIMDAT_SUMMARY '
_SHUTDOWN_DUMP_S = 20.0


MAX_TIMEOUT_S = 86_400.0


def supervisor_param_specs(scenario: ScenarioConfig | None) -> tuple[ParamSpec, ...]:
    """The supervisor's parameters after ``scenario``; defaults come from the scenario.

    ``duration_s``, ``tick_period_s`` and ``clients`` default to what the scenario says (the
    attacker is a client when it has attacks), so ``ros2 param get`` shows the values in
    effect. ``scenario=None`` (for --help) shows them as "the scenario's".
    """
    shown = None if scenario is not None else 'the scenario\'s'
    return (
        ParamSpec('output_dir', '', 'run folder to create (required; must not exist or be '
                  'empty)'),
        ParamSpec('seed', 42, 'run seed; every component stream is spawned from it',
                  minimum=0, maximum=2 ** 63 - 1),
        ParamSpec('duration_s', scenario.duration_s if scenario else 1.0,
                  'simulated duration [s]', minimum=MIN_TICK_PERIOD_S, maximum=MAX_DURATION_S,
                  shown_default=shown),
        ParamSpec('tick_period_s', scenario.tick_period_s if scenario else 0.02,
                  'logical step [s]', minimum=MIN_TICK_PERIOD_S, maximum=MAX_TICK_PERIOD_S,
                  shown_default=shown),
        ParamSpec('clients', default_clients(scenario) if scenario else DEFAULT_CLIENTS,
                  'active clients of the barrier (each must be running, with the same '
                  'scenario; ' + ', '.join(sorted(CLIENTS)) + ' or an IDS client ids_<x> / '
                  '<x>_ids)',
                  shown_default=None if scenario else '[' + ','.join(DEFAULT_CLIENTS)
                  + '], plus attacker if the scenario has attacks'),
        ParamSpec('stall_timeout_s', 5.0, 'diagnostic timeout per tick [s] (wall time)',
                  minimum=0.001, maximum=MAX_TIMEOUT_S),
        ParamSpec('stall_policy', 'wait', 'on a stall: wait (hold the clock) | abort',
                  choices=STALL_POLICIES),
        ParamSpec('startup_timeout_s', 0.0, 'wait for the clients [s]; 0 waits forever',
                  minimum=0.0, maximum=MAX_TIMEOUT_S),
        ParamSpec('interconnect', 'forensic', 'CAN interconnect: forensic | live',
                  choices=INTERCONNECTS),
        ParamSpec('mode', 'lockstep', 'lockstep (barrier) | async (wall-clock baseline)',
                  choices=('lockstep', 'async')),
        # Live Mode: recorded in run_info; the bus node (its own parameters) opens the bus.
        ParamSpec('can_interface', DEFAULT_INTERFACE, 'Live Mode: python-can interface'),
        ParamSpec('can_channel', DEFAULT_CHANNEL, 'Live Mode: python-can channel'),
        ParamSpec('can_options', '', 'Live Mode: python-can kwargs KEY=VALUE,...'),
        ParamSpec('cpu_wake_latency_us', NOT_REQUESTED, 'while the run lasts, CPUs wake '
                  'within this many us (PM QoS /dev/cpu_dma_latency, needs root; 0: idle CPUs '
                  'poll, faster wake-ups on a VM); -1 leaves the system as it is',
                  minimum=NOT_REQUESTED, maximum=2 ** 31 - 1),
    )


SCENARIO_SPEC = ParamSpec('scenario', str(DEFAULT_SCENARIO_PATH),
                          'scenario YAML file; every client must run the same one')


@dataclass(frozen=True, slots=True)
class SupervisorParams:
    """The supervisor's parameters, typed, read once at start (all are read-only)."""

    scenario: str
    output_dir: str
    seed: int
    duration_s: float
    tick_period_s: float
    clients: tuple[str, ...]
    stall_timeout_s: float
    stall_policy: str
    startup_timeout_s: float
    interconnect: str
    mode: str
    can_interface: str
    can_channel: str
    can_options: str
    cpu_wake_latency_us: int


class SupervisorNode(Node):
    """The clock authority: parameters, observer publishers and the run-end notice."""

    def __init__(self) -> None:
        super().__init__('supervisor',
                         parameter_overrides=[Parameter('use_sim_time', value=True)])
        values = node_params.declare(self, (SCENARIO_SPEC,))
        try:  # the scenario first: the other parameters' defaults are its values
            self.scenario = load_scenario(values['scenario'])
            self.scenario_digest = scenario_digest(values['scenario'])
        except VehicleError as err:
            raise ConfigError(str(err)) from err
        values.update(node_params.declare(self, supervisor_param_specs(self.scenario)))
        node_params.warn_unknown(self)
        self.params = SupervisorParams(**values)
        client_specs(self.params.clients)  # unknown (not ids_<x> / <x>_ids) or twice: one line
        self._clock_pub = self.create_publisher(
            Clock, CLOCK_TOPIC, QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
        self._clock_msg = Clock()
        self._world_pub = self.create_publisher(WorldStateMsg, WORLD_TOPIC,
                                                qos_profile_system_default)
        self._frames_pub = self.create_publisher(CanFrameMsg, FRAMES_TOPIC, 1000)
        self._run_end_pub = self.create_publisher(RunEnd, RUN_END_TOPIC, run_end_qos())
        self._state_pubs: dict[str, Any] = {}

    def run_config(self) -> RunConfig:
        """The run these parameters describe; the scenario's own values stay None (unchanged)."""
        p = self.params
        if not p.output_dir:
            raise ConfigError('output_dir: parameter is required (-p output_dir:=runs/NAME)')
        return RunConfig(
            scenario_path=Path(p.scenario), output_dir=Path(p.output_dir), seed=p.seed,
            mode=p.mode, interconnect=p.interconnect, can_interface=p.can_interface,
            can_channel=p.can_channel, can_options=p.can_options,
            duration_s=None if p.duration_s == self.scenario.duration_s else p.duration_s,
            tick_period_s=(None if p.tick_period_s == self.scenario.tick_period_s
                           else p.tick_period_s),
            clients=p.clients, stall_timeout_s=p.stall_timeout_s,
            stall_policy=p.stall_policy).validated()

    def publish_run_end(self, msg: Any, timeout_s: float = 5.0) -> None:
        """Announce the end of the run and wait (bounded) until every client has it."""
        self._run_end_pub.publish(msg)
        self._run_end_pub.wait_for_all_acked(Duration(seconds=timeout_s))

    def add_state_publishers(self, config: RunConfig) -> None:
        """One observer topic per active client: /simdat/<client>/state."""
        for spec in client_specs(config.clients):
            msg_type = message_class(spec.state_type)
            self._state_pubs[spec.name] = (self.create_publisher(msg_type, spec.state_topic, 10),
                                           msg_type)

    def publish_commit(self, commit: Commit) -> None:
        """Observer topics of COMMIT(k); /clock last, at (k + 1) * period."""
        tick = commit.world.tick
        period_ns = commit.window.end_ns - commit.window.start_ns
        stamp_ns = tick * period_ns
        # Observer topics cost conversion and DDS writes: skip the ones nobody subscribes to.
        if self._world_pub.get_subscription_count():
            self._world_pub.publish(to_msg(commit.world, WorldStateMsg, stamp_ns))
        for name, (publisher, msg_type) in self._state_pubs.items():
            if publisher.get_subscription_count():
                publisher.publish(to_msg(commit.results[name].state, msg_type, stamp_ns))
        if self._frames_pub.get_subscription_count():
            for frame in commit.window.frames:
                self._frames_pub.publish(to_msg(frame, CanFrameMsg))
        clock = self._clock_msg   # reused: publish converts it before it returns
        clock.clock.sec, clock.clock.nanosec = divmod(commit.window.end_ns, 1_000_000_000)
        self._clock_pub.publish(clock)


def _summary(outcome: RunOutcome, wall_s: float) -> dict[str, Any]:
    return {
        'run_dir': str(outcome.run_dir), 'ticks': outcome.ticks_committed,
        'ticks_planned': outcome.ticks_planned, 'simulated_s': outcome.simulated_s,
        'wall_s': wall_s, 'recording_sha256': outcome.recording_sha256,
        'interrupted': outcome.interrupted,
    }


def _run_end(node: SupervisorNode, ticks: tuple[int, int], reason: str) -> Any:
    committed, planned = ticks
    return RunEnd(scenario_digest=node.scenario_digest, seed=node.params.seed,
                  ticks_committed=committed, ticks_planned=planned,
                  complete=not reason and committed == planned, reason=reason)


def main(args: list[str] | None = None) -> None:
    """The supervisor process: parameters, wait for the clients, run, record, announce the end.

    Exit codes: 0 done, 2 bad parameter / scenario / client, 3 stall abort, 130 interrupted.
    As the process's entry point (``args`` None) it ends without Python's teardown once ROS
    is shut down (``exit_process``: that teardown took seconds after the summary).
    """
    argv = sys.argv[1:] if args is None else args
    if node_params.help_requested(argv):
        print(node_params.help_text('supervisor', __doc__ or '',
                                    (SCENARIO_SPEC, *supervisor_param_specs(None))))
        sys.exit(0)
    try:
        rclpy.init(args=args)
    except RuntimeError as err:  # rclpy's UnknownROSArgsError, a malformed -p
        print(f'error: supervisor: bad command line: {err} (see supervisor --help)',
              file=sys.stderr)
        sys.exit(EXIT_CONFIG)
    try:
        node = SupervisorNode()
    except (SimdatError, VehicleError) as err:  # a bad parameter or scenario: one line
        print(f'error: {err}', file=sys.stderr)
        rclpy.try_shutdown()
        sys.exit(EXIT_CONFIG)
    # The barrier loop drives spin_once itself (LeanExecutor: one cached wait set, responses
    # complete their futures directly; SIMDAT_EXECUTOR=single is rclpy's executor; rclpy's
    # EventsExecutor does not complete client futures from spin_once, so never that one).
    executor = make_executor(events=False)
    executor.add_node(node)
    log = node.get_logger()
    code = 0
    reason = ''
    ticks = [0, 0]  # committed, planned: for the run-end notice on every exit path
    lockstep = node.params.mode == 'lockstep'
    wake = CpuWakeLatency(node.params.cpu_wake_latency_us)
    try:
        config = node.run_config()
        load_run_scenario(config)  # fail on a bad scenario before waiting for anyone
        if config.mode == 'async':  # the baseline without barrier (async_supervisor_node.py)
            from simdat_supervisor.ros.async_supervisor import run_async
            outcome, wall_s = run_async(node, executor, config, node.params.startup_timeout_s)
            print(SUMMARY_PREFIX + json.dumps({**_summary(outcome, wall_s),
                                               'reproducible': False}), flush=True)
            log.info(f'async: {outcome.ticks_committed} ticks in {wall_s:.2f} s wall '
                     '(not reproducible by design)')
        else:
            node.add_state_publishers(config)
            if wake.latency_us != NOT_REQUESTED:  # held until the run ends (finally below)
                status = wake.hold()
                (log.info if wake.held else log.warning)(status)
            guard = InterruptGuard()   # Ctrl-C: stop at a tick boundary, finalise
            transport = RosTransport(node, executor, client_specs(config.clients),
                                     config.stall_timeout_s, config.stall_policy,
                                     guard.requested)
            log.info(f'scenario {config.scenario_path} (digest {node.scenario_digest}), '
                     f'seed {config.seed}; waiting for clients: '
                     f'{", ".join(sorted(config.clients))}')
            transport.wait_for_services(node.params.startup_timeout_s)
            try:
                refuse_other_supervisors(node, executor, CLOCK_TOPIC)  # one run per domain
            except ConfigError:
                lockstep = False   # announce no run end: the clients are the other run's
                raise
            _, ticks[1] = planned_ticks(config, load_run_scenario(config))
            transport.check_scenarios(node.scenario_digest)  # before the run folder exists
            log.info('all clients ready; starting tick 0')
            progress = Progress(ticks[1], 'lockstep', sys.stdout)

            def on_commit(commit: Commit) -> None:
                node.publish_commit(commit)
                ticks[0] = commit.world.tick + 1
                progress.update(ticks[0])

            # Wall and CPU time for the summary only (bench/lockstep.py); never recorded.
            phases = TickPhases(time.perf_counter)
            start, cpu_start = time.monotonic(), time.process_time()
            outcome = execute_run(config, transport, on_commit, guard, phases)
            wall_s = time.monotonic() - start
            ticks[0] = outcome.ticks_committed
            print(SUMMARY_PREFIX + json.dumps({
                **_summary(outcome, wall_s), 'phases_ms': phases.per_tick_ms(),
                'supervisor_cpu_s': time.process_time() - cpu_start}), flush=True)
            log.info(f'committed {outcome.ticks_committed} ticks in {wall_s:.2f} s wall')
            if outcome.interrupted:
                log.warning(f'{outcome.interrupted}: stopped after {outcome.ticks_committed} of '
                            f'{outcome.ticks_planned} ticks; recording finalised '
                            '(manifest complete: false)')
                code, reason = EXIT_INTERRUPTED, str(outcome.interrupted)
    except StallError as err:
        log.error(f'error: {err}; recording finalised')
        code, reason = EXIT_STALL, str(err)
    except SimdatError as err:
        log.error(f'error: {err}')
        code, reason = EXIT_CONFIG, str(err)
    except (KeyboardInterrupt, ExternalShutdownException):
        code, reason = EXIT_INTERRUPTED, 'interrupted'
    finally:
        # The recording is finalised: a second SIGINT (a terminal's Ctrl-C reaches every
        # process of the group, and `simdat run` forwards its own) must not break the teardown
        # into a traceback and a signal exit (seen once in CI).
        in_main = threading.current_thread() is threading.main_thread()
        previous = signal.getsignal(signal.SIGINT) if in_main else None
        if in_main:
            signal.signal(signal.SIGINT, signal.SIG_IGN)
        # A shutdown that hung after the summary (seen once in CI) leaves every thread's stack
        # in the log before the runner's 30 s grace ends.
        faulthandler.dump_traceback_later(_SHUTDOWN_DUMP_S, exit=False)
        wake.release()
        if lockstep and rclpy.ok():  # clients with exit_on_run_end:=true end with the run
            node.publish_run_end(_run_end(node, (ticks[0], ticks[1]), reason))
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
        faulthandler.cancel_dump_traceback_later()
        if in_main:   # rclpy's own handler, if it was one, is gone with rclpy
            signal.signal(signal.SIGINT, previous if previous is not None
                          else signal.default_int_handler)
    if args is None:
        exit_process(code)
    sys.exit(code)


if __name__ == '__main__':
    main()
