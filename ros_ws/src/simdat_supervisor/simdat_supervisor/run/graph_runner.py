"""Starts the lockstep graph as separate OS processes and stops it cleanly.

The stand-in for ``ros2 launch`` (not on PyPI): each node runs from its installed console
entry point, exactly what ``ros2 run <package> <executable>`` starts, with its own ROS
parameters. Output is streamed line by line, prefixed with the node name.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import json
import os
import signal
import subprocess
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

from simdat_supervisor.errors import EXIT_INTERRUPTED, ConfigError, SimdatError
from simdat_supervisor.run import dds_shm
from simdat_supervisor.run.clients import (
    CLIENTS,
    IDS_CLIENT_NAME,
    client_specs,
    outside_clients,
)
from simdat_supervisor.run.session import RunConfig, client_params
from simdat_vehicle.scenario.config import load_scenario

SUMMARY_PREFIX = 'SIMDAT_SUMMARY '
_PR_SET_PDEATHSIG = 1
_STOP_GRACE_S = 5.0
# A client that exited 0 got the run-end notice; the supervisor still waits up to 5 s for
# every client's ack of it (a dead client never acks) and finalises the recording.
_RUN_END_GRACE_S = 30.0
_FINALISE_GRACE_S = 60.0   # a stopped supervisor closes the tables and hashes every file


def _die_with_parent() -> None:
    """In the child: SIGKILL when the runner dies, so no node outlives a crashed runner."""
    libc = ctypes.CDLL(ctypes.util.find_library('c'), use_errno=True)
    libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)


def executable(package: str, name: str) -> Path:
    """The installed console script of ``package`` (what ``ros2 run`` would execute)."""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    try:
        path = Path(get_package_prefix(package)) / 'lib' / package / name
    except PackageNotFoundError as err:
        raise ConfigError(f'package {package} is not installed: run tools/setup.sh and '
                          'source tools/env.sh') from err
    if not path.exists():
        raise ConfigError(f'{path}: no such executable (rebuild with tools/setup.sh)')
    return path


def ros_param(value: Any) -> str:
    """A Python value written as a ros2 parameter literal."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, (list, tuple)):
        return '[' + ','.join(str(v) for v in value) + ']'
    if isinstance(value, str):
        return value if value else "''"
    return repr(value)


def node_command(package: str, name: str, params: Mapping[str, Any]) -> list[str]:
    """The command that runs a node's installed executable with its parameters."""
    command = [str(executable(package, name)), '--ros-args']
    for key, value in params.items():
        command += ['-p', f'{key}:={ros_param(value)}']
    return command


def default_domain_id() -> int:
    """ROS_DOMAIN_ID if set, else one derived from the pid so runs do not talk to each other."""
    env = os.environ.get('ROS_DOMAIN_ID')
    if env:
        return int(env)
    return 101 + os.getpid() % 100


@dataclass
class _Process:
    name: str
    popen: subprocess.Popen[str]
    reader: threading.Thread
    last_error: str = ''   # the node's last 'error: ...' line, for the runner's own message


@dataclass
class GraphResult:
    """How a graph run ended: return code and the supervisor's summary."""
    returncode: int
    summary: dict[str, Any] | None
    wall_s: float


