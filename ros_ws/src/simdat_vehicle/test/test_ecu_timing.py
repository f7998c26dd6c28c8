"""The ECU timing model: clocks, release jitter, send types, determinism (issue 13 §1)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from simdat_vehicle.can import timing_stats
from simdat_vehicle.can.database import (
    SEND_CYCLIC,
    SEND_CYCLIC_EVENT,
    SEND_EVENT,
    VehicleNetwork,
    release_times_ns,
    send_type_of,
)
from simdat_vehicle.can.ecu_timing import (
    DEFAULT_TIMING_PATH,
    EcuTiming,
    EcuTimingParams,
    dump_ecu_timing,
    load_ecu_timing,
)
from simdat_vehicle.can.transmitter import CyclicTransmitter
from simdat_vehicle.errors import ParameterError

TICK_NS = 20_000_000
NETWORK = VehicleNetwork.load()


def _run(tx: CyclicTransmitter, ticks: int, signals=None) -> list:
    frames = []
    for tick in range(ticks):
        sig = signals(tick) if signals else {}
        frames += tx.frames(tick, TICK_NS, sig)
    return frames


def _times(frames: list, frame_id: int) -> np.ndarray:
    return np.array([f.queued_time_ns for f in frames if f.arbitration_id == frame_id])


def test_ideal_timing_is_the_dbc_schedule() -> None:
    tx = CyclicTransmitter(NETWORK, 'BRAKE', 'brake', EcuTimingParams.ideal())
    frames = _run(tx, 10)
    spec = NETWORK.spec('BRAKE_STATUS')
    expected = [t for k in range(10) for t in release_times_ns(spec, k, TICK_NS)]
    assert _times(frames, spec.frame_id).tolist() == expected


def test_every_frame_is_queued_inside_its_tick() -> None:
    tx = CyclicTransmitter(NETWORK, 'SENSOR', 'sensor')
    tx.reset(3)
    for tick in range(500):
        for frame in tx.frames(tick, TICK_NS, {}):
            assert tick * TICK_NS <= frame.queued_time_ns < (tick + 1) * TICK_NS


def test_same_seed_same_times_other_seed_other_times() -> None:
    a = CyclicTransmitter(NETWORK, 'POWERTRAIN', 'powertrain')
    b = CyclicTransmitter(NETWORK, 'POWERTRAIN', 'powertrain')
    a.reset(11)
    b.reset(11)
    fa, fb = _run(a, 200), _run(b, 200)
    assert [(f.arbitration_id, f.queued_time_ns, f.data) for f in fa] == \
        [(f.arbitration_id, f.queued_time_ns, f.data) for f in fb]
    b.reset(12)
    assert _times(_run(b, 200), 0x100).tolist() != _times(fa, 0x100).tolist()


def test_a_message_draws_do_not_depend_on_the_tick_length() -> None:
    """Per-message streams: the same instants whether the ECU is stepped in 10 or 20 ms."""
    a = CyclicTransmitter(NETWORK, 'BRAKE', 'brake')
    b = CyclicTransmitter(NETWORK, 'BRAKE', 'brake')
    a.reset(5)
    b.reset(5)
    ta = [f.queued_time_ns for k in range(100) for f in a.frames(k, TICK_NS, {})
          if f.arbitration_id == 0x1A0]
    tb = [f.queued_time_ns for k in range(200) for f in b.frames(k, TICK_NS // 2, {})
          if f.arbitration_id == 0x1A0]
    assert ta == tb


def test_jitter_keeps_the_period_and_the_order() -> None:
    tx = CyclicTransmitter(NETWORK, 'BRAKE', 'brake')
    tx.reset(1)
    t = _times(_run(tx, 3000), 0xC0)
    gaps = np.diff(t)
    assert np.all(gaps > 0)
    assert np.std(gaps) > 1e4  # jitter of tens of microseconds at least
    assert abs(np.median(gaps) / 10e6 - 1) < 2e-3


def test_drift_shows_as_clock_skew() -> None:
    params = load_ecu_timing()
    tx = CyclicTransmitter(NETWORK, 'BRAKE', 'brake', params)
    tx.reset(9)
    drift = tx.timing.clock.drift_ppm
    assert drift != 0.0 and abs(drift) <= params.oscillator.drift_ppm_limit
    frames = _run(tx, 3000)
    items = timing_stats.periodic_ids('t', np.array([f.queued_time_ns for f in frames]),
                                      np.array([f.arbitration_id for f in frames]))
    skew = np.median([i.skew_ppm for i in items])
    assert skew == pytest.approx(-drift, abs=10.0)


def test_skipped_cycles() -> None:
    base = load_ecu_timing()
    classes = tuple(c.model_copy(update={'skip_probability': 0.2}) for c in base.period_classes)
    tx = CyclicTransmitter(NETWORK, 'BRAKE', 'brake',
                           base.model_copy(update={'period_classes': classes}))
    tx.reset(2)
    gaps = np.diff(_times(_run(tx, 1000), 0xC0)) / 10e6
    assert 0.1 < np.mean(gaps > 1.5) < 0.3


def test_boot_offset_is_the_start_up_phase() -> None:
    timing = EcuTiming(load_ecu_timing(), 'SENSOR', 4)
    tx = CyclicTransmitter(NETWORK, 'SENSOR', 'sensor')
    tx.reset(4)
    first = _run(tx, 10)[0]
    assert first.queued_time_ns >= timing.clock.boot_offset_ns


def test_send_types_from_the_dbc() -> None:
    assert NETWORK.spec('ENGINE_DATA').send_type == SEND_CYCLIC
    assert NETWORK.spec('TRANSMISSION').send_type == SEND_CYCLIC_EVENT
    assert NETWORK.spec('TRANSMISSION').event_signals == ('GearActual', 'GearTarget')
    aeb = NETWORK.spec('AEB_COMMAND')
    assert (aeb.delay_time_ns, aeb.fast_cycle_ns, aeb.repetitions) == (5_000_000, 10_000_000, 2)
    assert send_type_of('Spontaneous', 0) == SEND_EVENT
    assert send_type_of('CyclicAndSpontaneous', 100) == SEND_CYCLIC_EVENT
    assert send_type_of('', 100) == SEND_CYCLIC


def test_event_transmission_on_a_gear_change() -> None:
    tx = CyclicTransmitter(NETWORK, 'POWERTRAIN', 'powertrain', EcuTimingParams.ideal())

    def gear(tick: int) -> dict:
        return {'TRANSMISSION': {'GearActual': 3.0 if tick < 7 else 4.0}}

    frames = [f for f in _run(tx, 20, gear) if f.arbitration_id == 0x110]
    cyclic = [t for k in range(20) for t in release_times_ns(NETWORK.spec('TRANSMISSION'), k,
                                                             TICK_NS)]
    times = [f.queued_time_ns for f in frames]
    assert len(times) == len(cyclic) + 1
    assert 7 * TICK_NS in times  # sent at once, the tick the gear changed
    counters = [NETWORK.decode(0x110, f.data)['TransAliveCounter'] for f in frames]
    assert counters == [k % 15 for k in range(len(frames))]


def test_pure_event_message_with_repetitions_and_delay() -> None:
    text = NETWORK_TEXT.replace('BA_ "GenMsgSendType" BO_ 160 2;',
                                'BA_ "GenMsgSendType" BO_ 160 1;')
    network = VehicleNetwork(__import__('cantools').database.load_string(text, 'dbc'), 'test')
    assert network.spec('AEB_COMMAND').send_type == SEND_EVENT
    tx = CyclicTransmitter(network, 'SENSOR', 'sensor', EcuTimingParams.ideal())

    def active(tick: int) -> dict:
        return {'AEB_COMMAND': {'AEB_Active': 1.0 if tick >= 3 else 0.0}}

    times = _times(_run(tx, 10, active), 0xA0)
    # the change at tick 3, then 2 repetitions every 10 ms (GenMsgCycleTimeFast)
    assert times.tolist() == [60_000_000, 70_000_000, 80_000_000]


NETWORK_TEXT = (Path(__file__).resolve().parents[1] / 'simdat_vehicle' / 'dbc'
                / 'simdat_vehicle.dbc').read_text()


def test_the_packaged_parameters_load_and_round_trip(tmp_path: Path) -> None:
    params = load_ecu_timing()
    assert params.enabled and params.fitted_on
    path = tmp_path / 'ecu_timing.yaml'
    path.write_text(dump_ecu_timing(params))
    assert load_ecu_timing(path) == params
    assert DEFAULT_TIMING_PATH.name == 'ecu_timing.yaml'


def test_a_bad_parameter_is_one_line_naming_the_key(tmp_path: Path) -> None:
    path = tmp_path / 'bad.yaml'
    path.write_text(DEFAULT_TIMING_PATH.read_text().replace('drift_ppm_sd: ', 'drift_ppm_sd: -'))
    with pytest.raises(ParameterError, match=r'bad.yaml: ecu_timing.oscillator.drift_ppm_sd'):
        load_ecu_timing(path)


def test_fit_recovers_the_jitter_of_a_simulated_trace() -> None:
    """Fit on traffic the model made; the fitted class reproduces it (KS small)."""
    params = load_ecu_timing()
    frames = []
    for ecu, sender in (('BRAKE', 'brake'), ('POWERTRAIN', 'powertrain')):
        for seed in range(6):
            tx = CyclicTransmitter(NETWORK, ecu, sender, params)
            tx.reset(seed)
            frames += [(f'{ecu}{seed}', f) for f in _run(tx, 500)]
    items = []
    for trace in sorted({t for t, _ in frames}):
        fs = [f for t, f in frames if t == trace and f.arbitration_id != 0x110]
        items += timing_stats.periodic_ids(trace, np.array([f.queued_time_ns for f in fs]),
                                           np.array([f.arbitration_id for f in fs]))
    fitted = timing_stats.fit(items, params)
    k = timing_stats.class_of(params, 0.01)
    assert fitted.period_classes[k].scale_log_mean == pytest.approx(
        params.period_classes[k].scale_log_mean, abs=0.5)


def _reference_releases(timing: EcuTiming, name: str, cycle_ns: int, delay_ns: int,
                        count: int) -> list[int | None]:
    """The instants as CyclicSchedule drew them before issue 14: per instance random(3) and
    beta(shape, shape) from numpy, None for a skipped instance."""
    from simdat_vehicle.can.ecu_timing import _child, _rng

    params, clock = timing.params, timing.clock
    c = params.period_class(cycle_ns)
    rng = _rng(_child(timing._sequence, name))
    scale = min(float(np.exp(rng.normal(c.scale_log_mean, c.scale_log_sd))), params.max_scale)
    out: list[int | None] = []
    last = -1
    for n in range(count):
        local = float(delay_ns + n * cycle_ns)
        u_skip, u_over, u_frac = rng.random(3)
        local += scale * cycle_ns * float(rng.beta(c.shape, c.shape))
        if u_over < c.overrun_probability:
            local += u_frac * c.overrun_max_fraction * cycle_ns
        release = max(clock.to_global_ns(local), last + 1)
        skip = n > 0 and u_skip < c.skip_probability
        out.append(None if skip else release)
        if not skip:
            last = release
    return out


@pytest.mark.parametrize('shape', [0.05, 0.2, 0.4, 1.0, 1.5, 4.0])
def test_block_drawn_jitter_equals_numpy_beta(shape: float) -> None:
    """Johnk's beta on block-drawn uniforms (shape <= 1) and numpy's beta (shape > 1) give
    the instants of one random(3) + beta(shape, shape) per instance, bit for bit, over
    thousands of instances (several block refills), skips and overruns included."""
    base = load_ecu_timing()
    classes = tuple(c.model_copy(update={'shape': shape, 'skip_probability': 0.05,
                                         'overrun_probability': 0.1})
                    for c in base.period_classes)
    params = base.model_copy(update={'period_classes': classes})
    for seed in (0, 7):
        timing = EcuTiming(params, 'ENGINE', seed)
        schedule = timing.cyclic('ENGINE_DATA', 10_000_000, 3_000_000)
        count = 3000
        expected = _reference_releases(timing, 'ENGINE_DATA', 10_000_000, 3_000_000, count)
        got: list[int] = []
        end_ns = 0
        while len(got) < sum(r is not None for r in expected[:count - 5]):
            end_ns += TICK_NS
            got += schedule.releases_before(end_ns)
        wanted = [r for r in expected if r is not None][:len(got)]
        assert got == wanted
