"""The published baselines as plug-ins: fitted on benign traffic only, silent on benign
traffic, flagging what their papers say they catch, the same alerts however the stream is cut
into ticks."""

from __future__ import annotations

import numpy as np
import pytest
from synthetic import insert, traffic

from simdat_ids.baselines.entropy import EntropyDetector, id_entropy_bits
from simdat_ids.baselines.interval import UNKNOWN_SCORE, IntervalDetector
from simdat_ids.detection.frames import FrameBatch
from simdat_ids.plugins.interface import IdsDetector
from simdat_ids.plugins.loading import PluginError, build_detector, detector_class, fed_ticks
from simdat_ids.plugins.rules_detector import RulesDetector

PERIOD_NS = 20_000_000


def _feed(detector: IdsDetector, frames: FrameBatch, period_ns: int = PERIOD_NS
          ) -> list[tuple[int, int, float]]:
    """(bus time, id, score) of every alert, feeding tick by tick."""
    detector.reset(7, period_ns)
    out = []
    for tick, batch in fed_ticks(frames, period_ns):
        out += [(a.time_ns, a.arbitration_id, a.score) for a in detector.feed(batch, tick)]
    return out


def test_interval_detector_flags_frames_injected_between_genuine_ones() -> None:
    detector = IntervalDetector()
    detector.fit([traffic(1, 10.0)])
    benign = traffic(2, 10.0)
    assert _feed(detector, benign) == []  # threshold >= the largest benign ratio
    t0 = int(benign.time_ns[np.nonzero(benign.arbitration_id == 0x100)[0][300]])
    attacked, _ = insert(benign, [t0 + 3_000_000], [0x100], [bytes(8)])
    alerts = _feed(detector, attacked)
    assert (t0 + 3_000_000, 0x100) in {(t, i) for t, i, _ in alerts}
    assert all(i == 0x100 for _, i, _ in alerts)
    assert min(s for _, _, s in alerts) > 2.0  # the paper's rule: under half the period


def test_interval_detector_flags_unknown_ids_only_once_fitted() -> None:
    benign = traffic(2, 2.0)
    t = int(benign.time_ns[100])
    attacked, _ = insert(benign, [t + 1000], [0x7AB], [bytes(8)])
    assert _feed(IntervalDetector(), attacked) == []  # unfitted: no white-list
    detector = IntervalDetector()
    detector.fit([traffic(1, 2.0)])
    assert _feed(detector, attacked) == [(t + 1000, 0x7AB, UNKNOWN_SCORE)]


def test_entropy_detector_flags_a_flood_and_not_benign_traffic() -> None:
    detector = EntropyDetector(window_s=0.5)
    detector.fit([traffic(1, 10.0)])
    benign = traffic(2, 10.0)
    assert _feed(detector, benign) == []
    start = int(benign.time_ns[0]) + 5_000_000_000
    times = [start + k * 500_000 for k in range(400)]  # 2000 frames/s of id 0 for 0.2 s
    alerts = _feed(detector, insert(benign, times, [0] * 400, [bytes(8)] * 400)[0])
    assert alerts and min(t for t, _, _ in alerts) >= start
    assert max(t for t, _, _ in alerts) <= times[-1] + 500_000_000  # the window passes


def test_entropy_of_ids() -> None:
    assert id_entropy_bits(np.array([1, 2, 3, 4])) == pytest.approx(2.0)
    assert id_entropy_bits(np.array([5, 5, 5])) == 0.0
    assert id_entropy_bits(np.zeros(0, np.int64)) == 0.0


@pytest.mark.parametrize('name', ['interval', 'rules'])
def test_the_same_alerts_whatever_the_tick_length(name: str) -> None:
    """Streaming state is carried between feeds: 10 ms and 20 ms ticks give the same frame
    alerts (the frame-level detectors; entropy judges windows at tick ends by design)."""
    benign = traffic(1, 6.0)
    t = int(benign.time_ns[200])
    attacked, _ = insert(benign, [t + 2_000_000 + k * 1_000_000 for k in range(20)],
                         [0x100] * 20, [bytes(8)] * 20)
    detector = build_detector(name)
    detector.fit([traffic(3, 6.0)])
    a = _feed(detector, attacked, 20_000_000)
    b = _feed(detector, attacked, 10_000_000)
    assert a and sorted(a) == sorted(b)
    assert _feed(detector, attacked, 20_000_000) == a  # reset forgets the previous stream


def test_rules_detector_is_the_built_in_ids() -> None:
    assert detector_class('rules') is RulesDetector
    assert isinstance(build_detector('interval'), IdsDetector)


@pytest.mark.parametrize('spec, message', [
    ('nosuch', "'nosuch': no such detector (known: entropy, interval, rules"),
    ('json:loads', "'json:loads' is not a class"),
    ('simdat_ids.detection.frames:FrameBatch', 'FrameBatch has no fit, reset, feed method'),
    ('nosuchmodule:X', "cannot import nosuchmodule"),
])
def test_bad_detector_names_are_one_line(spec: str, message: str) -> None:
    with pytest.raises(PluginError, match='^where: ') as err:
        detector_class(spec, 'where')
    assert message in str(err.value)


def test_bad_params_name_the_detector() -> None:
    with pytest.raises(PluginError, match=r"^d: 'interval': bad params: .*min_ratio"):
        build_detector('interval', {'min_ratio': 0.5}, 'd')
    with pytest.raises(PluginError, match=r"^d: 'entropy': bad params: .*unexpected keyword"):
        build_detector('entropy', {'bogus': 1}, 'd')