@dataclass
class LockstepGraph:
    """A context manager owning every process of one lockstep graph."""

    config: RunConfig
    domain_id: int = field(default_factory=default_domain_id)
    client_params: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    log: Callable[[str], None] | None = None
    env: Mapping[str, str] = field(default_factory=dict)
    supervisor_params: Mapping[str, Any] = field(default_factory=dict)
    run_end_grace_s: float = _RUN_END_GRACE_S   # after a client's clean exit on run end
    # Scheduling niceness of every node process (None: inherited). Below 0 the graph is served
    # before other work of the host; that needs CAP_SYS_NICE, else one log line says so.
    nice: int | None = None
    _procs: dict[str, _Process] = field(default_factory=dict)
    _summary: dict[str, Any] | None = None
    _signalled: set[str] = field(default_factory=set)
    _renice_refused: bool = False
    _shm_before: set[str] | None = None

    def __enter__(self) -> LockstepGraph:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _environment(self) -> dict[str, str]:
        env = dict(os.environ)
        env.update({'ROS_DOMAIN_ID': str(self.domain_id), 'PYTHONUNBUFFERED': '1',
                    'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'})
        env.update(self.env)
        return env

    def _spawn(self, name: str, command: list[str]) -> None:
        if self._shm_before is None:
            removed = dds_shm.remove_orphans()   # what a SIGKILLed earlier run left
            if removed and self.log is not None:
                self.log(f'[runner] removed {len(removed)} stale DDS shared-memory segments '
                         'of processes that no longer exist')
            self._shm_before = dds_shm.segments()
        if name in self._procs and self._procs[name].popen.poll() is None:
            raise SimdatError(f'{name} is already running')
        popen = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                 stdin=subprocess.DEVNULL, text=True, env=self._environment(),
                                 preexec_fn=_die_with_parent)
        reader = threading.Thread(target=self._pump, args=(name, popen), daemon=True)
        self._procs[name] = _Process(name, popen, reader)
        reader.start()
        if self.nice is not None:
            self._renice(name, popen.pid)

    def _renice(self, name: str, pid: int) -> None:
        """Set the node's niceness (wall time only: the recording never depends on it)."""
        assert self.nice is not None
        try:
            os.setpriority(os.PRIO_PROCESS, pid, self.nice)
        except PermissionError:
            if self.log is not None and not self._renice_refused:
                self.log(f'[runner] nice {self.nice}: not permitted (needs root or '
                         'CAP_SYS_NICE); the graph runs at the inherited priority')
            self._renice_refused = True
        except ProcessLookupError:
            pass   # the node already exited; its exit code says why

    def _pump(self, name: str, popen: subprocess.Popen[str]) -> None:
        assert popen.stdout is not None
        for line in popen.stdout:
            line = line.rstrip('\n')
            if line.startswith(SUMMARY_PREFIX):
                self._summary = json.loads(line[len(SUMMARY_PREFIX):])
                continue
            if 'error: ' in line:
                self._procs[name].last_error = line[line.index('error: ') + 7:]
            if self.log is not None:
                self.log(f'[{name}] {line}')

    def start_clients(self, names: Iterable[str] | None = None) -> None:
        """Start the client nodes (all of the run's by default); outside IDS nodes (IDS
        clients the scenario does not define) are not started: the supervisor waits for them."""
        specs = {s.name: s for s in client_specs(self.config.clients)}
        from_config = client_params(self.config)   # e.g. the bus node's interconnect
        # Only an unregistered IDS-protocol name can be an outside node: the scenario (its
        # ids.detector plug-ins) is read again only then.
        outside = (outside_clients(specs, load_scenario(self.config.scenario_path))
                   if any(IDS_CLIENT_NAME.match(n) and n not in CLIENTS for n in specs) else ())
        for name in (names if names is not None else specs):
            if name in outside:
                if self.log is not None:
                    self.log(f'[{name}] not started here: an outside node serving '
                             f'/simdat/{name}/step joins (the supervisor waits for it)')
                continue
            spec = specs[name]
            params = {'use_sim_time': True, 'scenario': str(self.config.scenario_path),
                      **from_config.get(name, {}), **self.client_params.get(name, {})}
            params['mode'] = self.config.mode
            if self.config.mode == 'lockstep':  # end with the supervisor's run-end notice
                params.setdefault('exit_on_run_end', True)
            if self.config.mode == 'async':  # free-running cores seed themselves
                params.update(use_sim_time=False, seed=self.config.seed)
                if self.config.tick_period_s is not None:
                    params['tick_period_s'] = float(self.config.tick_period_s)
            self._spawn(name, node_command(spec.package, spec.executable, params))

    def start_supervisor(self) -> None:
        """Start the supervisor node with the run's parameters."""
        config = self.config
        params: dict[str, Any] = {
            'scenario': str(config.scenario_path), 'output_dir': str(config.output_dir),
            'seed': config.seed, 'clients': list(config.clients),
            'stall_timeout_s': config.stall_timeout_s, 'stall_policy': config.stall_policy,
            'interconnect': config.interconnect, 'can_interface': config.can_interface,
            'can_channel': config.can_channel, 'can_options': config.can_options,
            'use_sim_time': config.mode != 'async', 'mode': config.mode,
            **self.supervisor_params}
        if config.duration_s is not None:
            params['duration_s'] = float(config.duration_s)
        if config.tick_period_s is not None:
            params['tick_period_s'] = float(config.tick_period_s)
        self._spawn('supervisor', node_command('simdat_supervisor', 'supervisor', params))

    def pid(self, name: str) -> int:
        """Process id of a started node."""
        return self._procs[name].popen.pid

    def send_signal(self, name: str, sig: int) -> None:
        """Send a signal to a started node."""
        self._signalled.add(name)
        self._procs[name].popen.send_signal(sig)

    def running(self, name: str) -> bool:
        """True while the process of node ``name`` runs."""
        return name in self._procs and self._procs[name].popen.poll() is None

    def wait_exit(self, name: str, timeout_s: float) -> int | None:
        """Wait for node ``name`` to exit by itself; its exit code, None if still running."""
        try:
            return self._procs[name].popen.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            return None

    def wait_supervisor(self, timeout_s: float | None = None) -> GraphResult:
        """Wait for the supervisor to finish; a client that exits first ends the run.

        Without this a client that fails at start-up (bad parameter) would leave the
        supervisor waiting for it forever. A client that exits cleanly (code 0) has ended with
        the run's end notice: the supervisor gets a grace period to exit after it.
        """
        start = time.monotonic()
        proc = self._procs['supervisor']
        clean_exit_at: float | None = None
        while True:
            try:
                code = proc.popen.wait(timeout=0.2)
                break
            except subprocess.TimeoutExpired:
                pass
            for other in self._procs.values():
                exited = other.popen.poll()
                if other is proc or exited is None or self._killed(other):
                    continue
                if exited == 0:  # ended with the run (exit_on_run_end): the supervisor follows
                    clean_exit_at = clean_exit_at or time.monotonic()
                    if time.monotonic() - clean_exit_at < self.run_end_grace_s:
                        continue
                    if self._summary is not None:
                        return self._stop_after_summary(start)
                self.stop()  # joins the readers: last_error is complete
                reason = other.last_error or 'see its log above'
                raise SimdatError(f'{other.name} exited with code {exited} before the '
                                  f'run ended: {reason}')
            if timeout_s is not None and time.monotonic() - start > timeout_s:
                raise SimdatError(f'supervisor still running after {timeout_s} s')
        proc.reader.join(timeout=5.0)
        return GraphResult(code, self._summary, time.monotonic() - start)

    def _stop_after_summary(self, start: float) -> GraphResult:
        """The supervisor printed its summary (recording finalised) but hangs in shutdown.

        The run itself is complete, so this is not a failed run: stop the process, say so,
        and report the exit the summary implies.
        """
        if self.log is not None:
            self.log(f'[runner] warning: supervisor still running {self.run_end_grace_s:.0f} s '
                     'after its summary and its clients\' exit; stopping it (the recording '
                     'was finalised before the summary)')
        self.stop()
        assert self._summary is not None
        code = EXIT_INTERRUPTED if self._summary.get('interrupted') else 0
        return GraphResult(code, self._summary, time.monotonic() - start)

    def _killed(self, proc: _Process) -> bool:
        """True if the graph itself signalled this process (a test killing a client)."""
        return proc.name in self._signalled

    def interrupt(self) -> GraphResult:
        """Ctrl-C of the runner: stop the graph, the supervisor first, and report its end.

        The supervisor ends the run at the next tick boundary (its clients still answer),
        finalises the recording and prints its summary; only then are the clients stopped.
        """
        start = time.monotonic()
        self.stop()
        proc = self._procs.get('supervisor')
        code = proc.popen.returncode if proc is not None else None
        return GraphResult(code if code is not None else 130, self._summary,
                           time.monotonic() - start)

    def stop(self) -> None:
        """SIGINT the supervisor and let it finalise; then SIGINT, SIGTERM, SIGKILL the rest."""
        supervisor = self._procs.get('supervisor')
        if supervisor is not None and supervisor.popen.poll() is None:
            self._signalled.add('supervisor')
            supervisor.popen.send_signal(signal.SIGINT)
            try:
                supervisor.popen.wait(timeout=_FINALISE_GRACE_S)
            except subprocess.TimeoutExpired:
                pass
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            alive = [p for p in self._procs.values() if p.popen.poll() is None]
            if not alive:
                break
            for proc in alive:
                proc.popen.send_signal(sig)
            deadline = time.monotonic() + _STOP_GRACE_S
            for proc in alive:
                try:
                    proc.popen.wait(timeout=max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    pass
        for proc in self._procs.values():
            proc.reader.join(timeout=2.0)
        if self._shm_before is not None:
            dds_shm.remove_stale(self._shm_before)
