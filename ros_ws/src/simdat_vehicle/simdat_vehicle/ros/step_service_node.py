"""The thin ROS side of every lockstep client: one step service, message <-> dataclass.

The node computes nothing itself: it converts the request, calls the client core through the
same ``SequencedClient`` the in-process mode uses, and returns the acknowledgement. With
``exit_on_run_end:=true`` (what ``simdat run`` sets) it exits when the supervisor announces
the end of the run on /simdat/run_end; by hand it keeps serving, ready for the next run.
"""

from __future__ import annotations

import dataclasses
import os
import signal
import sys
import time
from dataclasses import dataclass
from typing import Any, Callable, NoReturn, Sequence

import rclpy
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from simdat_msgs.msg import RunEnd
from simdat_vehicle.errors import CodecError, VehicleError
from simdat_vehicle.protocol.step import SequencedClient, StepClient, StepRequest, StepResult
from simdat_vehicle.ros import node_params
from simdat_vehicle.ros.lean_executor import make_executor
from simdat_vehicle.ros.msg_conversion import (
    frame_columns,
    frame_from_msg,
    frame_to_msg,
    frames_from_columns,
    has_frame_columns,
    set_frame_columns,
    to_msg,
    world_from_msg,
)
from simdat_vehicle.ros.node_params import ParamSpec
from simdat_vehicle.scenario.config import DEFAULT_SCENARIO_PATH, load_scenario
from simdat_vehicle.scenario.digest import scenario_digest

RUN_END_TOPIC = '/simdat/run_end'
DIGEST_PARAM = 'scenario_digest'
COLUMNS_PARAM = 'frame_columns'
MAX_STEP_DELAY_S = 3600.0


def run_end_qos() -> QoSProfile:
    """Reliable and transient local: a client that subscribes late still gets the notice."""
    return QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def client_param_specs(core_params: Sequence[ParamSpec] = ()) -> tuple[ParamSpec, ...]:
    """Every parameter of a lockstep client node (the core's own ones last)."""
    return (
        ParamSpec('scenario', str(DEFAULT_SCENARIO_PATH),
                  'scenario YAML: the same file as the supervisor\'s (its digest is checked '
                  'with every step request)'),
        ParamSpec('step_delay_s', 0.0, 'fault injection: wall-clock delay before each '
                  'acknowledgement [s]; changes wall time, never the recording',
                  minimum=0.0, maximum=MAX_STEP_DELAY_S, read_only=False),
        ParamSpec('exit_on_run_end', False, 'exit when the supervisor publishes the end of '
                  'the run on /simdat/run_end (simdat run sets true); false keeps serving'),
        ParamSpec('mode', 'lockstep', 'lockstep (step service) | async (wall-clock baseline)',
                  choices=('lockstep', 'async')),
        *core_params,
    )


@dataclass(frozen=True, slots=True)
class ClientParams:
    """The typed parameters of a client node, read once (step_delay_s may change later)."""

    scenario: str
    step_delay_s: float
    exit_on_run_end: bool
    mode: str
    core: dict[str, Any]
    """The core's own parameters, passed to its factory as keyword arguments."""

    @classmethod
    def from_values(cls, values: dict[str, Any]) -> ClientParams:
        """Split declared values into the common fields and the core's keyword arguments."""
        common = {f.name for f in dataclasses.fields(cls)} - {'core'}
        return cls(**{k: values[k] for k in common},
                   core={k: v for k, v in values.items() if k not in common})


def step_request_from_msg(request: Any) -> StepRequest:
    """The core's REQUEST(k) from a step service request message (either frame form)."""
    if getattr(request, 'frame_columns', False):
        if request.rx_frames:
            raise CodecError('frame_columns is true but rx_frames is not empty: send the '
                             'frames in one form only')
        rx_frames = frames_from_columns(request, 'rx_')
    elif has_frame_columns(request, 'rx_'):
        raise CodecError('rx_* frame columns are given but frame_columns is false: set it, or '
                         'send the frames in rx_frames')
    else:
        rx_frames = tuple(map(frame_from_msg, request.rx_frames))
    return StepRequest(tick=request.tick, seed=request.seed,
                       tick_period_ns=request.tick_period_ns,
                       world=world_from_msg(request.world), rx_frames=rx_frames,
                       scenario_digest=request.scenario_digest,
                       last_tick=bool(getattr(request, 'last_tick', False)))


