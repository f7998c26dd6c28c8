"""Detectors as plug-ins in the lockstep loop (issue 17 §2): real packages, processes, DDS.

(a) A toy third-party detector, pip-installed from a temporary package (a wheel written
here) into a ``--target`` folder (with a ``simdat.ids`` entry point) and put on PYTHONPATH,
runs as the client ``ids_toy`` of a lockstep graph beside the built-in rules; two lockstep
runs record the same bytes, and the same bytes as the in-process run.

(b) A node outside the project's packages (a script in a temporary folder importing only
rclpy and simdat_msgs) serves the IDS step service as ``my_ids`` and joins the graph; its
alerts are recorded as their own stream and the rest of the recording is what the graph
records without it.
"""

from __future__ import annotations

import base64
import hashlib
import json
import os
import subprocess
import sys
import textwrap
import zipfile
from dataclasses import replace
from pathlib import Path

import pytest
from graph_helpers import (
    GRAPH_TIMEOUT_S,
    ISOLATED_ENV,
    SCENARIOS,
    config,
    mcap_path,
    read_topics,
    run_graph,
    run_local,
)

from simdat_supervisor.recording.manifest import read_manifest
from simdat_supervisor.run.clients import default_clients
from simdat_supervisor.run.graph_runner import LockstepGraph
from simdat_vehicle.scenario.config import load_scenario

pytestmark = pytest.mark.usefixtures('no_leftovers')

TOY_MODULE = '''
"""A toy third-party IDS: flags an id that sends more frames in a tick than it ever did in
training (a per-id count ceiling)."""
import numpy as np
from simdat_ids.plugins.interface import DetectorAlert


class ToyIds:
    def __init__(self, slack=1):
        self.slack = int(slack)
        self.ceiling = {}

    def fit(self, segments):
        for batch in segments:
            ticks = batch.time_ns // 20_000_000
            for key, tick in sorted(set(zip(batch.key.tolist(), ticks.tolist()))):
                n = int(np.count_nonzero((batch.key == key) & (ticks == tick)))
                self.ceiling[key] = max(self.ceiling.get(key, 0), n)

    def reset(self, seed, tick_period_ns):
        self.last_scores = None

    def feed(self, frames, tick):
        keys = frames.key.tolist()
        counts = {k: keys.count(k) for k in sorted(set(keys))}
        self.last_scores = np.array([float(counts[k]) for k in keys])
        return [DetectorAlert.on_frame(frames, i, counts[k], self.ceiling.get(k, 0) + self.slack,
                                       detail='frames of the id in the tick [1]')
                for i, k in enumerate(keys) if counts[k] > self.ceiling.get(k, 0) + self.slack]
'''

DIST = 'toy_simdat_ids-0.1.0'
ENTRY_POINTS = '[simdat.ids]\ntoy = toyids:ToyIds\n'


def _wheel(folder: Path) -> Path:
    """The toy package as a wheel (a zip with its dist-info: no build backend needed)."""
    files = {
        'toyids.py': TOY_MODULE,
        f'{DIST}.dist-info/METADATA': 'Metadata-Version: 2.1\nName: toy-simdat-ids\n'
                                      'Version: 0.1.0\n',
        f'{DIST}.dist-info/WHEEL': 'Wheel-Version: 1.0\nGenerator: test\n'
                                   'Root-Is-Purelib: true\nTag: py3-none-any\n',
        f'{DIST}.dist-info/entry_points.txt': ENTRY_POINTS,
    }
    lines = []
    for name, text in files.items():
        digest = base64.urlsafe_b64encode(hashlib.sha256(text.encode()).digest()).rstrip(b'=')
        lines.append(f'{name},sha256={digest.decode()},{len(text.encode())}')
    lines.append(f'{DIST}.dist-info/RECORD,,')
    files[f'{DIST}.dist-info/RECORD'] = '\n'.join(lines) + '\n'
    path = folder / f'{DIST}-py3-none-any.whl'
    with zipfile.ZipFile(path, 'w') as whl:
        for name, text in files.items():
            whl.writestr(name, text)
    return path


