"""Where the CPU of one lockstep step call goes, piece by piece, with the run's real requests.

    . tools/env.sh && python bench/step_path.py [--duration 4] [--scenario FILE] [--json]
        [--classic]

An in-process run of the scenario records every tick's requests and acknowledgements; they are
then pushed again through each piece of the DDS path on their own, one process, no graph:

- supervisor: ``fill_request`` (transport.py: core request -> the reused request message, the
  world view and rx frames converted once a tick), ``serialize`` of every request (rclpy's
  conversion to C plus CDR, what ``send_request`` does before the DDS write),
  ``deserialize`` of every response (what ``take_response`` does after the DDS read) and
  ``ack_result`` (response -> core result);
- each client: ``deserialize`` its request (``service_take_request``),
  ``step_request_from_msg``, the core ``step`` itself, ``fill_response`` and ``serialize``
  the response (``service_send_response``);
- ``round trip``: one process with a caller and a server node of that client's step service
  over real DDS: CPU per call (both sides together) with LeanExecutor and with rclpy's
  SingleThreadedExecutor, so the executor's share is measured directly.

The frames travel as the graph sends them to SimDAT-AV's own clients: as the .srv's rx_*/tx_*
columns (``frame_columns``) to the clients that take every frame (the bus, the ids), as
CanFrame[] to the others; ``--classic`` measures CanFrame[] for every client (what an outside
client gets).

Figures are CPU microseconds per tick (``time.process_time``; mean over the run's ticks).
What bench/lockstep.py's ``cpu ms/tick`` of a process has beyond its pieces here is the DDS
write/read, the wake-ups and the executor. Prints figures only.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Callable, Mapping

import rclpy
from rclpy.executors import Executor, SingleThreadedExecutor
from rclpy.serialization import deserialize_message, serialize_message

from simdat_supervisor.lockstep.engine import InProcessTransport
from simdat_supervisor.ros.transport import (
    RequestCache,
    ack_result,
    columns_pay,
    fill_request,
    service_class,
)
from simdat_supervisor.run.clients import client_specs, default_clients
from simdat_supervisor.run.session import RunConfig, client_params, execute_run, load_run_scenario
from simdat_vehicle.protocol.step import SequencedClient, StepRequest, StepResult
from simdat_vehicle.ros.lean_executor import LeanExecutor
from simdat_vehicle.ros.msg_conversion import message_class
from simdat_vehicle.ros.step_service_node import fill_response, step_request_from_msg
from simdat_vehicle.scenario.config import load_scenario

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / 'tests' / 'scenarios' / 'short_kinematic.yaml'


class _Recording(InProcessTransport):
    """The in-process transport, keeping every tick's requests and results."""

    def __init__(self, cores: Mapping[str, Any]) -> None:
        super().__init__(cores)
        self.ticks: list[tuple[dict[str, StepRequest], dict[str, StepResult[Any]]]] = []

    def step_all(self, requests: Mapping[str, StepRequest],
                 while_waiting: Callable[[], None] = lambda: None
                 ) -> dict[str, StepResult[Any]]:
        results = super().step_all(requests, while_waiting)
        self.ticks.append((dict(requests), dict(results)))
        return results


def _cpu_us(work: Callable[[], None], ticks: int) -> float:
    gc.collect()   # a collection of the set-up's garbage inside one piece is not its cost
    start = time.process_time()
    work()
    return 1e6 * (time.process_time() - start) / max(1, ticks)


def _record(scenario: Path, duration_s: float) -> tuple[RunConfig, _Recording]:
    work = Path(tempfile.mkdtemp(prefix='simdat-step-path-'))
    config = RunConfig(scenario_path=scenario, output_dir=work / 'run', seed=42,
                       duration_s=duration_s,
                       clients=default_clients(load_scenario(scenario))).validated()
    loaded = load_run_scenario(config)
    params = client_params(config)
    cores = {spec.name: spec.factory(loaded, **params.get(spec.name, {}))
             for spec in client_specs(config.clients)}
    transport = _Recording(cores)
    execute_run(config, transport)
    return config, transport