def fill_response(response: Any, result: StepResult[Any], state_msg_type: Any,
                  time_ns: int, columns: bool = False) -> Any:
    """Write the core's answer (tx frames, state stamped ``time_ns`` [ns]) into ``response``;
    the frames as tx_* columns if ``columns`` (the request's frame_columns)."""
    if columns:
        set_frame_columns(response, 'tx_', frame_columns(result.tx_frames))
    else:
        response.tx_frames = list(map(frame_to_msg, result.tx_frames))
    response.state = to_msg(result.state, state_msg_type, time_ns)
    return response


class StepServiceNode(Node):
    """Serves ``/simdat/<name>/step`` for one client core."""

    def __init__(self, name: str, service_type: Any, state_msg_type: Any,
                 core_factory: Callable[..., StepClient[Any]],
                 core_params: Sequence[ParamSpec] = ()) -> None:
        super().__init__(name, parameter_overrides=[Parameter('use_sim_time', value=True)])
        self.params = ClientParams.from_values(
            node_params.declare(self, client_param_specs(core_params)))
        self.add_on_set_parameters_callback(self._on_set_parameters)
        core = core_factory(load_scenario(self.params.scenario), **self.params.core)
        self.core = core
        self.scenario_digest = scenario_digest(self.params.scenario)
        # An output, not a setting: the supervisor reads it before the run (and so can anyone
        # with `ros2 param get /<client> scenario_digest`); a command-line value is ignored.
        self.declare_parameter(DIGEST_PARAM, self.scenario_digest, ParameterDescriptor(
            description='SHA-256 of this node\'s scenario (canonical content); read-only',
            read_only=True), ignore_override=True)
        # Also an output: the supervisor sends this node its frames as columns (the .srv's
        # frame_columns form) only if it reads true here; an outside node never declares it.
        self.declare_parameter(COLUMNS_PARAM, True, ParameterDescriptor(
            description='this node reads and answers the frame_columns form of its step '
            'service (rx_*/tx_* arrays); read-only', read_only=True), ignore_override=True)
        node_params.warn_unknown(self)
        self.run_ended = False
        self._client = SequencedClient(core, self.scenario_digest)
        self._state_msg_type = state_msg_type
        self._service = self.create_service(service_type, f'/simdat/{name}/step', self._on_step)
        self._run_end = self.create_subscription(RunEnd, RUN_END_TOPIC, self._on_run_end,
                                                 run_end_qos())
        self.get_logger().info(f'serving /simdat/{name}/step (scenario {self.params.scenario}, '
                               f'digest {self.scenario_digest})')

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        # node_params' callback has validated the values already; keep the dataclass current.
        for param in params:
            if param.name == 'step_delay_s':
                self.params = dataclasses.replace(self.params, step_delay_s=float(param.value))
        return SetParametersResult(successful=True)

    def _on_run_end(self, msg: Any) -> None:
        outcome = 'complete' if msg.complete else f'incomplete: {msg.reason}'
        self.get_logger().info(f'run ended after {msg.ticks_committed}/{msg.ticks_planned} '
                               f'ticks ({outcome})' + (
                                   '; exiting' if self.params.exit_on_run_end
                                   else '; still serving (exit_on_run_end:=false)'))
        self.run_ended = self.params.exit_on_run_end

    def _on_step(self, request: Any, response: Any) -> Any:
        """REQUEST(k) -> Ack(c, k); a request that cannot be computed is answered with its error.

        Whatever a caller sends (``ros2 service call`` with a skipped tick, a bad world), the
        node answers and keeps serving: the error travels in the response, and the supervisor
        names this client when it refuses the ack.
        """
        if self.params.step_delay_s > 0.0:  # a wall-clock stall on purpose: bytes must not move
            time.sleep(self.params.step_delay_s)
        response.tick = request.tick
        response.scenario_digest = self.scenario_digest
        try:
            step_request = step_request_from_msg(request)
            fill_response(response, self._client.step(step_request), self._state_msg_type,
                          step_request.time_ns, bool(getattr(request, 'frame_columns', False)))
        except Exception as err:  # any bad request is answered, never fatal to the node
            response.tx_frames = []
            set_frame_columns(response, 'tx_', frame_columns(()))
            response.error = str(err) if isinstance(err, VehicleError) else \
                f'{type(err).__name__}: {err}'
            self.get_logger().error(f'tick {request.tick} refused: {response.error}')
        response.seed = self._client.seed if self._client.seed is not None else request.seed
        return response