@pytest.fixture
def toy_site(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """The toy package pip-installed into a target folder, on PYTHONPATH and sys.path."""
    src = tmp_path / 'toy-src'
    src.mkdir()
    site = tmp_path / 'site'
    subprocess.run([sys.executable, '-m', 'pip', 'install', '--quiet', '--no-deps',
                    '--no-index', '--target', str(site), str(_wheel(src))],
                   check=True, capture_output=True, timeout=300)
    assert (site / f'{DIST}.dist-info' / 'entry_points.txt').read_text() == ENTRY_POINTS
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.setenv('PYTHONPATH', os.pathsep.join(
        [str(site)] + [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p]))
    return site


def _scenario(tmp_path: Path, ids: str) -> Path:
    path = tmp_path / 'toy_flooding.yaml'
    path.write_text(textwrap.dedent(f'''\
        name: toy_flooding
        duration_s: 2.0
        tick_period_s: 0.02
        environment: {{backend: kinematic}}
        ego: {{initial_speed_mps: 25.0}}
        lead: {{present: true, initial_gap_m: 40.0, initial_speed_mps: 24.0}}
        ids: {ids}
        attacks:
          - {{type: flooding, start_tick: 60, duration_ticks: 20, frames_per_tick: 5}}
        '''))
    return path


def test_toy_entry_point_detector_runs_in_lockstep_byte_reproducibly(
        tmp_path: Path, domain_id: int, toy_site: Path) -> None:
    scenario = _scenario(tmp_path, '{detector: {plugin: toy, train_s: 1.0}}')
    clients = default_clients(load_scenario(scenario))
    assert 'ids_toy' in clients and 'ids' in clients
    cfg = config(tmp_path / 'a', scenario_path=scenario, duration_s=2.0, clients=clients)
    run_graph(cfg, domain_id)
    run_graph(replace(cfg, output_dir=tmp_path / 'b'), domain_id)
    local = run_local(replace(cfg, output_dir=tmp_path / 'local'))
    a, b = read_manifest(tmp_path / 'a'), read_manifest(tmp_path / 'b')
    assert '/simdat/ids_toy/state' in a['streams']
    assert a['streams'] == b['streams']
    assert mcap_path(tmp_path / 'a').read_bytes() == mcap_path(tmp_path / 'b').read_bytes() \
        == mcap_path(Path(local['run_dir'])).read_bytes()
    toy = read_topics(tmp_path / 'a')['/simdat/ids_toy/state']
    alerts = [al for state in toy for al in state.alerts]
    # Fitted on the first second (no alerts there), then the flood from tick 60 is flagged.
    assert alerts and min(al.tick for al in alerts) >= 59
    assert {al.detail for al in alerts} == {'frames of the id in the tick [1]'}


def test_unknown_plugin_is_one_line_before_any_process(tmp_path: Path) -> None:
    scenario = _scenario(tmp_path, '{detector: nosuchpkg:Nothing}')
    result = subprocess.run([sys.executable, '-m', 'simdat_supervisor.cli', 'run',
                             '--scenario', str(scenario), '--mode', 'inprocess',
                             '--out', str(tmp_path / 'r')], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 2, result.stderr
    assert result.stderr.startswith('error: ') and 'Traceback' not in result.stderr
    assert 'ids.detector ids_nothing' in result.stderr and 'nosuchpkg' in result.stderr
    assert not (tmp_path / 'r').exists()


OUTSIDE_NODE = '''
"""An IDS node that is not part of SimDAT-AV: rclpy and simdat_msgs only (the contract of
README "Bring your own IDS"). Flags every frame whose id is below 0x100."""
import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from simdat_msgs.msg import IdsAlert, RunEnd
from simdat_msgs.srv import IdsStep
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

NAME = sys.argv[1]


class MyIds(Node):
    def __init__(self):
        super().__init__(NAME, parameter_overrides=[Parameter('use_sim_time', value=True)])
        self.create_service(IdsStep, f'/simdat/{NAME}/step', self.step)
        qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.done = False
        self.create_subscription(RunEnd, '/simdat/run_end', self.end, qos)

    def end(self, msg):
        self.done = True

    def step(self, request, response):
        response.tick = request.tick
        response.seed = request.seed
        response.scenario_digest = request.scenario_digest
        response.state.tick = request.tick
        response.state.frames_checked = len(request.rx_frames)
        for f in request.rx_frames:
            if f.arbitration_id < 0x100:
                response.state.alerts.append(IdsAlert(
                    tick=max(request.tick - 1, 0), bus_time_ns=f.bus_time_ns, rule=0,
                    arbitration_id=f.arbitration_id, residual=float(f.arbitration_id),
                    threshold=256.0, severity=IdsAlert.SEVERITY_LOW, detail='low id'))
        return response


def main():
    rclpy.init()
    node = MyIds()
    try:
        while not node.done:
            rclpy.spin_once(node, timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


main()
'''


def test_a_node_outside_the_project_joins_the_graph_as_an_ids_client(
        tmp_path: Path, domain_id: int) -> None:
    script = tmp_path / 'outside' / 'my_ids.py'
    script.parent.mkdir()
    script.write_text(OUTSIDE_NODE)
    scenario = SCENARIOS / 'short_kinematic.yaml'
    base = default_clients(load_scenario(scenario))
    cfg = config(tmp_path / 'with', scenario_path=scenario, duration_s=1.0,
                 clients=base + ('my_ids',))
    lines: list[str] = []
    env = {**ISOLATED_ENV}
    with LockstepGraph(cfg, domain_id=domain_id, env=env, log=lines.append) as graph:
        node_env = {**os.environ, **env, 'ROS_DOMAIN_ID': str(domain_id),
                    'PYTHONPATH': os.environ.get('PYTHONPATH', '')}
        outside = subprocess.Popen([sys.executable, str(script), 'my_ids'], cwd=script.parent,
                                   env=node_env, stdin=subprocess.DEVNULL,
                                   stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        try:
            graph.start_clients()  # as `simdat run --clients ...,my_ids`: my_ids not started
            graph.start_supervisor()
            result = graph.wait_supervisor(GRAPH_TIMEOUT_S)
            outside.wait(timeout=60)
        finally:
            if outside.poll() is None:
                outside.kill()
                outside.wait()
    assert result.returncode == 0, '\n'.join(lines[-30:])
    assert any(line.startswith('[my_ids] not started here: an outside node') for line in lines)
    streams = read_manifest(tmp_path / 'with')['streams']
    mine = read_topics(tmp_path / 'with')['/simdat/my_ids/state']
    assert len(mine) == 50 and [s.tick for s in mine] == list(range(50))
    alerts = [a for s in mine for a in s.alerts]
    assert alerts and all(a.arbitration_id < 0x100 and a.detail == 'low id' for a in alerts)
    # The outside client changes nothing else: every other stream as without it.
    alone = run_local(replace(cfg, output_dir=tmp_path / 'alone', clients=base))
    other = read_manifest(Path(alone['run_dir']))['streams']
    assert {k: v for k, v in streams.items() if k != '/simdat/my_ids/state'} == other


def test_schema_shows_the_detector_key() -> None:
    from simdat_supervisor.cli.schema import scenario_schema

    schema = scenario_schema()
    ids = schema['$defs']['IdsSection']['properties']
    assert 'detector' in ids and 'Plug-in detectors' in ids['detector']['description']
    accepted = json.dumps(ids['detector'])
    assert '"string"' in accepted and 'DetectorEntry' in accepted and '"array"' in accepted
    assert sorted(schema['$defs']['DetectorEntry']['properties']) == [
        'name', 'params', 'plugin', 'train', 'train_s']


@pytest.mark.parametrize('ids, message', [
    ('{detector: [interval, interval]}', "ids.detector: detector 'ids_interval' is listed twice"),
    ('{detector: {plugin: interval, name: Bad}}', 'ids.detector[0].name: '),
    ('{detector: {plugin: interval, train: x, train_s: 1.0}}', 'give train or train_s, not both'),
    ('{detector: {plugin: interval, train: nosuch_run}}', 'nosuch_run: no such run folder'),
])
def test_bad_detector_entries_are_one_line(tmp_path: Path, ids: str, message: str) -> None:
    scenario = _scenario(tmp_path, ids)
    result = subprocess.run([sys.executable, '-m', 'simdat_supervisor.cli', 'run',
                             '--scenario', str(scenario), '--mode', 'inprocess',
                             '--out', str(tmp_path / 'r')], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 2 and result.stderr.count('\n') == 1, result.stderr
    assert result.stderr.startswith('error: ') and message in result.stderr, result.stderr


def test_an_outside_ids_node_is_refused_where_it_cannot_join(tmp_path: Path) -> None:
    """In-process runs have no DDS graph to join: a client name that is neither registered nor
    a plug-in of the scenario is a one-line error there, before anything runs."""
    result = subprocess.run([sys.executable, '-m', 'simdat_supervisor.cli', 'run',
                             '--scenario', str(SCENARIOS / 'short_kinematic.yaml'), '--mode',
                             'inprocess', '--clients', 'brake,bus,powertrain,sensor,my_ids',
                             '--out', str(tmp_path / 'r')], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode != 0
    assert result.stderr.strip().splitlines()[-1] == (
        'error: clients: my_ids is no plug-in of the scenario (ids.detector): an outside IDS '
        'node can join lockstep runs only')
    assert not (tmp_path / 'r').exists()
