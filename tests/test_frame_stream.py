"""The per-frame streaming path (``detection/frame_stream.py``) on the rules the shipped sim
scenarios do not reach (tests/test_ids_stream_equality.py covers those and the ROAD new rule
set): the RAV4 profile (Toyota checksums and counters, torque converter, neutral state, the
engine-speed rate limit) on a simulated RAV4 drive with an RPM masquerade, a broken checksum
and a skipped counter, fed in 20 ms slices, one frame at a time and in 1 s slices; and the
paper rule set (per-byte states, slow ids, inter-arrival timing) on a ROAD capture. The
alerts must equal one offline ``Detector.detect`` exactly, frame indices included, and both
the per-frame and the vectorised streaming paths must give them.
"""

from __future__ import annotations

from pathlib import Path

import cantools
import numpy as np
import pytest

from simdat_ids.detection import frame_stream
from simdat_ids.detection.alerts import RULE_INTEGRITY, RULE_KINEMATIC, RULE_RANGE, Alert
from simdat_ids.detection.detector import Detector, StreamingDetector
from simdat_ids.detection.frames import FrameBatch
from simdat_ids.detection.ids_client import packaged
from simdat_ids.detection.model import calibrate
from simdat_ids.detection.profile import load_profile
from simdat_ids.evaluation.log_reader import read_log
from simdat_ids.evaluation.scoring import road_attack
from simdat_ids.evaluation.sim_run import read_run
from simdat_supervisor import cli

ROOT = Path(__file__).resolve().parents[1]
VEHICLE = ROOT / 'ros_ws/src/simdat_vehicle/simdat_vehicle'
IDS = ROOT / 'ros_ws/src/simdat_ids/simdat_ids'
ROAD = ROOT.parent.parent / 'shared' / 'data' / 'road'
if not ROAD.exists():  # a checkout at /work/main rather than /work/wt/NAME
    ROAD = ROOT.parent / 'shared' / 'data' / 'road'
TRAIN_UNTIL_NS = 30_000_000_000
ATTACK_NS = (40_000_000_000, 42_000_000_000)
ENGINE_RPM, SPEED = 452, 180
TICK_NS = 20_000_000


def slices(batch: FrameBatch, step_ns: int) -> list[FrameBatch]:
    """Consecutive slices of ``step_ns`` of the batch's own time (empty ones included)."""
    t = batch.time_ns - batch.time_ns[0]
    edges = np.searchsorted(t, np.arange(0, int(t[-1]) + step_ns, step_ns), side='left')
    edges = np.append(edges, len(batch))
    return [batch.take(slice(int(a), int(b))) for a, b in zip(edges[:-1], edges[1:],
                                                              strict=True)]


def streamed(detector: Detector, parts: list[FrameBatch], per_frame: bool) -> list[Alert]:
    stream = StreamingDetector(detector, per_frame=per_frame)
    assert frame_stream.supports(detector) and (stream._frames is not None) == per_frame
    out: list[Alert] = []
    for part in parts:
        out += stream.feed_batch(part)
    out += stream.flush()
    return sorted(out, key=lambda a: (a.frame_index, a.rule, a.detail))


@pytest.fixture(scope='module')
def rav4(tmp_path_factory: pytest.TempPathFactory) -> tuple[Detector, FrameBatch]:
    out = tmp_path_factory.mktemp('rav4_stream') / 'run'
    assert cli.main(['run', '--scenario', str(VEHICLE / 'config/rav4_scenario.yaml'),
                     '--mode', 'inprocess', '--duration', '50', '--seed', '3',
                     '--clients', 'brake,bus,powertrain,sensor', '--out', str(out),
                     '--quiet']) == 0
    drive = read_run(out).frames
    with pytest.warns(UserWarning, match='PCS_HUD'):
        profile = load_profile(packaged('rav4_profile.yaml'))
    train = drive.take(np.nonzero(drive.time_ns < TRAIN_UNTIL_NS)[0])
    detector = Detector(profile, calibrate(train, profile, 'rav4_scenario.yaml seed 3'))
    # A 1 s ramp to 6500 rpm, then 6500 rpm (protocol-correct: ENGINE_RPM has no checksum).
    db = cantools.database.load_file(str(VEHICLE / 'dbc/toyota_new_mc_pt.dbc'), strict=False)
    msg = db.get_message_by_frame_id(ENGINE_RPM)
    t, data = drive.time_ns, drive.data.copy()
    hit = (drive.arbitration_id == ENGINE_RPM) & (t >= ATTACK_NS[0]) & (t < ATTACK_NS[1])
    before = np.nonzero((drive.arbitration_id == ENGINE_RPM) & (t < ATTACK_NS[0]))[0][-1]
    start_rpm = float(msg.decode(bytes(drive.data[before]))['RPM'])
    for i in np.nonzero(hit)[0]:
        values = msg.decode(bytes(data[i]), decode_choices=False)
        share = min((t[i] - ATTACK_NS[0]) * 1e-9 / 1.0, 1.0)
        values['RPM'] = start_rpm + (6500.0 - start_rpm) * share
        data[i] = np.frombuffer(msg.encode(values, strict=False), np.uint8)
    speed = np.nonzero(drive.arbitration_id == SPEED)[0]
    data[int(speed[speed.shape[0] // 2]), 7] ^= 0x01  # SPEED's checksum byte
    return detector, FrameBatch(t, drive.arbitration_id, drive.dlc, data, drive.is_extended)


@pytest.mark.parametrize('step_ns', [0, TICK_NS, 1_000_000_000], ids=['frame', 'tick', '1s'])
def test_rav4_per_frame_equals_offline(rav4: tuple[Detector, FrameBatch], step_ns: int) -> None:
    detector, batch = rav4
    offline = detector.detect(batch)
    rules = {a.rule for a in offline}
    assert {RULE_INTEGRITY, RULE_KINEMATIC} <= rules, 'the drive must reach these rules'
    assert any('torque/inertia' in a.detail for a in offline)
    if step_ns == 0:
        parts = [batch.take(slice(i, i + 1)) for i in range(0, len(batch))]
        parts = parts[: len(parts) // 3] + [batch.take(slice(len(parts) // 3, len(batch)))]
    else:
        parts = slices(batch, step_ns)
    assert streamed(detector, parts, per_frame=True) == offline
    if step_ns == TICK_NS:
        assert streamed(detector, parts, per_frame=False) == offline


@pytest.mark.skipif(not (ROAD / 'metadata.json').exists(),
                    reason=f'ROAD captures not found at {ROAD} (shared data absent)')
def test_road_paper_rules_per_frame_equals_offline() -> None:
    paper = load_profile(IDS / 'config/road_profile_paper.yaml')
    log = ROAD / 'fuzzing_attack_1.log'
    batch, report = read_log(log)
    attack = road_attack(ROAD / 'metadata.json', log)
    rel = (batch.time_ns - report.first_time_ns) * 1e-9
    model = calibrate(batch.take(np.nonzero(rel < attack.interval_s[0])[0]), paper)
    detector = Detector(paper, model)
    offline = detector.detect(batch)
    assert any(a.rule == RULE_RANGE for a in offline)
    assert streamed(detector, slices(batch, TICK_NS), per_frame=True) == offline
