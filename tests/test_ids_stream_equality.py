"""The in-loop (streaming) IDS gives the same alerts as one offline pass (issue 14).

Every shipped scenario (the attack set and the default drive) runs in-process with the IDS
client recording the frames it was handed per tick and the alerts it answered with; one
offline ``Detector.detect`` over all those frames must give exactly the same alerts (rule, id,
bus time, residual, threshold, severity, detail). The silence monitor's alerts are in-loop
only (``now`` is a tick boundary, not a frame) and are left out of the comparison.

On the shared ROAD captures (skipped where /work/shared/data is absent) the streaming detector
with the ROAD profile and model (clock-offset periodicity: the slot-grid phase is carried
between feeds) is fed tick-sized slices of each capture and compared with one offline pass,
frame indices included.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from simdat_ids.detection.detector import Detector, SilenceMonitor, StreamingDetector
from simdat_ids.detection.frames import FrameBatch
from simdat_ids.detection.ids_client import IdsClient
from simdat_ids.detection.ids_state import IdsAlert, IdsState
from simdat_ids.detection.model import Model
from simdat_ids.detection.profile import load_profile
from simdat_ids.evaluation.log_reader import read_log
from simdat_ids.rules.secoc_rule import SecOcContext
from simdat_supervisor.lockstep.engine import InProcessTransport
from simdat_supervisor.run.clients import client_specs, default_clients
from simdat_supervisor.run.session import RunConfig, execute_run, load_run_scenario
from simdat_vehicle.protocol.step import StepRequest, StepResult
from simdat_vehicle.scenario.config import DEFAULT_SCENARIO_PATH

ROOT = Path(__file__).resolve().parents[1]
IDS = ROOT / 'ros_ws/src/simdat_ids/simdat_ids'
SCENARIOS = sorted((IDS / 'config/scenarios').glob('*.yaml')) + [DEFAULT_SCENARIO_PATH]
ROAD = ROOT.parent.parent / 'shared' / 'data' / 'road'
if not ROAD.exists():  # a checkout at /work/main rather than /work/wt/NAME
    ROAD = ROOT.parent / 'shared' / 'data' / 'road'
road = pytest.mark.skipif(not (ROAD / 'metadata.json').exists(),
                          reason=f'ROAD captures not found at {ROAD} (shared data absent)')
TICK_NS = 20_000_000


class TappedIds:
    """The real IDS client, keeping every tick's delivered frames and in-loop alerts."""

    name = 'ids'

    def __init__(self, client: IdsClient) -> None:
        self.client = client
        self.batches: list[FrameBatch] = []
        self.alerts: list[IdsAlert] = []

    def step(self, request: StepRequest) -> StepResult[IdsState]:
        """Step the client; keep what it was given and what it said."""
        result = self.client.step(request)
        self.batches.append(FrameBatch.from_frames(request.rx_frames))
        self.alerts.extend(result.state.alerts)
        return result

    def __getattr__(self, name: str) -> Any:
        return getattr(self.client, name)


def alert_key(rule: int, arbitration_id: int, time_ns: int, residual: float, threshold: float,
              severity: int, detail: str) -> tuple[Any, ...]:
    """What must be equal between the two paths."""
    return (time_ns, rule, arbitration_id, detail, residual, threshold, severity)


@pytest.mark.parametrize('scenario', SCENARIOS, ids=lambda p: p.stem)
def test_in_loop_alerts_equal_one_offline_pass(scenario: Path, tmp_path: Path) -> None:
    config = RunConfig(scenario_path=scenario, output_dir=tmp_path / 'run', seed=7,
                       mode='inprocess')
    config = replace(config, clients=default_clients(load_run_scenario(config))).validated()
    loaded = load_run_scenario(config)
    cores: dict[str, Any] = {s.name: s.factory(loaded) for s in client_specs(config.clients)}
    tap = TappedIds(cores['ids'])
    cores['ids'] = tap
    execute_run(config, InProcessTransport(cores))
    assert len(tap.batches) > 100
    batch = FrameBatch.concat(tap.batches)
    assert len(batch) > 1000
    silence = SilenceMonitor.DETAIL
    in_loop = sorted(alert_key(a.rule, a.arbitration_id, a.bus_time_ns, a.residual,
                               a.threshold, a.severity, a.detail)
                     for a in tap.alerts if a.detail != silence)
    # The built-in rules' plug-in as the run left it: its profile, model and SecOC context.
    rules = tap.client.detector
    context = SecOcContext(config.seed, rules.secoc_key, rules.tick_period_ns,
                           rules.profile.secoc_window_ticks)
    detector = Detector(rules.profile, rules.model, context)
    offline = sorted(alert_key(a.rule, a.arbitration_id, a.time_ns, a.residual, a.threshold,
                               a.severity, a.detail)
                     for a in detector.detect(batch))
    assert in_loop == offline
    if 'attacks' in scenario.read_text():
        assert offline, 'an attack scenario raised no alert at all'


def tick_slices(batch: FrameBatch) -> list[slice]:
    """Consecutive slices of a capture, one per 20 ms of its own time (empty ones included)."""
    t = batch.time_ns - batch.time_ns[0]
    edges = np.searchsorted(t, np.arange(0, int(t[-1]) + TICK_NS, TICK_NS), side='left')
    edges = np.append(edges, len(batch))
    return [slice(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:], strict=True)]


@road
@pytest.mark.parametrize('capture', ['correlated_signal_attack_1', 'fuzzing_attack_1',
                                     'reverse_light_off_attack_1'])
def test_streaming_equals_offline_on_road(capture: str) -> None:
    profile = load_profile(IDS / 'config/road_profile.yaml')
    model = Model.load(IDS / 'config/road_model.json')
    detector = Detector(profile, model)
    batch, _ = read_log(ROAD / f'{capture}.log')
    offline = detector.detect(batch)
    stream = StreamingDetector(detector)
    streamed = []
    for part in tick_slices(batch):
        streamed += stream.feed_batch(batch.take(part))
    assert offline
    streamed += stream.flush()
    assert sorted(streamed, key=lambda a: (a.frame_index, a.rule, a.detail)) == offline