def _pieces(config: RunConfig, recorded: _Recording, columns: bool) -> dict[str, Any]:
    specs = client_specs(config.clients)
    ticks = recorded.ticks
    n = len(ticks)
    srv = {s.name: service_class(s.service_type) for s in specs}
    state_types = {s.name: message_class(s.state_type) for s in specs}
    messages = {s.name: srv[s.name].Request() for s in specs}
    form = {s.name: columns and columns_pay(s) for s in specs}   # as RosTransport sends

    def fill() -> None:
        for requests, _ in ticks:
            cache = RequestCache()
            for spec in specs:
                fill_request(messages[spec.name], requests[spec.name], cache, form[spec.name])

    # Messages of every tick, kept, for the pieces after them.
    request_msgs: dict[str, list[Any]] = {s.name: [] for s in specs}
    for requests, _ in ticks:
        cache = RequestCache()
        for spec in specs:
            msg = srv[spec.name].Request()
            request_msgs[spec.name].append(fill_request(msg, requests[spec.name], cache,
                                                        form[spec.name]))
    request_bytes = {name: [serialize_message(m) for m in msgs]
                     for name, msgs in request_msgs.items()}
    response_msgs: dict[str, list[Any]] = {s.name: [] for s in specs}
    for requests, results in ticks:
        for spec in specs:
            response = srv[spec.name].Response(tick=requests[spec.name].tick,
                                               seed=requests[spec.name].seed,
                                               scenario_digest=requests[spec.name]
                                               .scenario_digest)
            response_msgs[spec.name].append(fill_response(
                response, results[spec.name], state_types[spec.name],
                requests[spec.name].time_ns, form[spec.name]))
    response_bytes = {name: [serialize_message(m) for m in msgs]
                      for name, msgs in response_msgs.items()}

    supervisor = {
        'fill_request': _cpu_us(fill, n),
        'serialize requests': _cpu_us(lambda: [serialize_message(m) for name in request_msgs
                                                for m in request_msgs[name]], n),
        'deserialize responses': _cpu_us(
            lambda: [deserialize_message(b, srv[name].Response) for name in response_bytes
                     for b in response_bytes[name]], n),
        'ack_result': _cpu_us(lambda: [ack_result(spec, requests[spec.name], response)
                                       for spec in specs
                                       for (requests, _), response in
                                       zip(ticks, response_msgs[spec.name], strict=False)], n),
    }
    scenario = load_run_scenario(config)
    params = client_params(config)
    clients: dict[str, dict[str, float]] = {}
    for spec in specs:
        name = spec.name
        core = SequencedClient(spec.factory(scenario, **params.get(name, {})))
        converted = [step_request_from_msg(m) for m in request_msgs[name]]
        clients[name] = {
            'deserialize request': _cpu_us(lambda name=name: [
                deserialize_message(b, srv[name].Request) for b in request_bytes[name]], n),
            'step_request_from_msg': _cpu_us(lambda name=name: [
                step_request_from_msg(m) for m in request_msgs[name]], n),
            'core step': _cpu_us(lambda core=core, converted=converted: [
                core.step(r) for r in converted], n),
            'fill_response': _cpu_us(lambda name=name: [
                fill_response(srv[name].Response(), results[name], state_types[name],
                              requests[name].time_ns, form[name])
                for requests, results in ticks], n),
            'serialize response': _cpu_us(lambda name=name: [
                serialize_message(m) for m in response_msgs[name]], n),
            'request bytes': sum(map(len, request_bytes[name])) / n,
            'response bytes': sum(map(len, response_bytes[name])) / n,
        }
    return {'ticks': n, 'supervisor_us': supervisor, 'clients_us': clients,
            'request_msgs': request_msgs, 'srv': srv}