def exit_process(code: int) -> NoReturn:
    """End a node process now, with ``code``, once it has shut ROS down itself.

    Called after the node is destroyed and ``rclpy.try_shutdown()`` (which also closes ROS
    logging): Python's own teardown of a process that imported numpy, pandas and highway-env
    (every module, a full garbage collection, then Fast DDS's static objects) was measured
    at 2-5 s per process on the shared machine, after the supervisor's summary; a lockstep run
    waited for it, and once (CI) it did not end within the runner's 30 s. Nothing is left to
    finalise by then (the recording is closed, the run-end notice sent), so skip it.
    """
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def run_client_node(name: str, service_type: Any, state_msg_type: Any,
                    core_factory: Callable[..., StepClient[Any]],
                    args: list[str] | None = None, *, core_params: Sequence[ParamSpec] = (),
                    fatal_errors: tuple[type[Exception], ...] = ()) -> None:
    """The Jazzy main() of a client node process.

    ``--help`` (also after ``--ros-args``) prints the parameters and exits 0 without starting
    ROS. A bad command line, parameter or scenario is one ``error:`` line with exit code 2;
    ``fatal_errors``: exceptions of the core's start-up (e.g. an unavailable CAN interface)
    handled the same way. The node exits 0 on Ctrl-C, and at the end of the run with
    ``exit_on_run_end:=true``; as a process's entry point (``args`` None) without Python's
    teardown (``exit_process``).
    """
    argv = sys.argv[1:] if args is None else args
    if node_params.help_requested(argv):
        print(node_params.help_text(
            name, f'The {name} client of the lockstep graph: serves /simdat/{name}/step, one '
            'call per tick from the supervisor.', client_param_specs(core_params)))
        sys.exit(0)
    try:
        rclpy.init(args=args)
    except RuntimeError as err:  # rclpy's UnknownROSArgsError, a malformed -p
        print(f'error: {name}: bad command line: {err} (see {name} --help)', file=sys.stderr)
        sys.exit(2)
    try:
        from simdat_vehicle.ros import async_client_node as asynchronous  # the async baseline
        if asynchronous.requested_mode(argv) == 'async':
            node: Any = asynchronous.AsyncClientNode(name, state_msg_type, core_factory,
                                                     core_params)
        else:
            node = StepServiceNode(name, service_type, state_msg_type, core_factory,
                                   core_params)
    except (VehicleError, *fatal_errors) as err:  # one line, no traceback
        print(f'error: {err}', file=sys.stderr)
        rclpy.try_shutdown()
        sys.exit(2)
    executor = make_executor()
    executor.add_node(node)
    try:
        while not getattr(node, 'run_ended', False):  # set by the run-end notice
            executor.spin_once()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (RuntimeError, SystemError) as err:
        # Ctrl-C to the process group can land inside one of rclpy's C calls: a take raises
        # SystemError around the KeyboardInterrupt, or RuntimeError once the context is shut
        # down under it. That is the shutdown, not a failure; otherwise it is a real error.
        interrupted = isinstance(err.__context__ or err.__cause__, KeyboardInterrupt)
        if rclpy.ok() and not interrupted:
            raise
    finally:
        # Shutting down already: a second SIGINT (the graph runner signals the nodes it finds
        # still alive after a terminal's Ctrl-C reached the group) must not break the cleanup
        # with a traceback. SIGTERM and SIGKILL still end a stuck process. Only as the process
        # entry point: a caller passing args owns its signal handlers.
        if args is None:
            signal.signal(signal.SIGINT, signal.SIG_IGN)
        executor.shutdown()
        close = getattr(node.core, 'close', None)
        if close is not None:  # a core holding an OS resource (the Live Mode CAN socket)
            close()
        node.destroy_node()
        rclpy.try_shutdown()
    if args is None:
        exit_process(0)
