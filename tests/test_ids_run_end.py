"""The lockstep IDS client reports the last clock-offset block at the run's last tick (issue 12).

With clock-offset periodicity, frames of an id that acquires its grid in a block are judged
when the block closes. The last block of a run closes only at the end of the stream, so the
client flushes the detector on the request marked ``last_tick`` (the engine marks the last
planned tick). Fed tick by tick, the client's alerts then equal one offline pass; without the
mark the alert on the extra frame of the last block is lost.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from simdat_ids.detection.detector import Detector
from simdat_ids.detection.frames import FrameBatch
from simdat_ids.detection.ids_client import IdsClient
from simdat_ids.detection.model import Model, calibrate
from simdat_ids.detection.profile import Profile, load_profile
from simdat_supervisor.lockstep.engine import InProcessTransport, LockstepEngine
from simdat_vehicle.can.frame import CanFrame
from simdat_vehicle.protocol.step import StepRequest, StepResult
from simdat_vehicle.protocol.world import WorldState

PROFILE = load_profile(Path(__file__).resolve().parents[1] / 'ros_ws/src/simdat_ids/simdat_ids'
                       / 'config' / 'road_profile.yaml')
PERIOD_NS = 20_000_000  # tick
START_NS = 1_000_000_000


def ecu(seed: int, period_s: float, duration_s: float, arbitration_id: int,
        jump_at_s: float = np.inf, jump_s: float = 0.0) -> np.ndarray:
    """Frame times [ns] of one periodic id, jittered, shifted by ``jump_s`` from ``jump_at_s``."""
    rng = np.random.Generator(np.random.PCG64(seed))
    t_s = np.arange(int(duration_s / period_s)) * period_s
    t_s = t_s + np.abs(rng.normal(0, 2e-4, t_s.shape[0])) + np.where(t_s >= jump_at_s, jump_s, 0)
    return np.rint(t_s * 1e9).astype(np.int64) + START_NS


def batch_of(times: list[np.ndarray], ids: list[int]) -> FrameBatch:
    t = np.concatenate(times)
    a = np.concatenate([np.full(x.shape[0], i) for x, i in zip(times, ids, strict=True)])
    order = np.argsort(t, kind='stable')
    return FrameBatch.from_arrays(t[order], a[order], np.zeros((t.shape[0], 8), np.uint8))


@pytest.fixture(scope='module')
def setup() -> tuple[Profile, Model, FrameBatch]:
    train = batch_of([ecu(0, 0.02, 5.0, 0x100), ecu(1, 0.01, 5.0, 0x200)], [0x100, 0x200])
    model = calibrate(train, PROFILE)
    # 0x200 jumps its schedule by 4.3 ms at 2.45 s (the block [2.5, 3.0) s is off the grid: it is
    # acquired again in the last block, [3.0, 3.5) s of the stream); an extra 0x200 frame
    # 3 ms after a genuine one in that block (off its grid) is judged only when the block
    # closes.
    a = ecu(2, 0.02, 3.4, 0x100)
    b = ecu(3, 0.01, 3.4, 0x200, jump_at_s=2.45, jump_s=0.0043)
    extra = b[-20:-19] + 3_000_000
    return PROFILE, model, batch_of([a, b, extra], [0x100, 0x200, 0x200])


def _frames(batch: FrameBatch) -> list[CanFrame]:
    return [CanFrame(int(i), bytes(d.tobytes()), bus_time_ns=int(t)) for t, i, d in
            zip(batch.time_ns.tolist(), batch.arbitration_id.tolist(), batch.data, strict=True)]


def _fed(client: IdsClient, frames: list[CanFrame], ticks: int, mark_last: bool
         ) -> list[tuple[int, int, str]]:
    tick_of = [(f.bus_time_ns - START_NS) // PERIOD_NS for f in frames]
    out = []
    for tick in range(ticks):
        rx = tuple(f for f, k in zip(frames, tick_of, strict=True) if k == tick - 1)
        request = StepRequest(tick, 7, PERIOD_NS, WorldState(tick), rx,
                              last_tick=mark_last and tick == ticks - 1)
        state = client.step(request).state
        out += [(a.bus_time_ns, a.arbitration_id, a.detail) for a in state.alerts
                if a.detail != 'frames missing [s]']
    return sorted(out)


def test_last_tick_flushes_the_last_clock_offset_block(
        setup: tuple[Profile, Model, FrameBatch]) -> None:
    profile, model, batch = setup
    offline = sorted((a.time_ns, a.arbitration_id, a.detail)
                     for a in Detector(profile, model).detect(batch))
    frames = _frames(batch)
    ticks = int((batch.time_ns[-1] - START_NS) // PERIOD_NS) + 2  # the last frame is delivered
    flushed = _fed(IdsClient(None, profile, model), frames, ticks, mark_last=True)
    unflushed = _fed(IdsClient(None, profile, model), frames, ticks, mark_last=False)
    assert flushed == offline
    lost = sorted(set(offline) - set(unflushed))
    # What only the flush reports: alerts on the acquiring id's frames of the last block, the
    # extra one among them.
    assert lost and all(i == 0x200 for _, i, _ in lost)
    extra_ns = int(ecu(3, 0.01, 3.4, 0x200, jump_at_s=2.45, jump_s=0.0043)[-20]) + 3_000_000
    assert (extra_ns, 0x200, 'late vs clock grid [s]') in lost
    assert set(unflushed) <= set(offline)


class _Requests:
    """A client that keeps the requests it was given (for the engine's last-tick mark)."""

    name = 'ids'

    def __init__(self) -> None:
        self.marks: list[bool] = []
        self.seed: int | None = None

    def reset(self, seed: int) -> None:
        self.seed = seed

    def step(self, request: StepRequest) -> StepResult[None]:
        self.marks.append(request.last_tick)
        return StepResult((), None)


def test_engine_marks_only_the_last_planned_tick() -> None:
    from simdat_supervisor.can.forensic_bus import ForensicBus

    class _Backend:
        def step(self, tick: int, brake_decel_mps2: float) -> WorldState:
            del brake_decel_mps2
            return WorldState(tick)

    class _Recorder:
        def record_tick(self, *args: object) -> None:
            del args

    client = _Requests()
    engine = LockstepEngine(seed=1, tick_period_ns=PERIOD_NS, backend=_Backend(),
                            transport=InProcessTransport({'ids': client}), clients=('ids',),
                            bus=ForensicBus(), recorder=_Recorder())
    assert engine.run(5) == 5
    assert client.marks == [False, False, False, False, True]


def test_the_mark_travels_in_the_ids_step_messages() -> None:
    # Supervisor side fills IdsStep.Request.last_tick, the node reads it back; the other step
    # services have no such field and are left alone.
    from simdat_msgs.srv import BrakeStep, IdsStep
    from simdat_supervisor.ros.transport import RequestCache, fill_request
    from simdat_vehicle.ros.step_service_node import step_request_from_msg

    for mark in (True, False):
        request = StepRequest(3, 7, PERIOD_NS, WorldState(3), (), '', last_tick=mark)
        msg = fill_request(IdsStep.Request(), request, RequestCache())
        assert msg.last_tick is mark
        assert step_request_from_msg(msg).last_tick is mark
        other = fill_request(BrakeStep.Request(), request, RequestCache())
        assert not hasattr(other, 'last_tick')
        assert step_request_from_msg(other).last_tick is False