def _round_trip(srv_type: Any, requests: list[Any], make: Callable[..., Executor],
                domain_id: int) -> float:
    """CPU us per call of a caller and an echoing server in one process over real DDS."""
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id)
    server = rclpy.create_node('step_path_server', context=context)
    caller = rclpy.create_node('step_path_caller', context=context)
    executor = make(context=context)
    executor.add_node(server)
    executor.add_node(caller)
    try:
        def echo(request: Any, response: Any) -> Any:
            response.tick = request.tick
            return response
        server.create_service(srv_type, '/step_path/step', echo)
        client = caller.create_client(srv_type, '/step_path/step')
        deadline = time.monotonic() + 60.0
        while not client.service_is_ready():
            if time.monotonic() > deadline:
                raise SystemExit('error: round trip: the service never appeared')
            executor.spin_once(timeout_sec=0.05)
        start = time.process_time()
        for request in requests:
            future = client.call_async(request)
            while not future.done():
                executor.spin_once(timeout_sec=1.0)
        return 1e6 * (time.process_time() - start) / max(1, len(requests))
    finally:
        executor.shutdown()
        server.destroy_node()
        caller.destroy_node()
        rclpy.try_shutdown(context=context)


def measure(scenario: Path = SCENARIO, duration_s: float = 4.0,
            domain_id: int = 205, columns: bool = True) -> dict[str, Any]:
    """The pieces' CPU us per tick (see the module docstring) as a dict."""
    config, recorded = _record(scenario, duration_s)
    pieces = _pieces(config, recorded, columns)
    round_trips: dict[str, dict[str, float]] = {}
    for name, msgs in pieces.pop('request_msgs').items():
        srv_type = pieces['srv'][name]
        round_trips[name] = {
            label: _round_trip(srv_type, msgs, make, domain_id)
            for label, make in (('lean', LeanExecutor), ('stock', SingleThreadedExecutor))}
    pieces.pop('srv')
    return {'scenario': scenario.name, 'duration_s': duration_s,
            'frames': 'columns to the bus and the ids' if columns else 'CanFrame[]', **pieces,
            'round_trip_us': round_trips}


def main(argv: list[str] | None = None) -> None:
    """The command line (see the module docstring)."""
    parser = argparse.ArgumentParser(description=(__doc__ or '').splitlines()[0])
    parser.add_argument('--duration', type=float, default=4.0, help='simulated seconds')
    parser.add_argument('--scenario', type=Path, default=SCENARIO)
    parser.add_argument('--domain-id', type=int, default=205)
    parser.add_argument('--json', action='store_true', help='print one JSON line')
    parser.add_argument('--classic', action='store_true',
                        help='frames as CanFrame[] (an outside client) instead of columns')
    args = parser.parse_args(argv)
    result = measure(args.scenario.resolve(), args.duration, args.domain_id, not args.classic)
    if args.json:
        print(json.dumps(result))
        return
    print(f'{result["scenario"]}, {result["ticks"]} ticks, frames as {result["frames"]}; '
          'CPU us per tick '
          f'(load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores: a shared '
          'machine inflates every figure)')
    sup = result['supervisor_us']
    print('supervisor, all clients: ' + ', '.join(f'{k} {v:.0f}' for k, v in sup.items())
          + f'; total {sum(sup.values()):.0f}')
    for name, pieces in result['clients_us'].items():
        cpu = {k: v for k, v in pieces.items() if not k.endswith('bytes')}
        trip = result['round_trip_us'][name]
        print(f'{name:11s} ' + ', '.join(f'{k} {v:.0f}' for k, v in cpu.items())
              + f'; total {sum(cpu.values()):.0f}; request {pieces["request bytes"]:.0f} B, '
              f'response {pieces["response bytes"]:.0f} B; one-process round trip '
              f'lean {trip["lean"]:.0f}, stock {trip["stock"]:.0f}')


if __name__ == '__main__':
    sys.exit(main())
